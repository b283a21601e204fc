"""The Teacher protocol: K paraphrases (or rewrites) of an instruction."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from rss_gym.tasks.intent import Intent

VARIANTS = ("multi", "r0", "r1", "r2", "r3", "r4")


@runtime_checkable
class Teacher(Protocol):
    """Gives ``k`` rewrites of ``instruction`` of a ``variant`` (``multi`` paraphrases, or R0-R4)."""

    def paraphrases(
        self, instruction: str, k: int, *, seed: int = 0, variant: str = "multi", intent: Intent | None = None
    ) -> list[str]: ...


def check_request(k: int, variant: str) -> None:
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; valid variants: {list(VARIANTS)}")
