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
  mcsi_teachers: null
  ood:
    suite: goal
    adapt_steps:
    - 10
    - 100
    - 1000
    adapt_demos: 10
    episodes_per_task: 25
  gamma: null
  flow_steps: null
videos: null
workers: null
name: table4-ood
