#!/usr/bin/env bash
# Rebuilds docs/guide/perturbation_table.md from the registry and the rss-gym command.
set -euo pipefail
cd "$(dirname "$0")"
out=perturbation_table.md
cat > "$out" <<'MD'
# Instruction perturbations

`rss_gym.language.PERTURBATIONS` holds every perturbation by name, with its category, whether
it keeps the task's meaning, and whether `InstructionNoise` draws it once per episode or per step.
`perturb(name, text, seed=..., **params)` applies one; `"r1+mask:p=0.2"` composes them left to
right. Every output stays inside the instruction charset and length (512 characters).
This page is made by `docs/guide/build_perturbation_table.sh`.

| name | category | meaning kept | drawn per | what it does |
|---|---|---|---|---|
MD
python -c "
from rss_gym.language import PERTURBATIONS
for n, p in PERTURBATIONS.items():
    params = ', '.join(f'{k}={v!r}' for k, v in p.defaults.items())
    extra = f' (defaults: {params})' if params else ''
    print(f'| \`{n}\` | {p.category} | {\"yes\" if p.preserves_meaning else \"no\"} | {p.draw} | {p.description}{extra} |')
" >> "$out"
cat >> "$out" <<'MD'

The paper's M2, M4, M6, M8 are `mask` with `p` = 0.2, 0.4, 0.6, 0.8. `rand` takes
`keep_ends=True` to keep the first and last word, as the public RSS code does. `simple` takes
`phrases=[...]`. `r0`, `r1`, `r2` take `partition="train"` to draw the MCSI teacher's wordings
instead of the evaluation ones. `heldout` leaves the text alone and makes the env sample its
held-out tasks (the out-of-distribution experiment).

## How meaning is checked

Tests (`tests/test_perturbations.py`) rewrite every task of every suite with several seeds:

- **R0, R1, R2, R4**: the parser recovers exactly the task's intent from the rewrite
  (`parse_instruction(rewrite) == task.intent`). Synonyms and descriptions are lexicon entries
  that map back to their word; R1's context clauses and R4's negated clauses hold no action
  the parser would read.
- **R2**: each description in the rewrite maps back to the object it replaced.
- **R3**: the chain names the task's object and destination, and states the goal relation.
- Paraphrases of the `multi` teacher, from both partitions, parse back to the task's intent,
  and the two partitions never produce the same sentence.

## R0-R4 on the Goal suite

Made with `rss-gym perturb --suite goal --name r0 --name r1 --name r2 --name r3 --name r4 --markdown`
(R4's distractors are objects of the task's own scene):

MD
rss-gym perturb --suite goal --name r0 --name r1 --name r2 --name r3 --name r4 --markdown >> "$out"
text="put the black bowl in the bottom drawer of the cabinet and close it"
printf '\n## All of them, on a LIBERO instruction\n\nMade with `rss-gym perturb "%s" --all`:\n\n```\n' "$text" >> "$out"
rss-gym perturb "$text" --all >> "$out"
echo '```' >> "$out"
echo "wrote docs/guide/$out"
