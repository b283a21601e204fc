preset: quick
seed: 0
suites:
- libero_spatial
- libero_object
demos:
  episodes_per_task: 30
  noise: 0.1
  cache: runs/demos
policy:
  head: tokens
  text_encoder: minilm
  hidden: 256
  null_instruction: token
  pointer: true
  horizon: 8
  execute: 1
train:
  steps: 7000
  batch_size: 1024
  lr: 0.003
  mcsi_k: 4
  mcsi_draws: 1
  mcsi_batch_size: 1024
  cond_dropout: 0.1
eval:
  episodes_per_task: 1
  gamma: 1.5
  batch: 10
dagger: null
rewrites: {}
experiments:
  destructive:
    suites:
    - libero_spatial
    - libero_object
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
name: libero-tokens-learned
