# The benchmark's configuration, with its documented defaults: the quick preset.
#
# `rss-gym benchmark` runs this preset unless told otherwise (about 15 minutes on 2 CPU cores);
# `--full` starts from full.yaml instead (the paper's protocol: 50 episodes per task). A file
# given with `--config` needs only the keys it changes; they are merged over the preset.
preset: quick
seed: 0                    # seeds demos, training, perturbations and episodes; recorded in run.json
suites: [spatial, object, goal, long]

demos:
  episodes_per_task: 20    # successful expert demonstrations per task
  noise: 0.1               # expert action noise (the labels stay the expert's clean commands)
  cache: runs/demos        # demonstrations are reused across runs from here (null: keep them in the run)

policy:
  head: gaussian           # the main tables' policy: gaussian | tokens | flow
  text_encoder: hashing    # hashing (trainable GRU) | minilm (frozen all-MiniLM-L6-v2)
  hidden: 256

train:
  steps: 2000              # optimizer steps per policy
  batch_size: 256          # samples per step (plain BC)
  mcsi_k: 4                # MCSI: paraphrases per sample (the grammar teacher's train partition)
  mcsi_batch_size: 128     # MCSI: samples per step, each under its K paraphrases
  cond_dropout: 0.1        # instruction replaced by the null one, so the policy learns the null branch

eval:
  episodes_per_task: 1     # fixed initial states 0..n-1 of every task, per cell
  gamma: 1.5               # the steering coefficient of +RAS and +RAS & MCSI
  batch: 10                # episodes run in lockstep per work unit (one policy call per step)

# Each experiment can be switched off with `name: null`.
experiments:
  destructive:             # Table 1 and its per-suite tables
    suites: [spatial, object, goal, long]
    perturbations: [Origin, Multi, Blank, Rand, M2, M4, M6, M8, Simple]
  obfuscated:              # Table 2
    suites: [goal]
    perturbations: [R0, R1, R2, R3, R4]
    episodes_per_task: 2
  ood:                     # Table 4: train without the held-out tasks, adapt on a few of their demos
    suite: goal
    adapt_steps: [10, 100, 1000]
    adapt_demos: 5         # demonstrations per held-out task used for adaptation
    episodes_per_task: 5
  gamma:                   # steering-coefficient ablation, under the destructive perturbations
    suite: goal
    gammas: [1.0, 1.25, 1.5, 2.0, 3.0]
    trainings: [plain, mcsi]
  flow_steps:              # denoising-steps ablation of a flow-matching policy (steered at eval.gamma)
    suite: goal
    steps: [5, 10, 15]

videos:
  count: 2                 # rollouts recorded, base and steered side by side (0: none): first the
  suite: goal              # episodes where steering changed the outcome (this perturbation first),
  perturbation: M6         # then task 0, n/count, ... under this perturbation
  size: 256

workers: null              # local processes (null: one per core)
