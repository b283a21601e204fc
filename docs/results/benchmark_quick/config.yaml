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
  episodes_per_task: 5
  gamma: 1.5
  batch: 10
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
  obfuscated:
    suites:
    - goal
    perturbations:
    - R0
    - R1
    - R2
    - R3
    - R4
    episodes_per_task: 5
  teacher:
    suite: goal
    sources:
    - grammar
    - handwritten
    perturbations:
    - R1
    - R2
    - R3
    - R4
    methods:
    - base
    - +MCSI
    - +RAS & MCSI
    episodes_per_task: 5
  mcsi_teachers: null
  ood: null
  gamma:
    suite: goal
    gammas:
    - 1.0
    - 1.25
    - 1.5
    - 2.0
    - 3.0
    trainings:
    - base
    - mcsi
    episodes_per_task: 1
  flow_steps: null
videos:
  count: 2
  suite: goal
  perturbation: M6
  size: 256
workers: null
name: null
