"""``results.jsonl``: one JSON row per finished episode, appended and flushed as episodes finish.

A run killed mid-write leaves at most one truncated last line; :func:`read_rows` drops it (and
:class:`ResultsLog` cuts it off before appending), so a resumed run neither loses nor duplicates
an episode. Rows are told apart by their ``key``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path


def read_rows(path: str | Path) -> list[dict]:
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
                row = json.loads(line)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}: corrupt line {len(rows) + 1}: {line[:80]!r}") from e
            if row["key"] not in seen:
                seen.add(row["key"])
                rows.append(row)
    return rows


class ResultsLog:
    """Appends rows to ``results.jsonl``, each flushed and fsynced before the call returns."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._drop_partial_tail()
        self.keys = {r["key"] for r in read_rows(self.path)}
        self._f = self.path.open("a", encoding="utf-8")

    def _drop_partial_tail(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end != len(data):
            with self.path.open("r+b") as f:
                f.truncate(end)

    def write(self, rows: Iterable[dict]) -> int:
        """Append the rows whose key is new; returns how many were written."""
        n = 0
        for row in rows:
            if row["key"] in self.keys:
                continue
            self._f.write(json.dumps(row, sort_keys=True) + "\n")
            self.keys.add(row["key"])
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
