"""A teacher that reads its rewrites from a JSON or YAML table (like the paper's ChatGPT ones)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from rss_gym.language.teachers.base import check_request
from rss_gym.tasks.intent import Intent


def _key(text: str) -> str:
    return " ".join(text.lower().strip().rstrip(".!?").split())


class FileTeacher:
    """Rewrites from a table ``{instruction: [rewrites]}`` or ``{instruction: {variant: [rewrites]}}``."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        text = self.path.read_text()
        raw = json.loads(text) if self.path.suffix == ".json" else yaml.safe_load(text)
        if not isinstance(raw, dict):
            raise ValueError(f"{path}: expected a mapping of instruction -> rewrites, got {type(raw).__name__}")
        self.table: dict[str, dict[str, list[str]]] = {}
        for instruction, entry in raw.items():
            variants = {"multi": entry} if isinstance(entry, list) else dict(entry)
            for variant, rewrites in variants.items():
                if not isinstance(rewrites, list) or not all(isinstance(r, str) and r.strip() for r in rewrites):
                    raise ValueError(f"{path}: {instruction!r}/{variant}: rewrites must be a list of non-empty strings")
            self.table[_key(instruction)] = variants

    def __repr__(self) -> str:
        return f"FileTeacher({str(self.path)!r})"

    def entry(self, instruction: str) -> dict[str, list[str]] | None:
        """The table's rewrites of ``instruction`` by variant (None if it has none), matched as
        :meth:`paraphrases` matches: case, surrounding space and end punctuation aside."""
        return self.table.get(_key(instruction))

    def paraphrases(
        self, instruction: str, k: int, *, seed: int = 0, variant: str = "multi", intent: Intent | None = None
    ) -> list[str]:
        check_request(k, variant)
        entry = self.entry(instruction)
        if entry is None:
            raise KeyError(f"{self.path} has no rewrites of {instruction!r} ({len(self.table)} instructions in it)")
        if variant not in entry:
            raise KeyError(f"{self.path} has no {variant!r} rewrites of {instruction!r}; it has {sorted(entry)}")
        options = entry[variant]
        rng = np.random.default_rng(seed)
        order = rng.permutation(len(options))
        return [options[order[i % len(options)]] for i in range(k)]
