"""Rewrite sources: where an evaluation's R0-R4 and Multi rewrites come from.

- ``grammar``: the built-in grammar, its eval partition (the ``r0``-``r4`` and ``multi``
  perturbations themselves);
- a table file in :class:`~rss_gym.language.teachers.FileTeacher`'s format, ``{"file": path}``
  (``handwritten`` is the packaged, hand-written table of the Goal suite);
- an OpenAI-compatible endpoint, ``{"http": {"base_url": ..., "model": ..., "api_key_env": ...}}``
  (its answers cached on disk, so a rerun asks nothing).

A source other than the grammar is *materialized* before any episode runs: its rewrites of every
instruction the run needs, per variant, as a plain table ``{instruction: {variant: [rewrites]}}``
that travels with the work units (to local processes or Ray workers) and reaches the
``rewrite`` perturbation through ``InstructionNoise(rewrites=...)``. A missing instruction or
variant is an error naming it, raised then.

>>> source = rewrite_source("handwritten")
>>> table = rewrite_table(source, ["press the button"], ["r2"])
>>> table["press the button"]["r2"][0]
'press the round thing that clicks and lights up when pushed'
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rss_gym.language.teachers import FileTeacher, GrammarTeacher, OpenAITeacher, SimilarityFilter, Teacher
from rss_gym.language.teachers.base import VARIANTS

GRAMMAR = "grammar"
#: Tables that ship with rss-gym, by source name.
PACKAGED = {"handwritten": Path(__file__).with_name("rewrites") / "goal_handwritten.yaml"}
HTTP_KEYS = ("base_url", "model", "api_key_env", "k", "timeout", "retries", "min_similarity")
#: An endpoint's rewrites are kept when their MiniLM similarity to the instruction reaches this:
#: every packaged hand-written rewrite, all valid ones, passes it (tests/test_rewrite_sources.py).
MIN_SIMILARITY = 0.4


@dataclass(frozen=True)
class RewriteSource:
    """A named rewrite source: the grammar, a table file, or an endpoint (``k`` rewrites asked per
    instruction and variant)."""

    name: str
    kind: str = GRAMMAR
    path: str | None = None
    http: tuple[tuple[str, Any], ...] = ()

    def describe(self) -> str:
        if self.kind == "file":
            return f"{self.name} (file {self.path})"
        if self.kind == "http":
            h = dict(self.http)
            return f"{self.name} ({h['model']} at {h['base_url']})"
        return f"{self.name} (the built-in grammar, eval partition)"


def rewrite_source(name: str, spec: Any = None) -> RewriteSource:
    """The source called ``name``: ``grammar``, a packaged table (``handwritten``), or one defined by
    ``spec`` (``{"file": path}`` or ``{"http": {...}}``; a bare path string is a file)."""
    if spec is None:
        if name == GRAMMAR:
            return RewriteSource(GRAMMAR)
        if name in PACKAGED:
            return RewriteSource(name, "file", str(PACKAGED[name]))
        raise ValueError(
            f"unknown rewrite source {name!r}; valid: {[GRAMMAR, *PACKAGED]}, or define it as "
            "{file: path} or {http: {base_url: ..., model: ...}}"
        )
    if isinstance(spec, (str, Path)):
        spec = {"file": str(spec)}
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in ("file", "http"):
        raise ValueError(f"rewrite source {name!r}: give {{file: path}} or {{http: {{...}}}}, got {spec!r}")
    kind, value = next(iter(spec.items()))
    if name == GRAMMAR or name in PACKAGED:
        raise ValueError(f"rewrite source name {name!r} is taken by the built-in one; choose another name")
    if kind == "file":
        path = PACKAGED.get(str(value), value)
        if not Path(path).is_file():
            raise FileNotFoundError(f"rewrite source {name!r}: no table file {path}")
        return RewriteSource(name, "file", str(path))
    if not isinstance(value, dict):
        raise ValueError(f"rewrite source {name!r}: http takes a mapping of {list(HTTP_KEYS)}, got {value!r}")
    unknown = sorted(set(value) - set(HTTP_KEYS))
    if unknown:
        raise ValueError(f"rewrite source {name!r}: unknown http keys {unknown}; valid: {list(HTTP_KEYS)}")
    for key in ("base_url", "model"):
        if not value.get(key):
            raise ValueError(f"rewrite source {name!r}: http needs a {key}")
    defaults = {"k": 4, "min_similarity": MIN_SIMILARITY}
    return RewriteSource(name, "http", http=tuple(sorted({**defaults, **value}.items())))


def rewrite_table(
    source: RewriteSource, instructions: list[str], variants: list[str]
) -> dict[str, dict[str, list[str]]]:
    """``source``'s rewrites of each instruction, per variant; an error names what is missing."""
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        raise ValueError(f"unknown rewrite variants {bad}; valid: {list(VARIANTS)}")
    if source.kind == GRAMMAR:
        raise ValueError("the grammar source has no table: its rewrites are the r0-r4 and multi perturbations")
    if source.kind == "file":
        teacher = FileTeacher(source.path)
        out: dict[str, dict[str, list[str]]] = {}
        missing = []
        for text in dict.fromkeys(instructions):
            entry = teacher.entry(text)
            have = {v: list(entry[v]) for v in variants if entry and v in entry}
            missing += [f"{v} of {text!r}" for v in variants if v not in have]
            out[text] = have
        if missing:
            shown = "; ".join(missing[:6]) + (f"; and {len(missing) - 6} more" if len(missing) > 6 else "")
            raise ValueError(f"rewrite source {source.describe()} has no rewrites for {shown}")
        return out
    teacher, k = source_teacher(source), int(dict(source.http)["k"])
    return {
        text: {v: teacher.paraphrases(text, k, variant=v) for v in variants} for text in dict.fromkeys(instructions)
    }


def source_teacher(source: RewriteSource) -> Teacher:
    """The source as a teacher; as MCSI's, its ``multi`` paraphrases (the grammar: its train
    partition, which evaluation rewrites never draw on). An endpoint's answers that drifted from
    the task are dropped (``min_similarity``; null keeps every valid answer)."""
    if source.kind == GRAMMAR:
        return GrammarTeacher("train")
    if source.kind == "file":
        return FileTeacher(source.path)
    h = dict(source.http)
    h.pop("k")
    threshold = h.pop("min_similarity")
    teacher = OpenAITeacher(**h)
    return teacher if threshold is None else SimilarityFilter(teacher, float(threshold))
