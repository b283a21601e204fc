# Regime flow-learned: the quick preset with a flow head; the null is a dedicated learned token, trained by 10% condition dropout (rss-gym's default).
# rss-gym benchmark --config flow-learned   (writes runs/flow-learned/; docs/guide/benchmark.md#regimes)
name: flow-learned
policy:
  head: flow
  null_instruction: token
  horizon: 10              # actions per predicted chunk (the paper's: action_horizon 10)
  execute: 5               # of each chunk, executed open loop before it is asked again (the paper's replan_steps 5)
train:
  cond_dropout: 0.1
