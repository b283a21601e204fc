"""``results.jsonl``: one JSON row per finished episode, appended and flushed as episodes finish.

A run killed mid-write leaves at most one truncated last line; :func:`read_rows` drops it (and
:class:`ResultsLog` cuts it off before appending), so a resumed run neither loses nor duplicates
an episode. Rows are told apart by their ``key``. A row is an :class:`EpisodeRow`.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

OPTIONAL_KEYS = ("actions_digest", "measures", "guard")  # keys added after files were written that lack them


@dataclass(frozen=True)
class EpisodeRow:
    """One finished episode as ``results.jsonl`` records it: what ran, and what happened."""

    key: str  # names the episode within its run: suite/policy/gamma[/steps]/spec/task/init
    experiments: list[str]  # the tables it counts in, e.g. ["destructive", "gamma"]
    suite: str
    task: int
    task_id: str
    init_state: int
    perturbation: str  # the table's column label, e.g. "M2"
    perturbation_spec: str  # what ran, e.g. "mask:p=0.2"
    perturbation_params: dict[str, Any]
    instruction_original: str
    instruction: str  # what the policy read at the end of the episode
    policy: str
    training: str  # one of labels.TRAININGS
    head: str
    adapt_steps: int | None
    gamma: float
    method: str  # one of labels.METHODS (or the training's name for other policies)
    flow_steps: int | None
    seed: int  # the episode's own seed (see rollouts.episode)
    success: bool
    steps: int
    # seconds from the episode's reset to its end; the episodes of a unit run in lockstep, so this
    # counts the steps of the others too: a sum over rows is not the evaluation's elapsed time
    # (that is ``timings.json``'s ``eval``)
    wall_time: float
    error: str | None  # set when the env or the policy raised; the episode then counts as a failure
    unit: str  # the work unit that ran it
    actions_digest: str = ""  # of the actions the env received (see rollouts); "" in older files
    # diagnostics, each a mean over the episode's policy calls: "instruction_share" (steered
    # methods: ||cond - null|| / ||cond|| of the policy's output, see ResidualSteering.share) and
    # "null_input" (the share of calls whose instruction reached the policy as its null does)
    measures: dict[str, float] = field(default_factory=dict)
    guard: float | None = None  # guarded RAS's tau (``ResidualSteering(guard=...)``); None: plain RAS

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeRow:
        """A row read from JSON; a key the row does not have is an error naming it."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        missing = [n for n in names if n not in data and n not in OPTIONAL_KEYS]
        if unknown or missing:
            raise ValueError(f"not a result row: unknown keys {unknown}, missing keys {missing}")
        return cls(**data)


def read_rows(path: str | Path) -> list[EpisodeRow]:
    """Every complete row of ``path`` (none if it does not exist), first occurrence of each key."""
    path = Path(path)
    if not path.exists():
        return []
    rows, seen = [], set()
    with path.open("rb") as f:
        for line in f:
            if not line.endswith(b"\n"):
                break  # an interrupted write
            try:
                row = EpisodeRow.from_dict(json.loads(line))
            except (json.JSONDecodeError, ValueError) as e:
                raise ValueError(f"{path}: corrupt line {len(rows) + 1} ({e}): {line[:80]!r}") from e
            if row.key not in seen:
                seen.add(row.key)
                rows.append(row)
    return rows


class ResultsLog:
    """Appends rows to ``results.jsonl``, each flushed and fsynced before the call returns."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._drop_partial_tail()
        self.keys = {r.key for r in read_rows(self.path)}
        self._f = self.path.open("a", encoding="utf-8")

    def _drop_partial_tail(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end != len(data):
            with self.path.open("r+b") as f:
                f.truncate(end)

    def write(self, rows: Iterable[EpisodeRow]) -> int:
        """Append the rows whose key is new; returns how many were written."""
        n = 0
        for row in rows:
            if row.key in self.keys:
                continue
            self._f.write(row.to_json() + "\n")
            self.keys.add(row.key)
            n += 1
        self._f.flush()
        os.fsync(self._f.fileno())
        return n

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> ResultsLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
