# Regime gaussian-learned: the quick preset with a gaussian head (the quick preset itself before it moved to the tokens head); the null is a dedicated learned token, trained by 10% condition dropout (rss-gym's default).
# rss-gym benchmark --config gaussian-learned   (writes runs/gaussian-learned/; docs/guide/benchmark.md#regimes)
name: gaussian-learned
policy:
  head: gaussian
  null_instruction: token
train:
  cond_dropout: 0.1
