# Regime gaussian-trained-empty: the quick preset with a gaussian head; the null is the empty instruction, trained by 10% condition dropout (the paper's released Pi0_CFG: cfg_dropout 0.1, null prompt "").
# rss-gym benchmark --config gaussian-trained-empty   (writes runs/gaussian-trained-empty/; docs/guide/benchmark.md#regimes)
name: gaussian-trained-empty
policy:
  head: gaussian
  null_instruction: empty
train:
  cond_dropout: 0.1
