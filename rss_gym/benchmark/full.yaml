# The paper's protocol: 50 demonstrations and 50 evaluation episodes per task. Hours on a laptop;
# use `--backend ray` to spread the episodes over a cluster. Keys not given come from quick.yaml.
preset: full
demos:
  episodes_per_task: 50
train:
  steps: 6000
  mcsi_k: 8
  mcsi_batch_size: 256
eval:
  episodes_per_task: 50
experiments:
  obfuscated:
    episodes_per_task: 50
  ood:
    adapt_demos: 10
    episodes_per_task: 50
  gamma:
    gammas: [1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0]
  flow_steps:
    steps: [1, 2, 5, 10, 15, 20]
videos:
  count: 6
