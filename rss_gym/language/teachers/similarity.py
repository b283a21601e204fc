"""Dropping paraphrases that drift too far from the seed instruction, by MiniLM similarity."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rss_gym.language.teachers.base import Teacher
from rss_gym.tasks.intent import Intent
from rss_gym.text_encoders import MiniLMEncoder


class SimilarityFilter:
    """Wraps a teacher; keeps rewrites whose cosine similarity to the instruction is >= ``threshold``.

    ``encode`` maps a list of strings to an (n, d) array; by default the frozen all-MiniLM-L6-v2
    encoder. It asks the teacher for more rewrites (up to ``max_rounds`` times as many) until
    ``k`` pass, and raises if none does.
    """

    def __init__(
        self,
        teacher: Teacher,
        threshold: float = 0.5,
        encode: Callable[[list[str]], np.ndarray] | None = None,
        max_rounds: int = 3,
    ):
        self.teacher, self.threshold, self.max_rounds = teacher, threshold, max_rounds
        self.encode = encode if encode is not None else MiniLMEncoder().encode_numpy

    def similarities(self, instruction: str, rewrites: list[str]) -> np.ndarray:
        emb = np.asarray(self.encode([instruction, *rewrites]), dtype=np.float64)
        emb /= np.linalg.norm(emb, axis=1, keepdims=True) + 1e-12
        return emb[1:] @ emb[0]

    def paraphrases(
        self, instruction: str, k: int, *, seed: int = 0, variant: str = "multi", intent: Intent | None = None
    ) -> list[str]:
        kept: dict[str, None] = {}
        for round_ in range(self.max_rounds):
            n = k * 2**round_
            rewrites = self.teacher.paraphrases(instruction, n, seed=seed + round_, variant=variant, intent=intent)
            sims = self.similarities(instruction, rewrites)
            for r, s in zip(rewrites, sims, strict=True):
                if s >= self.threshold:
                    kept.setdefault(r, None)
            if len(kept) >= k:
                break
        if not kept:
            raise ValueError(f"no rewrite of {instruction!r} reached similarity {self.threshold}")
        out = list(kept)
        return [out[i % len(out)] for i in range(k)]
