"""Beyond the paper: typing noise, case and punctuation noise, politeness and verbosity, OOD splits."""

from __future__ import annotations

from functools import cache
from importlib import resources

import numpy as np
import yaml

from rss_gym.language.lexicon import lexicon
from rss_gym.language.registry import Context, register

TYPO_KINDS = ("neighbor", "swap", "drop")
CASE_MODES = ("upper", "lower", "title", "random")


@cache
def _keyboard() -> dict[str, str]:
    return yaml.safe_load(resources.files(__package__).joinpath("lexicon/keyboard.yaml").read_text())


def _typo(word: str, kind: str, rng: np.random.Generator) -> str:
    if len(word) < 2:
        return word
    i = int(rng.integers(len(word)))
    if kind == "drop":
        return word[:i] + word[i + 1 :]
    if kind == "swap":
        i = min(i, len(word) - 2)
        return word[:i] + word[i + 1] + word[i] + word[i + 2 :]
    near = _keyboard().get(word[i].lower())
    if not near:
        return word
    c = near[int(rng.integers(len(near)))]
    return word[:i] + (c.upper() if word[i].isupper() else c) + word[i + 1 :]


@register("typo", category="noise", preserves_meaning=True, p=0.2)
def typo(
    text: str, rng: np.random.Generator, context: Context, p: float = 0.2, kinds: str | list[str] = TYPO_KINDS
) -> str:
    """Character typos (keyboard neighbour, swapped or dropped letter) in a share ``p`` of words."""
    kinds = [kinds] if isinstance(kinds, str) else list(kinds)
    bad = set(kinds) - set(TYPO_KINDS)
    if bad:
        raise ValueError(f"unknown typo kinds {sorted(bad)}; valid kinds: {list(TYPO_KINDS)}")
    words = text.split(" ")
    hits = rng.random(len(words)) < p
    return " ".join(
        _typo(w, kinds[int(rng.integers(len(kinds)))], rng) if h else w for w, h in zip(words, hits, strict=True)
    )


@register("case", category="noise", preserves_meaning=True)
def case(text: str, rng: np.random.Generator, context: Context, mode: str = "random", p: float = 0.3) -> str:
    """Case noise: all upper, all lower, title case, or each letter flipped with probability ``p``."""
    if mode not in CASE_MODES:
        raise ValueError(f"unknown case mode {mode!r}; valid modes: {list(CASE_MODES)}")
    if mode == "upper":
        return text.upper()
    if mode == "lower":
        return text.lower()
    if mode == "title":
        return text.title()
    flips = rng.random(len(text)) < p
    return "".join(c.swapcase() if f else c for c, f in zip(text, flips, strict=True))


@register("punct", category="noise", preserves_meaning=True)
def punct(text: str, rng: np.random.Generator, context: Context, p: float = 0.2) -> str:
    """Punctuation noise: the text's punctuation dropped, random marks inserted after words."""
    stripped = "".join(c for c in text if c.isalnum() or c.isspace() or c in "<>_-'")
    marks = [",", ".", "!", "...", ";", " -"]
    words = stripped.split()
    out = [w + (marks[int(rng.integers(len(marks)))] if rng.random() < p else "") for w in words]
    return " ".join(out)


def _wrap(template: str, text: str) -> str:
    body = text.strip().rstrip(".!?")
    out = template.format(instruction=body[:1].lower() + body[1:])
    return out[:1].upper() + out[1:]


@register("polite", category="noise", preserves_meaning=True)
def polite(text: str, rng: np.random.Generator, context: Context) -> str:
    """A politeness wrapper ("Could you ..., please?")."""
    options = lexicon().templates["politeness"]
    return _wrap(options[int(rng.integers(len(options)))], text)


@register("verbose", category="noise", preserves_meaning=True)
def verbose(text: str, rng: np.random.Generator, context: Context) -> str:
    """A verbosity wrapper ("Your task is the following: ...")."""
    options = lexicon().templates["verbosity"]
    return _wrap(options[int(rng.integers(len(options)))], text)


@register("heldout", category="ood", preserves_meaning=True, task_split="heldout")
def heldout(text: str, rng: np.random.Generator, context: Context) -> str:
    """Out-of-distribution transfer: the env samples its held-out tasks; the text is theirs, unchanged."""
    return text
