"""The language lexicon: verbs, nouns, prepositions, relations and templates, read from data files."""

from __future__ import annotations

import re
from functools import cache
from importlib import resources

import yaml

PARTITIONS = ("train", "eval")


def tokens(text: str) -> list[str]:
    """Lower-case words of ``text`` (hyphens and apostrophes kept inside words)."""
    return re.findall(r"[a-z0-9]+(?:['\-][a-z0-9]+)*", text.lower())


def _phrases(items) -> list[tuple[str, ...]]:
    return [tuple(tokens(s)) for s in items]


def _longest_first(pairs) -> list[tuple[tuple[str, ...], str]]:
    return sorted(set(pairs), key=lambda p: (-len(p[0]), p[0], p[1]))


class Lexicon:
    """The data files, plus the look-up tables the parser and rewrites use (longest phrase first)."""

    def __init__(self, verbs: dict, nouns: dict, words: dict, templates: dict):
        self.verbs, self.nouns, self.words, self.templates = verbs, nouns, words, templates
        self.verb_forms = _longest_first((p, v) for v, e in verbs.items() for p in _phrases(e.get("parse", [])))
        self.preposition_forms = _longest_first(
            (p, key) for key, e in words["prepositions"].items() for p in _phrases(e["parse"])
        )
        self.relation_forms = _longest_first(
            (p, key) for key, forms in words["relations"].items() for p in _phrases(forms)
        )
        self.color_forms = {c: c for c in words["colors"]}
        for c, e in words["colors"].items():
            for part in PARTITIONS:
                for w in e.get(part, []):
                    self.color_forms[w] = c
        self.noun_forms: dict[tuple[str, ...], str] = {}
        for noun, e in nouns.items():
            forms = [noun]
            for field in ("synonyms", "descriptions"):
                for part in PARTITIONS:
                    forms += e.get(field, {}).get(part, [])
            for form in forms:
                t = tuple(tokens(form))
                for variant in (t, (*t[:-1], t[-1] + "s"), (*t[:-1], t[-1] + "es")):
                    self.noun_forms.setdefault(variant, noun)
        self.max_noun_len = max(len(t) for t in self.noun_forms)
        self.determiners = set(words["determiners"])
        self.fillers = _longest_first((p, "") for p in _phrases(words["fillers"]))
        self.negations = _longest_first((p, "") for p in _phrases(words["negations"]))

    def alternatives(self, kind: str, key: str, partition: str) -> list[str]:
        """The ``partition``'s alternative wordings of a verb, noun, description, preposition or colour."""
        if partition not in PARTITIONS:
            raise ValueError(f"unknown partition {partition!r}; valid partitions: {list(PARTITIONS)}")
        table = {
            "verb": lambda: self.verbs.get(key, {}).get(partition, []),
            "noun": lambda: self.nouns.get(key, {}).get("synonyms", {}).get(partition, []),
            "description": lambda: self.nouns.get(key, {}).get("descriptions", {}).get(partition, []),
            "preposition": lambda: self.words["prepositions"].get(key, {}).get(partition, []),
            "color": lambda: self.words["colors"].get(key, {}).get(partition, []),
            "relation": lambda: [],
        }
        if kind not in table:
            raise ValueError(f"unknown kind {kind!r}; valid kinds: {sorted(table)}")
        return list(table[kind]())


def match(words: list[str], i: int, forms: list[tuple[tuple[str, ...], str]]) -> tuple[int, str] | None:
    """The longest of ``forms`` starting at ``words[i]``: (its length, its key), or None."""
    for phrase, key in forms:
        if tuple(words[i : i + len(phrase)]) == phrase:
            return len(phrase), key
    return None


@cache
def lexicon() -> Lexicon:
    """The lexicon in ``rss_gym/language/lexicon/*.yaml``."""
    folder = resources.files(__package__).joinpath("lexicon")

    def load(name: str) -> dict:
        return yaml.safe_load(folder.joinpath(name).read_text())

    return Lexicon(load("verbs.yaml"), load("nouns.yaml"), load("words.yaml"), load("templates.yaml"))
