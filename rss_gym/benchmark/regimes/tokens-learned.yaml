# Regime tokens-learned: the quick preset itself (since it moved to the tokens head): each action dimension as logits over 21 bins, steered on its log-probabilities; the null is a dedicated learned token, trained by 10% condition dropout (rss-gym's default).
# rss-gym benchmark --config tokens-learned   (writes runs/tokens-learned/; docs/guide/benchmark.md#regimes)
name: tokens-learned
policy:
  head: tokens
  null_instruction: token
train:
  cond_dropout: 0.1
