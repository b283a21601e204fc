"""Structured intents: what a task asks for, independent of how it is worded."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class ObjectRef:
    """A reference to an object: a noun, its attributes and, optionally, a spatial relation.

    ``ObjectRef("cube", ("black",), relation="left_of", reference=ObjectRef("plate"))`` is
    "the black cube to the left of the plate".
    """

    noun: str
    attributes: tuple[str, ...] = ()
    relation: str | None = None
    reference: ObjectRef | None = None
    reference2: ObjectRef | None = None

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ObjectRef:
        return cls(
            noun=d["noun"],
            attributes=tuple(d.get("attributes", ())),
            relation=d.get("relation"),
            reference=cls.from_dict(d["reference"]) if d.get("reference") else None,
            reference2=cls.from_dict(d["reference2"]) if d.get("reference2") else None,
        )


@dataclass(frozen=True)
class Intent:
    """What to do: a verb, the object acted on, where it goes (``preposition`` + ``destination``).

    A long task has no verb of its own and lists its ``steps``.
    """

    verb: str | None = None
    object: ObjectRef | None = None
    preposition: str | None = None
    destination: ObjectRef | None = None
    steps: tuple[Intent, ...] = field(default=())

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Intent:
        return cls(
            verb=d.get("verb"),
            object=ObjectRef.from_dict(d["object"]) if d.get("object") else None,
            preposition=d.get("preposition"),
            destination=ObjectRef.from_dict(d["destination"]) if d.get("destination") else None,
            steps=tuple(cls.from_dict(s) for s in d.get("steps", ())),
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict, without empty fields."""

        def prune(x):
            if isinstance(x, dict):
                return {k: prune(v) for k, v in x.items() if v not in (None, (), [], {})}
            if isinstance(x, (list, tuple)):
                return [prune(v) for v in x]
            return x

        return prune(asdict(self))
