"""The tables' vocabulary, defined once: the paper's perturbation columns, the training kinds, and
the four methods a (training, gamma) pair stands for."""

from __future__ import annotations

from rss_gym.language.registry import parse_spec
from rss_gym.language.rewrite_sources import GRAMMAR

# The paper's column labels and the perturbation each stands for.
PERTURBATION_LABELS = {
    "Origin": "origin",
    "Multi": "multi",
    "Blank": "blank",
    "Rand": "rand",
    "M2": "mask:p=0.2",
    "M4": "mask:p=0.4",
    "M6": "mask:p=0.6",
    "M8": "mask:p=0.8",
    "Simple": "simple",
    "Swap": "swap",
    "R0": "r0",
    "R1": "r1",
    "R2": "r2",
    "R3": "r3",
    "R4": "r4",
}
DESTRUCTIVE_LABELS = ("Origin", "Multi", "Blank", "Rand", "M2", "M4", "M6", "M8", "Simple", "Swap")  # Table 1
OBFUSCATED_LABELS = ("R0", "R1", "R2", "R3", "R4")  # Table 2
# The columns a rewrite source other than the grammar provides, and their variants in its table.
REWRITE_VARIANTS = {**{label: label.lower() for label in OBFUSCATED_LABELS}, "Multi": "multi"}

TRAININGS = ("base", "mcsi")  # behaviour cloning alone, or with MCSI
METHODS = ("base", "+RAS", "+MCSI", "+RAS & MCSI")
# RAS with a guard (``ResidualSteering(guard=tau)``, docs/research/regimes.md): not one of the paper's four,
# so the tables show these only where a run has them.
GUARDED_METHODS = ("+guarded RAS", "+guarded RAS & MCSI")


def method_label(training: str, gamma: float, guard: float | None = None) -> str:
    """The method a policy of ``training`` (one of :data:`TRAININGS`) at ``gamma`` stands for;
    ``guard``: steered by guarded RAS with that tau."""
    if training not in TRAININGS:
        raise ValueError(f"unknown training {training!r}; valid trainings: {list(TRAININGS)}")
    steered = gamma != 1.0
    if guard is not None and not steered:
        raise ValueError(f"guard={guard:g} needs a steered gamma (not 1.0)")
    ras = "+guarded RAS" if guard is not None else "+RAS"
    if training == "mcsi":
        return f"{ras} & MCSI" if steered else "+MCSI"
    return ras if steered else "base"


def perturbation_spec(label: str) -> str:
    """The perturbation spec of a column label (``"M2"`` -> ``"mask:p=0.2"``); a spec stands for itself."""
    if label in PERTURBATION_LABELS:
        return PERTURBATION_LABELS[label]
    try:
        parse_spec(label)
    except ValueError as e:
        raise ValueError(
            f"unknown perturbation {label!r}; valid labels: {list(PERTURBATION_LABELS)}, or a spec ({e})"
        ) from None
    return label


def rewrite_spec(label: str, source: str = GRAMMAR) -> str:
    """The perturbation spec of a column under a rewrite source: the grammar's own perturbation, or
    ``rewrite:source=<name>,variant=<r0..r4|multi>`` for R0-R4 and Multi from another source."""
    if source == GRAMMAR or label not in REWRITE_VARIANTS:
        return perturbation_spec(label)
    return f"rewrite:source={source},variant={REWRITE_VARIANTS[label]}"
