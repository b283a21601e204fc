# A benchmark small enough for a test: one suite, two demos per task, 30 training steps.
seed: 0
suites: [goal]
demos: {episodes_per_task: 2, cache: null}
train: {steps: 30, mcsi_k: 2, mcsi_batch_size: 32, batch_size: 64, lr: 1.0e-3}
policy: {hidden: 64}
eval: {episodes_per_task: 1, batch: 10}
experiments:
  destructive: {suites: [goal], perturbations: [Origin, M4]}
  obfuscated: {suites: [goal], perturbations: [R1], episodes_per_task: 1}
  ood: {suite: goal, adapt_steps: [10], adapt_demos: 1, episodes_per_task: 1}
  teacher: {suite: goal, perturbations: [R1, R2], episodes_per_task: 1}
  mcsi_teachers: {suite: goal, teachers: [grammar, handwritten], sources: [handwritten], perturbations: [R2], episodes_per_task: 1}
  gamma: {gammas: [1.0, 2.0], trainings: [base]}
  flow_steps: {suite: goal, steps: [2]}
videos: {count: 1, size: 96}
workers: 2
