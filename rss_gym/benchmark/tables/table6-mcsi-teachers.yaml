# Table 6 at the quick recipe's scale: one MCSI policy per teacher (the grammar's paraphrases, the
# packaged hand-written table), each trained on Goal's demonstrations with the quick recipe, all
# evaluated on the same R1-R4 cells from each rewrite source; 5 episodes per task = 50 per cell.
# Nothing else runs.
# rss-gym benchmark --config table6-mcsi-teachers   (writes runs/table6-mcsi-teachers/; docs/guide/benchmark.md#the-papers-other-tables)
name: table6-mcsi-teachers
suites: [goal]
experiments:
  destructive: null
  obfuscated: null
  teacher: null
  gamma: null
  mcsi_teachers:
    suite: goal
    teachers: [grammar, handwritten]
    sources: [grammar, handwritten]
    perturbations: [R1, R2, R3, R4]
    episodes_per_task: 5
videos: null
