# The benchmark's configuration, with its documented defaults: the quick preset.
#
# `rss-gym benchmark` runs this preset unless told otherwise (15-65 minutes on 2 CPU cores, by the
# machine: `rss-gym benchmark --estimate` prints the plan and its estimate for yours);
# `--full` starts from full.yaml instead (the paper's protocol: 50 episodes per task, and the OOD
# and denoising-steps experiments, which the quick preset leaves out to fit its time). A file
# given with `--config` needs only the keys it changes; they are merged over the preset.
preset: quick
name: null                 # the run's folder under --runs (null: the preset's name, runs/quick)
seed: 0                    # seeds demos, training, perturbations and episodes; recorded in run.json
suites: [spatial, object, goal, long]

demos:
  episodes_per_task: 100   # successful expert demonstrations per task
  noise: 0.1               # expert action noise (the labels stay the expert's clean commands)
  cache: runs/demos        # demonstrations are reused across runs from here (null: keep them in the run)

policy:                    # base and MCSI are each ONE policy trained on all the suites together
  head: tokens             # the main tables' policy: tokens | gaussian | flow (tokens: Long 94% where the Gaussian did 78.5%; docs/results/findings.md)
  text_encoder: minilm     # minilm (frozen all-MiniLM-L6-v2) | hashing (trainable GRU); docs/research/text_encoders.md
  hidden: 256
  null_instruction: token  # the null of condition dropout and RAS: token (learned, not any text) | empty ("")
  pointer: true            # attention from the instruction over the state's objects and zones
  observation: state       # state: every object's and zone's coordinates | vla: what a VLA sees, the agentview and wrist
                           # cameras and the robot's own state, no object coordinates (Tabletop suites; pointer: false)
  image_size: 64           # observation vla: the cameras' square size (pixels)
  horizon: 8               # head flow: actions per predicted chunk (the other heads predict one)
  execute: 1               # head flow: actions of each chunk executed before the policy is asked again

train:
  steps: 7000              # optimizer steps per policy
  batch_size: 1024         # samples per step (BC); large batches learn far more per second here
  lr: 3.0e-3               # peak learning rate (warmup, then cosine decay)
  mcsi_k: 4                # MCSI: neighbourhood size, the instruction and K - 1 paraphrases (grammar teacher, train partition)
  mcsi_draws: 1            # MCSI: points of the neighbourhood drawn per sample and step (0: all K, the exact mean)
  mcsi_batch_size: 1024    # MCSI: samples per step (x draws rows: here as many samples and rows as BC)
  cond_dropout: 0.1        # instruction replaced by the null one, so the policy learns the null branch

# DAgger after each shared policy's BC training: roll the policy out from initial states of its
# own (2000 on: no demonstration's, no evaluation's), label every state it visits with the
# expert's action, add those rollouts to the demonstrations and train again; null: off (here: it
# doubles the training, which the quick run's time has no room for). On the Gaussian head beta 0
# (the policy's actions alone) made small policies worse and 0.5 made no clear difference; on the
# tokens head at the full recipe beta 0 lifted Object by 10 points and 0.5 lowered it
# (docs/research/training_levers.md; full.yaml runs one beta-0 round). For example:
#   dagger: {rounds: 1, episodes_per_task: 10, steps: 7000, mode: retrain, beta: 0.0, beta_decay: 0.5}
dagger: null

eval:
  episodes_per_task: 5     # fixed initial states 0..n-1 of every task, per cell (Table 1: 2,000 per method)
  gamma: 1.5               # the steering coefficient of +RAS and +RAS & MCSI
  batch: 40                # episodes run in lockstep per work unit (one policy call per step; as they end,
                           # fewer envs share a call: at 40 Goal's Table 1 took 0.66x its time at 10 on 2
                           # workers, 0.83x on 1, with the same outcomes to the bit of the actions;
                           # benchmarks/speed/eval_stage.py, docs/research/speed.md)

# Rewrite sources beyond the built-in ones (`grammar`: the grammar's eval partition; `handwritten`:
# the packaged hand-written table of the Goal suite), by name, for the teacher experiment:
#   mine: {file: my_rewrites.yaml}          # FileTeacher's format: {instruction: {r1: [...], ...}}
#   llm: {http: {base_url: http://127.0.0.1:8000/v1, model: qwen2.5-7b, api_key_env: OPENAI_API_KEY}}
rewrites: {}

# Each experiment can be switched off with `name: null`.
experiments:
  destructive:             # Table 1 and its per-suite tables
    suites: [spatial, object, goal, long]
    perturbations: [Origin, Multi, Blank, Rand, M2, M4, M6, M8, Simple, Swap]
  obfuscated:              # Table 2
    suites: [goal]
    perturbations: [R0, R1, R2, R3, R4]
    episodes_per_task: 5   # 250 per method
  teacher:                 # Table 5: the same policies under R1-R4 from each rewrite source; Drift
    suite: goal            # against the first source (the grammar's cells are Table 2's episodes)
    sources: [grammar, handwritten]
    perturbations: [R1, R2, R3, R4]
    methods: [base, +MCSI, +RAS & MCSI]
    episodes_per_task: 5   # 200 per method and source
  mcsi_teachers: null      # Table 6: in full.yaml (it trains one MCSI policy per teacher)
  ood: null                # Table 4: in full.yaml (it trains 8 more policies)
  gamma:                   # steering-coefficient ablation, under the destructive perturbations
    suite: goal
    gammas: [1.0, 1.25, 1.5, 2.0, 3.0]
    trainings: [base, mcsi]
    episodes_per_task: 1
  flow_steps: null         # the flow head's denoising-steps ablation: in full.yaml (one more policy)

videos:
  count: 2                 # rollouts recorded, base and steered side by side (0: none): first the
  suite: goal              # episodes where steering changed the outcome (this perturbation first),
  perturbation: M6         # then task 0, n/count, ... under this perturbation
  size: 256

workers: null              # local processes (null: one per core)
