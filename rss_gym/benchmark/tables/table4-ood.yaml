# Table 4 at the quick recipe's scale: Goal's two held-out tasks (8 and 9) after 10 / 100 / 1,000
# adaptation steps on 10 demonstrations of each, from a base and an MCSI policy trained on Goal's
# eight other tasks with the quick recipe (7,000 steps of 1,024); each adapted policy unsteered
# and steered (gamma 1.5), 25 episodes per held-out task = 50 per cell. Nothing else runs.
# rss-gym benchmark --config table4-ood   (writes runs/table4-ood/; docs/guide/benchmark.md#the-papers-other-tables)
name: table4-ood
suites: [goal]
experiments:
  destructive: null
  obfuscated: null
  teacher: null
  gamma: null
  ood: {suite: goal, adapt_steps: [10, 100, 1000], adapt_demos: 10, episodes_per_task: 25}
videos: null
