preset: quick
seed: 0
suites:
- spatial
- object
- goal
- long
demos:
  episodes_per_task: 100
  noise: 0.1
  cache: runs/demos
policy:
  head: tokens
  text_encoder: minilm
  hidden: 256
  null_instruction: token
  pointer: false
  horizon: 8
  execute: 1
  observation: vla
  image_size: 64
train:
  steps: 3000
  batch_size: 256
  lr: 0.001
  mcsi_k: 4
  mcsi_draws: 1
  mcsi_batch_size: 256
  cond_dropout: 0.1
eval:
  episodes_per_task: 3
  gamma: 1.5
  batch: 20
dagger: null
rewrites: {}
experiments:
  destructive:
    suites:
    - spatial
    - object
    - goal
    - long
    perturbations:
    - Origin
    - Multi
    - Blank
    - Rand
    - M2
    - M4
    - M6
    - M8
    - Simple
    - Swap
    episodes_per_task: null
  obfuscated: null
  teacher: null
  mcsi_teachers: null
  ood: null
  gamma: null
  flow_steps: null
videos: null
workers: null
name: vla-tokens-learned
