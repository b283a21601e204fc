"""The perturbation registry and ``perturb()``: apply a perturbation, or a composition, to a text."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rss_gym.instruction_space import INSTRUCTION_CHARSET, INSTRUCTION_MAX_LENGTH, sanitize
from rss_gym.tasks.intent import Intent

CATEGORIES = ("destructive", "obfuscated", "ood", "noise")
DRAWS = ("episode", "step")


@dataclass(frozen=True)
class Perturbation:
    """A named instruction perturbation and what it is.

    ``fn(text, rng, context, **params) -> str``; ``context`` holds what is known beyond the text
    (the task's ``intent``, ``distractors`` in the scene, the ``alternatives``: the instructions
    of the suite's other tasks). ``draw`` says whether an env wrapper
    draws it once per episode or anew each step. ``task_split``, for the out-of-distribution
    entries, is the task split the env must sample from.
    """

    name: str
    fn: Callable[..., str]
    category: str
    preserves_meaning: bool
    draw: str
    description: str
    defaults: dict[str, Any] = field(default_factory=dict)
    task_split: str | None = None


@dataclass(frozen=True)
class Context:
    intent: Intent | None = None
    distractors: tuple[str, ...] = ()
    alternatives: tuple[str, ...] = ()
    # rewrite tables by source name, {instruction: {variant: [rewrites]}} (see rewrite_sources)
    rewrites: Mapping[str, Mapping[str, Mapping[str, Sequence[str]]]] = field(default_factory=dict)


PERTURBATIONS: dict[str, Perturbation] = {}


def register(
    name: str,
    *,
    category: str,
    preserves_meaning: bool,
    draw: str = "episode",
    task_split: str | None = None,
    **defaults: Any,
):
    """Decorator adding a perturbation function to :data:`PERTURBATIONS`."""
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}; valid categories: {list(CATEGORIES)}")
    if draw not in DRAWS:
        raise ValueError(f"unknown draw {draw!r}; valid draws: {list(DRAWS)}")

    def deco(fn):
        doc = (fn.__doc__ or "").strip().splitlines()
        PERTURBATIONS[name] = Perturbation(
            name, fn, category, preserves_meaning, draw, doc[0] if doc else "", defaults, task_split
        )
        return fn

    return deco


def _value(raw: str) -> Any:
    low = raw.lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(raw)
        except ValueError:
            pass
    return raw


def parse_spec(spec: str) -> list[tuple[str, dict[str, Any]]]:
    """``"r1+mask:p=0.2"`` -> ``[("r1", {}), ("mask", {"p": 0.2})]``."""
    steps = []
    for part in spec.split("+"):
        name, _, args = part.strip().partition(":")
        params = {}
        for kv in filter(None, args.split(",")):
            key, eq, val = kv.partition("=")
            if not eq:
                raise ValueError(f"bad parameter {kv!r} in {spec!r}; write name:key=value,key=value")
            params[key.strip()] = _value(val.strip())
        if name not in PERTURBATIONS:
            raise ValueError(f"unknown perturbation {name!r}; valid perturbations: {sorted(PERTURBATIONS)}")
        steps.append((name, params))
    if not steps:
        raise ValueError("empty perturbation spec")
    return steps


def format_spec(name: str, params: dict[str, Any] | None = None) -> str:
    """``("mask", {"p": 0.2})`` -> ``"mask:p=0.2"``, the inverse of :func:`parse_spec` for one step."""
    if not params:
        return name
    if "+" in name or ":" in name:
        raise ValueError(f"give a composition's parameters inline, e.g. 'r1+mask:p=0.2', not as keywords: {params}")
    return name + ":" + ",".join(f"{k}={v}" for k, v in sorted(params.items()))


def _typed(name: str, key: str, value: Any, default: Any) -> Any:
    """``value`` as its default's kind: ``mask:p=abc`` is an error here, not a crash later."""
    if isinstance(default, str):
        return str(value)  # "token=3" parses as a number
    if isinstance(default, bool) and not isinstance(value, bool):
        raise ValueError(f"{name}: {key} must be true or false, got {value!r}")
    if isinstance(default, (int, float)) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name}: {key} must be a number, got {value!r}")
        if isinstance(default, int) and not isinstance(value, int):
            raise ValueError(f"{name}: {key} must be a whole number, got {value!r}")
    return value


def resolve(spec: str, params: dict[str, Any] | None = None) -> list[tuple[Perturbation, dict[str, Any]]]:
    """The perturbations of a spec, each with its parameters (``params`` go to a single one)."""
    steps = parse_spec(spec)
    if params:
        if len(steps) > 1:
            raise ValueError(f"give a composition's parameters inline, e.g. 'r1+mask:p=0.2', not as keywords: {params}")
        steps[0][1].update(params)
    out = []
    for name, p in steps:
        entry = PERTURBATIONS[name]
        signature = inspect.signature(entry.fn).parameters
        accepted = set(signature) - {"text", "rng", "context"}
        unknown = set(p) - accepted
        if unknown:
            raise ValueError(f"{name} takes no parameter {sorted(unknown)}; its parameters: {sorted(accepted)}")
        given = {k: _typed(name, k, v, entry.defaults.get(k, signature[k].default)) for k, v in p.items()}
        out.append((entry, {**entry.defaults, **given}))
    return out


def perturb(
    name: str,
    text: str,
    *,
    seed: int | np.random.Generator | None,
    intent: Intent | None = None,
    distractors: tuple[str, ...] | list[str] = (),
    alternatives: tuple[str, ...] | list[str] = (),
    rewrites: Mapping[str, Mapping[str, Mapping[str, Sequence[str]]]] | None = None,
    charset: str = INSTRUCTION_CHARSET,
    max_length: int = INSTRUCTION_MAX_LENGTH,
    **params: Any,
) -> str:
    """Apply perturbation ``name`` (or a composition such as ``"r1+mask:p=0.2"``) to ``text``.

    ``seed`` makes it reproducible; ``intent`` (the task's, when known) and ``distractors``
    (other objects in the scene) inform the rewrites; ``alternatives`` (the other tasks'
    instructions) are what ``swap`` draws from; ``rewrites`` (tables by source name) are what
    ``rewrite`` draws from. The result stays within ``charset`` and
    ``max_length``.

    >>> perturb("mask", "put the bowl on the plate", p=0.4, seed=0)
    'put <MASK> <MASK> <MASK> the plate'
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    context = Context(intent, tuple(distractors), tuple(alternatives), rewrites or {})
    out = str(text)
    for entry, p in resolve(name, params):
        out = entry.fn(out, rng, context, **p)
    return sanitize(out, charset, max_length)
