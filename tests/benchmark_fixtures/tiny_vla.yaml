# The benchmark on a VLA's observation, small enough for a test: one suite, one demo per task,
# 20 training steps, 32x32 cameras, Table 1's Origin and Blank.
seed: 0
suites: [goal]
demos: {episodes_per_task: 1, cache: null}
train: {steps: 20, mcsi_k: 2, mcsi_batch_size: 16, batch_size: 16, lr: 1.0e-3}
policy: {hidden: 32, observation: vla, image_size: 32, pointer: false}
eval: {episodes_per_task: 1, batch: 5}
experiments:
  destructive: {suites: [goal], perturbations: [Origin, Blank]}
  obfuscated: null
  teacher: null
  gamma: null
videos: null
workers: 2
