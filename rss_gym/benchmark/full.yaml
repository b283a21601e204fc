# The paper's protocol: 50 evaluation episodes per task (on policies trained on 200 demonstrations per
# task, 30k steps, then one DAgger round), with the OOD and denoising-steps experiments. Hours on a
# laptop; use `--backend ray` to spread the episodes over a cluster. Keys not given come from quick.yaml.
preset: full
demos:
  episodes_per_task: 200
# One DAgger round of the policy's own rollouts (beta 0), 10 per task, then a fresh policy of the
# same recipe on the demonstrations and those rollouts: on the tokens head it took Object from
# 89.6% to 99.8% and every suite to >= 96% in two trainings, where a beta-0.5 round lowered
# Object (docs/research/training_levers.md). With DAgger each policy trains alone on every core.
dagger: {rounds: 1, episodes_per_task: 10, steps: 30000, mode: retrain, beta: 0.0, beta_decay: 0.5}
train:
  steps: 30000
  mcsi_k: 8
  mcsi_draws: 2
  mcsi_batch_size: 1024
eval:
  episodes_per_task: 50
experiments:
  obfuscated:
    episodes_per_task: 50
  teacher:
    episodes_per_task: 50
  mcsi_teachers:           # Table 6: one MCSI policy per teacher (on the suite's own demos, its train
    suite: goal            # partition / multi paraphrases), all evaluated on the same R1-R4 cells
    teachers: [grammar, handwritten]
    sources: [grammar, handwritten]
    perturbations: [R1, R2, R3, R4]
    episodes_per_task: 50
  ood:                     # Table 4: train without the held-out tasks, adapt on a few of their demos
    suite: goal
    adapt_steps: [10, 100, 1000]
    adapt_demos: 10        # demonstrations per held-out task used for adaptation
    episodes_per_task: 50
  gamma:
    gammas: [1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0]
    episodes_per_task: 50
  flow_steps:              # denoising-steps ablation of a flow-matching policy (steered at eval.gamma)
    suite: goal
    steps: [1, 2, 5, 10, 15, 20]
videos:
  count: 6
