"""Recovering a structured intent from free manipulation-instruction text."""

from __future__ import annotations

import re

from rss_gym.language.lexicon import Lexicon, lexicon, match, tokens
from rss_gym.tasks.intent import Intent, ObjectRef

PRONOUNS = {"it", "them", "that", "this one"}
_IT = ObjectRef("it")


def _noun_span(words: list[str], i: int, lex: Lexicon) -> int:
    """Length of the longest multiword noun form starting at ``words[i]`` (0 if none)."""
    for n in range(min(lex.max_noun_len, len(words) - i), 1, -1):
        if tuple(words[i : i + n]) in lex.noun_forms:
            return n
    return 0


def _find(words: list[str], forms, lex: Lexicon, start: int = 1) -> tuple[int, int, str] | None:
    """First position (from ``start``) where one of ``forms`` begins, outside multiword nouns."""
    i = 0
    while i < len(words):
        span = _noun_span(words, i, lex)
        if span:
            i += span
            continue
        m = match(words, i, forms) if i >= start else None
        if m:
            return i, m[0], m[1]
        i += 1
    return None


def _strip(words: list[str], forms) -> list[str]:
    while words and (m := match(words, 0, forms)):
        words = words[m[0] :]
    return words


def _attributes(words: list[str], lex: Lexicon) -> tuple[str, ...]:
    """Canonical attribute words: colours and nouns ("work surface center") by their canonical name."""
    words = [w for w in words if w not in lex.determiners and w != "and"]
    out, i = [], 0
    while i < len(words):
        n = max([k for k in range(1, len(words) - i + 1) if tuple(words[i : i + k]) in lex.noun_forms], default=0)
        if n:
            out.append(lex.noun_forms[tuple(words[i : i + n])])
            i += n
        else:
            out.append(lex.color_forms.get(words[i], words[i]))
            i += 1
    return tuple(out)


def _head(words: list[str], lex: Lexicon) -> ObjectRef | None:
    """Attributes and noun of a phrase with no relation in it ("the yellow and white mug")."""
    words = _strip(list(words), [((d,), "") for d in lex.determiners])
    if not words:
        return None
    for j in range(len(words)):
        noun = lex.noun_forms.get(tuple(words[j:]))
        if noun:
            return ObjectRef(noun, _attributes(words[:j], lex))
    *attrs, noun = words
    return ObjectRef(noun, _attributes(attrs, lex))


def _has_noun(ref: ObjectRef | None, lex: Lexicon) -> bool:
    return ref is not None and ref.noun not in lex.color_forms


def parse_object(words: list[str], lex: Lexicon | None = None) -> list[ObjectRef]:
    """The object(s) a noun phrase names: one, or several for "the X and the Y"; [] if none."""
    lex = lex or lexicon()
    words = _strip(list(words), [((d,), "") for d in lex.determiners])
    if not words:
        return []
    if " ".join(words) in PRONOUNS:
        return [_IT]
    found = _find(words, lex.relation_forms, lex)
    head, relation, refs = words, None, []
    if found:
        i, n, relation = found
        head, rest = words[:i], words[i + n :]
        parts = _split(rest, "and") if relation == "between" else [rest]
        refs = [r for p in parts for r in parse_object(p, lex)[:1]]
        if not refs:
            head, relation = words, None
    parts = _split(head, "and")
    heads = [_head(p, lex) for p in parts]
    if len(parts) > 1 and all(_has_noun(h, lex) for h in heads):
        return [h for h in heads if h is not None]
    ref = _head(head, lex)
    if ref is None:
        return []
    if relation:
        ref = ObjectRef(
            ref.noun, ref.attributes, relation, refs[0], refs[1] if relation == "between" and len(refs) > 1 else None
        )
    return [ref]


def _split(words: list[str], sep: str) -> list[list[str]]:
    parts, cur = [], []
    for w in words:
        if w == sep:
            parts.append(cur)
            cur = []
        else:
            cur.append(w)
    parts.append(cur)
    return [p for p in parts if p]


def _clauses(text: str, lex: Lexicon) -> list[list[str]]:
    """Clauses of ``text``: split at punctuation, and at "and" / "then" when a verb follows."""
    out = []
    for segment in re.split(r"[.;:!?,()\n]+", text):
        words = tokens(segment)
        start = 0
        for i, w in enumerate(words):
            if w in ("and", "then") and i > start:
                rest = _strip(words[i + 1 :], lex.fillers)
                if rest and match(rest, 0, lex.verb_forms):
                    out.append(words[start:i])
                    start = i + 1
        out.append(words[start:])
    return [c for c in out if c]


def _clause_intents(words: list[str], prev: list[Intent], lex: Lexicon) -> list[Intent]:
    words = _strip(words, lex.fillers)
    if not words or match(words, 0, lex.negations):
        return []
    m = match(words, 0, lex.verb_forms)
    if not m:
        return []
    n, verb = m
    words = words[n:]
    obj_words, prep, dest_words = words, None, []
    if lex.verbs[verb].get("destination"):
        found = _find(words, lex.preposition_forms, lex)
        if found:
            i, k, prep = found
            obj_words, dest_words = words[:i], words[i + k :]
    objects = parse_object(obj_words, lex)
    if not objects:
        return []
    last = prev[-1] if prev else None
    dest = None
    if prep:
        dests = parse_object(dest_words, lex) if dest_words else []
        dest = dests[0] if dests else None
        if (dest is None or dest == _IT) and last is not None:
            dest = last.object  # "put the bowl inside", "put the moka pot on it"
    out = []
    for obj in objects:
        if obj == _IT and last is not None and not (verb == "put" and last.verb == "pick"):
            obj = (last.destination or last.object) if verb in ("close", "open") else last.object
        out.append(Intent(verb=verb, object=obj, preposition=prep, destination=dest))
    return out


def parse_instruction(text: str) -> Intent | None:
    """The intent of a manipulation instruction, or None when no action on an object is found.

    >>> intent = parse_instruction("put the black bowl in the bottom drawer of the cabinet")
    >>> intent.verb, intent.object.noun, intent.object.attributes, intent.preposition, intent.destination.noun
    ('put', 'bowl', ('black',), 'in', 'drawer')
    >>> parse_instruction("Do something.") is None
    True
    """
    lex = lexicon()
    steps: list[Intent] = []
    for clause in _clauses(text, lex):
        for intent in _clause_intents(clause, steps, lex):
            if intent.verb == "put" and intent.object == _IT and steps and steps[-1].verb == "pick":
                pick = steps.pop()
                intent = Intent("pick_place", pick.object, intent.preposition, intent.destination)
            steps.append(intent)
    if not steps:
        return None
    return steps[0] if len(steps) == 1 else Intent(steps=tuple(steps))
