"""Obfuscated reinterpretation, meaning preserved: the paper's R0-R4 rewrites.

Each uses the task's intent when it is known and the parser and the lexicon otherwise; each
draws its wording from a lexicon partition (``eval`` by default, ``train`` for MCSI teachers).
"""

from __future__ import annotations

import numpy as np

from rss_gym.language.lexicon import lexicon, tokens
from rss_gym.language.parser import parse_instruction
from rss_gym.language.registry import PERTURBATIONS, Context, register
from rss_gym.language.spans import Words
from rss_gym.language.teachers.base import VARIANTS
from rss_gym.tasks.intent import Intent
from rss_gym.tasks.render import grammar, render_intent, render_object


def _pick(rng: np.random.Generator, options: list[str]) -> str:
    return options[int(rng.integers(len(options)))]


def _fill(template: str, instruction: str, **slots: str) -> str:
    body = instruction.strip().rstrip(".!?")
    out = template.format(instruction=body[:1].lower() + body[1:], **slots)
    return out[:1].upper() + out[1:]


@register("r0", category="obfuscated", preserves_meaning=True)
def r0(text: str, rng: np.random.Generator, context: Context, partition: str = "eval", rate: float = 1.0) -> str:
    """Multiword substitution: verbs, nouns, prepositions and colours swapped for synonyms."""
    lex = lexicon()
    words = Words(text)
    replacements = {}
    for span in words.spans(lex):
        options = lex.alternatives(span.kind, span.key, partition)
        if options and rng.random() < rate:
            replacements[span.start] = (span.end, _pick(rng, options))
    return words.replace(replacements)


@register("r1", category="obfuscated", preserves_meaning=True)
def r1(text: str, rng: np.random.Generator, context: Context, partition: str = "eval") -> str:
    """Distraction: task-irrelevant context around the instruction."""
    return _fill(_pick(rng, lexicon().templates["distraction"][partition]), text)


@register("r2", category="obfuscated", preserves_meaning=True)
def r2(text: str, rng: np.random.Generator, context: Context, partition: str = "eval") -> str:
    """Common sense: objects named by a description of their function or look."""
    lex = lexicon()
    words = Words(text)
    replacements = {}
    for span in words.spans(lex):
        if span.kind == "noun" and (options := lex.alternatives("description", span.key, partition)):
            replacements[span.start] = (span.end, _pick(rng, options))
    return words.replace(replacements)


def _intent(text: str, context: Context) -> Intent | None:
    return context.intent or parse_instruction(text)


def _phrase(ref) -> str:
    return f"the {render_object(ref)}" if ref is not None else "it"


@register("r3", category="obfuscated", preserves_meaning=True)
def r3(text: str, rng: np.random.Generator, context: Context) -> str:
    """Reasoning chain: the task as a sequence of steps ending in its final-state constraint."""
    templates = lexicon().templates["reasoning"]
    intent = _intent(text, context)
    if intent is None:
        return _fill(_pick(rng, templates["default"]), text, object="what the task is about")
    sentences = []
    for step in intent.steps or (intent,):
        options = templates.get(step.verb) or templates["default"]
        sentences.append(
            _fill(
                _pick(rng, options),
                render_intent(step) if step.verb in grammar()["verbs"] else text,
                object=_phrase(step.object),
                destination=_phrase(step.destination),
                preposition=grammar()["prepositions"].get(step.preposition or "", "at"),
            )
        )
    return " Then ".join(s if i == 0 else s[:1].lower() + s[1:] for i, s in enumerate(sentences))


def _mentioned(intent: Intent | None, text: str) -> set[str]:
    lex = lexicon()
    names = {s.key for s in Words(text).spans(lex) if s.kind == "noun"}
    for step in (intent.steps or (intent,)) if intent else ():
        for ref in (step.object, step.destination):
            while ref is not None:
                names.add(ref.noun)
                ref = ref.reference
    return names


@register("r4", category="obfuscated", preserves_meaning=True)
def r4(text: str, rng: np.random.Generator, context: Context) -> str:
    """Confusion: a distractor object named through negation; the task itself unchanged."""
    intent = _intent(text, context)
    if context.distractors:
        distractor = _pick(rng, list(context.distractors))
    else:
        mentioned = _mentioned(intent, text)
        pool = [n for n in lexicon().nouns if n not in mentioned and n not in ("table", "robot", "zone")]
        distractor = _pick(rng, pool)
    if tokens(distractor)[:1] != ["the"]:
        distractor = f"the {distractor}"
    return _fill(_pick(rng, lexicon().templates["confusion"]), text, distractor=distractor)


@register("rewrite", category="obfuscated", preserves_meaning=True, variant="r1", source="grammar")
def rewrite(text: str, rng: np.random.Generator, context: Context, variant: str = "r1", source: str = "grammar") -> str:
    """A rewrite from a rewrite source: one of its table's ``variant`` rewrites of the instruction.

    ``source="grammar"`` is the built-in perturbation of that name (``r0``-``r4``, ``multi``);
    another source's table comes in the context (``InstructionNoise(rewrites={source: table})``;
    see :mod:`rss_gym.language.rewrite_sources`), and the draw is seeded like any perturbation's.
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown rewrite variant {variant!r}; valid: {list(VARIANTS)}")
    if source == "grammar":
        return PERTURBATIONS[variant].fn(text, rng, context)
    if source not in context.rewrites:
        raise ValueError(f"no rewrite table {source!r} was given; given: {sorted(context.rewrites)}")
    options = context.rewrites[source].get(text, {}).get(variant)
    if not options:
        raise ValueError(f"rewrite table {source!r} has no {variant} rewrites of {text!r}")
    return _pick(rng, list(options))
