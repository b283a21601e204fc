# Regime tokens-learned on the real LIBERO (needs the `libero` extra): the quick recipe's state
# policy (tokens head, learned null token, 10% condition dropout, MiniLM, the pointer over the
# objects) trained on the scripted experts' demonstrations of libero_spatial and libero_object
# together, reading the 8-D proprioception and every object's and fixture's pose
# (object_states), and Table 1 on both suites: 20 tasks x 10 columns x 1 episode = 200 episodes
# per method, from LIBERO's shipped initial state 0 of each task (the demonstrations start from
# LIBERO's own placement sampler, never from a shipped state).
# rss-gym benchmark --config libero-tokens-learned   (writes runs/libero-tokens-learned/; docs/guide/benchmark.md#libero)
name: libero-tokens-learned
suites: [libero_spatial, libero_object]
demos:
  episodes_per_task: 30    # 600 demonstrations: LIBERO's own datasets have 50 per task
policy:
  head: tokens
  null_instruction: token
train:
  cond_dropout: 0.1
eval:
  episodes_per_task: 1     # a LIBERO episode costs 5-12 s on one core (25 ms a step, 220-280 steps)
  batch: 10                # a LIBERO env holds 0.3-0.5 GB
experiments:
  destructive:
    suites: [libero_spatial, libero_object]
    perturbations: [Origin, Multi, Blank, Rand, M2, M4, M6, M8, Simple, Swap]
  obfuscated: null
  teacher: null
  gamma: null
videos: null
