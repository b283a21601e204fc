# Regime flow-untrained: the quick preset with a flow head; the null is the empty instruction, never seen in training (no condition dropout: openpi's pi0 as released, steered with "").
# rss-gym benchmark --config flow-untrained   (writes runs/flow-untrained/; docs/guide/benchmark.md#regimes)
name: flow-untrained
policy:
  head: flow
  null_instruction: empty
  horizon: 10              # actions per predicted chunk (the paper's: action_horizon 10)
  execute: 5               # of each chunk, executed open loop before it is asked again (the paper's replan_steps 5)
train:
  cond_dropout: 0.0
