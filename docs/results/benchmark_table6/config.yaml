preset: quick
seed: 0
suites:
- goal
demos:
  episodes_per_task: 100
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
  observation: state
  image_size: 64
train:
  steps: 7000
  batch_size: 1024
  lr: 0.003
  mcsi_k: 4
  mcsi_draws: 1
  mcsi_batch_size: 1024
  cond_dropout: 0.1
eval:
  episodes_per_task: 5
  gamma: 1.5
  batch: 40
dagger: null
rewrites: {}
experiments:
  destructive: null
  obfuscated: null
  teacher: null
  mcsi_teachers:
    suite: goal
    teachers:
    - grammar
    - handwritten
    sources:
    - grammar
    - handwritten
    perturbations:
    - R1
    - R2
    - R3
    - R4
    episodes_per_task: 5
  ood: null
  gamma: null
  flow_steps: null
videos: null
workers: null
name: table6-mcsi-teachers
