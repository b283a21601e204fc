"""Destructive overwriting, as the paper: origin, blank, simple, multi, rand, mask; and swap."""

from __future__ import annotations

import numpy as np

from rss_gym.language.lexicon import lexicon
from rss_gym.language.registry import Context, register
from rss_gym.language.teachers.grammar import GrammarTeacher


@register("origin", category="destructive", preserves_meaning=True)
def origin(text: str, rng: np.random.Generator, context: Context) -> str:
    """The instruction unchanged."""
    return text


@register("blank", category="destructive", preserves_meaning=False)
def blank(text: str, rng: np.random.Generator, context: Context) -> str:
    """The empty instruction."""
    return ""


@register("simple", category="destructive", preserves_meaning=False)
def simple(text: str, rng: np.random.Generator, context: Context, phrases: list[str] | str | None = None) -> str:
    """A generic command with no task content ("Do something.")."""
    if isinstance(phrases, str):
        phrases = [phrases]
    options = list(phrases) if phrases else lexicon().templates["simple"]
    return options[int(rng.integers(len(options)))]


@register("multi", category="destructive", preserves_meaning=True)
def multi(text: str, rng: np.random.Generator, context: Context, teacher=None) -> str:
    """A paraphrase drawn from the evaluation teacher (the built-in one's eval partition by default)."""
    teacher = teacher or GrammarTeacher("eval")
    seed = int(rng.integers(2**31))
    return teacher.paraphrases(text, 1, seed=seed, intent=context.intent)[0]


@register("rand", category="destructive", preserves_meaning=False)
def rand(text: str, rng: np.random.Generator, context: Context, keep_ends: bool = False) -> str:
    """The words in a random order (``keep_ends`` keeps the first and last, as the public code)."""
    words = text.split()
    if keep_ends and len(words) > 2:
        middle = words[1:-1]
        return " ".join([words[0], *(middle[i] for i in rng.permutation(len(middle))), words[-1]])
    return " ".join(words[i] for i in rng.permutation(len(words)))


@register("mask", category="destructive", preserves_meaning=False, p=0.4, token="<MASK>")
def mask(text: str, rng: np.random.Generator, context: Context, p: float = 0.4, token: str = "<MASK>") -> str:
    """Each word replaced by ``token`` with probability ``p`` (the paper's M2..M8: p = 0.2..0.8)."""
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"mask probability p must be in [0, 1], got {p}")
    words = text.split()
    hits = rng.random(len(words)) < p
    return " ".join(token if h else w for w, h in zip(words, hits, strict=True))


@register("swap", category="destructive", preserves_meaning=False)
def swap(text: str, rng: np.random.Generator, context: Context) -> str:
    """Another task's instruction (of the same suite): a policy that reads it does the other task."""
    options = [a for a in context.alternatives if a != text]
    if not options:
        raise ValueError(
            "swap needs the instructions of the other tasks (alternatives=...; the Tabletop envs report "
            "them in info['alternatives']), and got none that differs from the instruction"
        )
    return options[int(rng.integers(len(options)))]
