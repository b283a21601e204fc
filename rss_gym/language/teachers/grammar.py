"""The built-in grammar teacher: paraphrases from intents and the lexicon, one partition at a time."""

from __future__ import annotations

import numpy as np

from rss_gym.language.lexicon import PARTITIONS, lexicon
from rss_gym.language.parser import parse_instruction
from rss_gym.language.registry import perturb
from rss_gym.language.teachers.base import check_request
from rss_gym.tasks.intent import Intent, ObjectRef
from rss_gym.tasks.render import grammar, render_object

_JOINERS = {"train": [" and ", ", then "], "eval": [" and then ", "; after that, "]}


class GrammarTeacher:
    """Paraphrases an instruction by re-wording its intent from one lexicon ``partition``.

    The ``train`` and ``eval`` partitions share no sentence frame, so an MCSI policy trained on
    ``GrammarTeacher("train")`` is never scored on its own training phrasings by
    ``GrammarTeacher("eval")``. Deterministic per seed. Text the parser cannot read gets R0-style
    synonym substitutions instead.
    """

    def __init__(self, partition: str = "train"):
        if partition not in PARTITIONS:
            raise ValueError(f"unknown partition {partition!r}; valid partitions: {list(PARTITIONS)}")
        self.partition = partition

    def __repr__(self) -> str:
        return f"GrammarTeacher({self.partition!r})"

    def paraphrases(
        self, instruction: str, k: int, *, seed: int = 0, variant: str = "multi", intent: Intent | None = None
    ) -> list[str]:
        """``k`` rewrites, all distinct when the grammar has that many (else some repeat)."""
        check_request(k, variant)
        rng = np.random.default_rng(seed)
        intent = intent or parse_instruction(instruction)
        if variant == "multi" and intent is not None:
            make = lambda: self._sentence(intent, rng)  # noqa: E731
        else:
            name = "r0" if variant == "multi" else variant
            kwargs = {"partition": self.partition} if name in ("r0", "r1", "r2") else {}
            make = lambda: perturb(name, instruction, seed=rng, intent=intent, **kwargs)  # noqa: E731
        seen: dict[str, None] = {}
        for _ in range(50 * k):
            seen.setdefault(make(), None)
            if len(seen) == k:
                break
        out = list(seen)
        return [out[i % len(out)] for i in range(k)]

    # ---- wording ------------------------------------------------------------------------

    def _choice(self, rng: np.random.Generator, canonical: str, kind: str, key: str) -> str:
        options = [canonical, *lexicon().alternatives(kind, key, self.partition)]
        return options[int(rng.integers(len(options)))]

    def _object(self, ref: ObjectRef | None, rng: np.random.Generator) -> str:
        if ref is None:
            return "it"
        lex = lexicon()
        attrs = [self._choice(rng, a, "color", a) if a in lex.words["colors"] else a for a in ref.attributes]
        noun = self._choice(rng, ref.noun, "noun", ref.noun) if ref.noun in lex.nouns else ref.noun
        text = " ".join([*attrs, noun])
        if ref.relation:
            rel = grammar()["relations"][ref.relation]
            text += " " + rel.format(
                reference=render_object(ref.reference) if ref.reference else "",
                reference2=render_object(ref.reference2) if ref.reference2 else "",
            )
        return f"the {text}"

    def _verb(self, verb: str, rng: np.random.Generator) -> str:
        canonical = lexicon().verbs[verb]["parse"][0]
        return self._choice(rng, canonical, "verb", verb)

    def _clause(self, step: Intent, rng: np.random.Generator, frame: str | None) -> str:
        frames = lexicon().templates["paraphrase"]
        obj = self._object(step.object, rng)
        if step.verb == "pick_place":
            verb = self._verb("pick", rng)
            obj = f"{obj} and {self._verb('put', rng)} it"
        else:
            verb = self._verb(step.verb, rng)
        kind = "with_destination" if step.destination is not None else "without_destination"
        if frame is None:
            options = frames[kind][self.partition]
            frame = options[int(rng.integers(len(options)))]
        prep = ""
        if step.preposition:
            prep = self._choice(rng, grammar()["prepositions"][step.preposition], "preposition", step.preposition)
        return frame.format(verb=verb, object=obj, preposition=prep, destination=self._object(step.destination, rng))

    def _sentence(self, intent: Intent, rng: np.random.Generator) -> str:
        if not intent.steps:
            return self._clause(intent, rng, None)
        joiner = _JOINERS[self.partition][int(rng.integers(len(_JOINERS[self.partition])))]
        bare = {
            "with_destination": "{verb} {object} {preposition} {destination}",
            "without_destination": "{verb} {object}",
        }
        parts = [
            self._clause(s, rng, bare["with_destination" if s.destination is not None else "without_destination"])
            for s in intent.steps
        ]
        return joiner.join(parts)
