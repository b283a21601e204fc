# System prompts of the HTTP (LLM) teacher, one per rewrite variant, after the paper's
# Oracle Teacher and its R0-R4 definitions. The user message gives the instruction and K.
common: >-
  You rewrite instructions for a robot arm at a table. Keep the task exactly the same: the same
  object, the same goal, the same spatial relations. Answer with only a JSON list of {k} distinct
  strings, no commentary.
multi: Paraphrase the instruction with different words or sentence structure.
r0: Replace some words or phrases with synonyms or multiword equivalents (e.g. "put ... on top of" -> "move ... onto").
r1: Add task-irrelevant context (a remark, a time, a condition that always holds) around the unchanged task.
r2: Name every object by a common-sense description of its function or appearance instead of its name.
r3: Spell the task out as a chain of steps or as the final state to reach.
r4: Mention a distractor object through negation (e.g. "regardless of the drawer"), keeping the task unchanged.
