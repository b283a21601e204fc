"""The regime a run's steering is tested in: the policy's action head and its null convention.

RAS combines a conditional and a null output, so what it does depends on what the null is to the
policy. Three conventions, named from what the policy was trained with:

- ``learned``: a dedicated null token (``null_instruction: token``) trained by condition dropout;
  no text reaches it, so it is a scene prior. rss-gym's default.
- ``trained-empty``: the empty instruction as the null, trained by condition dropout. The paper's
  released code (Doo-mon/RSS, ``Pi0_CFG``: ``cfg_dropout`` 0.1, the null prompt ``""``).
- ``untrained``: the empty instruction as the null with no condition dropout, so the null branch
  is an input the policy never saw: openpi's pi0 fine-tuned as released (no prompt dropout in
  ``compute_loss``) and steered with ``""``.

(A null token with no dropout is ``untrained-token``: its embedding is never trained.)

The packaged regime configs (``rss-gym benchmark --config flow-untrained``, ...) are the quick
preset with one head and one convention each; ``rss-gym compare`` puts their runs side by side.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

REGIME_DIR = Path(__file__).with_name("regimes")

NULL_CONVENTIONS = {
    "learned": "a dedicated learned null token, trained by condition dropout, that no text reaches",
    "trained-empty": "the empty instruction, trained by condition dropout (the paper's released Pi0_CFG)",
    "untrained": "the empty instruction, never seen in training (no condition dropout; openpi's pi0 as released)",
    "untrained-token": "a null token never trained (no condition dropout): its initial embedding",
}
# What Blank (the empty instruction) is to each convention's null.
BLANK = {
    "learned": "Blank sends the empty text, which is not the null, so +RAS can move Blank",
    "trained-empty": "Blank reads as the null (the paper's code sends ' ', which openpi's tokenizer strips to "
    "the null's tokens, as our encoders embed ' ' as ''), so +RAS under Blank is the base policy by construction",
    "untrained": "Blank reads as the null, so +RAS under Blank is the base policy by construction",
    "untrained-token": "Blank sends the empty text, which is not the null",
}


def regimes() -> list[str]:
    """The names of the packaged regime configs."""
    return sorted(p.stem for p in REGIME_DIR.glob("*.yaml"))


def regime_config(name: str) -> Path:
    """The packaged config of the regime ``name``, or an error naming the valid ones."""
    path = REGIME_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"no config file or packaged regime {name!r}; packaged regimes: {regimes()}")
    return path


def null_convention(null_instruction: str, cond_dropout: float | None) -> str:
    """The convention (a key of :data:`NULL_CONVENTIONS`) of a policy trained with these; with the
    dropout not recorded, the null alone (``token`` or ``empty``)."""
    if cond_dropout is None:
        return null_instruction
    if null_instruction == "token":
        return "learned" if cond_dropout > 0 else "untrained-token"
    return "trained-empty" if cond_dropout > 0 else "untrained"


@dataclass(frozen=True)
class Regime:
    """A run's policy head and null convention, as its config or its checkpoints record them."""

    head: str
    null_instruction: str
    cond_dropout: float | None  # None: not recorded (a checkpoint saved without its training config)
    horizon: int = 1
    execute: int = 1

    @property
    def convention(self) -> str:
        return null_convention(self.null_instruction, self.cond_dropout)

    @property
    def label(self) -> str:
        """Short, for a table: e.g. ``flow (H 8, k 4), trained-empty null``."""
        head = f"{self.head} (H {self.horizon}, k {self.execute})" if self.head == "flow" else self.head
        return f"{head}, {self.convention} null"

    def describe_null(self) -> str:
        c = self.convention
        if c not in NULL_CONVENTIONS:
            what = "a dedicated learned token" if c == "token" else "the empty instruction"
            return f"{c}: {what} (condition dropout not recorded)"
        return (
            f"{c}: {NULL_CONVENTIONS[c]} (null_instruction {self.null_instruction}, condition dropout "
            f"{self.cond_dropout:g}); {BLANK[c]}"
        )


def run_regime(run_dir: Path | None, meta: dict) -> Regime | None:
    """The regime of a run: from its config (a benchmark run), else from the checkpoint it
    evaluated (``rss-gym eval``) or those in ``run_dir/policies``; None if none records it, or
    its checkpoints differ."""
    config = meta.get("config") or {}
    policy, train = config.get("policy") or {}, config.get("train") or {}
    if policy.get("head") and "cond_dropout" in train:
        flow = policy["head"] == "flow"
        return Regime(
            policy["head"],
            policy.get("null_instruction", "empty"),
            float(train["cond_dropout"]),
            policy.get("horizon", 8) if flow else 1,
            policy.get("execute", 1) if flow else 1,
        )
    source = str(meta.get("policy") or "").removeprefix("ckpt:")
    configs = [Path(source) / "config.json"] if source else []
    configs += sorted((run_dir / "policies").glob("*/*/config.json")) if run_dir else []
    found = set()
    for path in configs:
        if path.is_file():
            saved = json.loads(path.read_text())
            p, t = saved.get("policy") or {}, saved.get("train") or {}
            if p.get("head"):
                dropout = t.get("cond_dropout")
                found.add(
                    Regime(
                        p["head"],
                        p.get("null_instruction", "empty"),  # checkpoints from before the choice: ""
                        None if dropout is None else float(dropout),
                        p.get("horizon", 1),
                        p.get("execute", 1),
                    )
                )
    return found.pop() if len(found) == 1 else None
