# The denoising-steps ablation at the quick recipe's scale: a flow-matching policy (a chunk of 10,
# 5 executed before it is asked again, the paper's pi0 settings; the learned null token, 10%
# condition dropout) trained on Goal with the quick recipe, steered at gamma 1.5 (the paper's pi0
# ablation) with 5, 10, 15 and 20 denoising steps (the paper's pi0 and pi0.5 tables together),
# under Table 1's perturbations; 5 episodes per task = 50 per cell. Nothing else runs.
# rss-gym benchmark --config denoising-steps   (writes runs/denoising-steps/; docs/guide/benchmark.md#the-papers-other-tables)
name: denoising-steps
suites: [goal]
policy:
  horizon: 10
  execute: 5
experiments:
  destructive: null
  obfuscated: null
  teacher: null
  gamma: null
  flow_steps: {suite: goal, steps: [5, 10, 15, 20]}
videos: null
