# Regime flow-trained-empty: the quick preset with a flow head; the null is the empty instruction, trained by 10% condition dropout (the paper's released Pi0_CFG: cfg_dropout 0.1, null prompt "").
# rss-gym benchmark --config flow-trained-empty   (writes runs/flow-trained-empty/; docs/guide/benchmark.md#regimes)
name: flow-trained-empty
policy:
  head: flow
  null_instruction: empty
  horizon: 10              # actions per predicted chunk (the paper's: action_horizon 10)
  execute: 5               # of each chunk, executed open loop before it is asked again (the paper's replan_steps 5)
train:
  cond_dropout: 0.1
