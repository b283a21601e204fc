"""Canonical wording of an intent, from the templates in ``grammar.yaml``."""

from __future__ import annotations

from functools import cache
from importlib import resources

import yaml

from rss_gym.tasks.intent import Intent, ObjectRef


@cache
def grammar() -> dict:
    return yaml.safe_load(resources.files(__package__).joinpath("grammar.yaml").read_text())


def render_object(ref: ObjectRef) -> str:
    """``ObjectRef("cube", ("red",))`` -> ``"red cube"`` (no article)."""
    words = " ".join([*ref.attributes, ref.noun])
    if ref.relation is None:
        return words
    relations = grammar()["relations"]
    if ref.relation not in relations:
        raise ValueError(f"unknown relation {ref.relation!r}; valid relations: {sorted(relations)}")
    phrase = relations[ref.relation].format(
        reference=render_object(ref.reference) if ref.reference else "",
        reference2=render_object(ref.reference2) if ref.reference2 else "",
    )
    return f"{words} {phrase}"


def render_intent(intent: Intent) -> str:
    """The canonical instruction of an intent."""
    g = grammar()
    if intent.steps:
        return g["step_joiner"].join(render_intent(s) for s in intent.steps)
    if intent.verb not in g["verbs"]:
        raise ValueError(f"unknown verb {intent.verb!r}; valid verbs: {sorted(g['verbs'])}")
    prep = intent.preposition or ""
    if prep and prep not in g["prepositions"]:
        raise ValueError(f"unknown preposition {prep!r}; valid prepositions: {sorted(g['prepositions'])}")
    template = g["verbs"][intent.verb]
    if intent.destination is not None and "{destination}" not in template:
        template += " {preposition} the {destination}"
    return template.format(
        object=render_object(intent.object) if intent.object else "",
        destination=render_object(intent.destination) if intent.destination else "",
        preposition=g["prepositions"].get(prep, ""),
    )
