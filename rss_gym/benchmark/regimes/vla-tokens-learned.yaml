# Regime vla-tokens-learned: the quick protocol's Table 1 for policies that see what a VLA sees.
# The shared policies read the agentview and wrist cameras (64x64) and the robot's own 12-D state,
# no object or zone coordinates (policy.observation: vla; no pointer, which needs them), through a
# CNN per camera that the instruction modulates (FiLM) and spatial-softmax keypoints; tokens head,
# the learned null token, 10% condition dropout, MiniLM. 4 suites x 10 tasks x 10 columns x 3
# episodes = 1,200 episodes per method.
# rss-gym benchmark --config vla-tokens-learned   (writes runs/vla-tokens-learned/; docs/guide/benchmark.md#regimes)
name: vla-tokens-learned
policy:
  head: tokens
  null_instruction: token
  observation: vla
  image_size: 64
  pointer: false
train:
  steps: 3000              # a CNN step costs ~20x a state step on the CPU: batch 256 at lr 1e-3
  batch_size: 256
  mcsi_batch_size: 256
  lr: 1.0e-3
  cond_dropout: 0.1
eval:
  episodes_per_task: 3
  batch: 20
experiments:
  destructive:
    suites: [spatial, object, goal, long]
    perturbations: [Origin, Multi, Blank, Rand, M2, M4, M6, M8, Simple, Swap]
  obfuscated: null
  teacher: null
  gamma: null
videos: null
