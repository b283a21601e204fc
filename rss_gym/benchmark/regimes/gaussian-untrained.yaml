# Regime gaussian-untrained: the quick preset with a gaussian head; the null is the empty instruction, never seen in training (no condition dropout: openpi's pi0 as released, steered with "").
# rss-gym benchmark --config gaussian-untrained   (writes runs/gaussian-untrained/; docs/guide/benchmark.md#regimes)
name: gaussian-untrained
policy:
  head: gaussian
  null_instruction: empty
train:
  cond_dropout: 0.0
