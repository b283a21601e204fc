"""The analysis of a run's result rows that the report and the plots share: success tallies,
matched comparisons, and the selection, grouping and ordering of rows into tables and curves.

Rates count an episode that ended in an error as a failure.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass

from rss_gym.benchmark.stats import newcombe_diff, wilson
from rss_gym.evaluation.labels import GUARDED_METHODS, METHODS
from rss_gym.evaluation.results import EpisodeRow

STEERED = frozenset({"+RAS", "+RAS & MCSI", *GUARDED_METHODS})
TRAINING_TITLES = {"base": "base + RAS", "mcsi": "MCSI + RAS"}
HELPED, HURT, UNCLEAR = "helped", "hurt", "no clear difference at this sample size"


@dataclass(frozen=True)
class Tally:
    """Successes out of ``n`` episodes."""

    successes: int = 0
    n: int = 0

    @property
    def rate(self) -> float | None:
        return self.successes / self.n if self.n else None

    @property
    def interval(self) -> tuple[float, float]:
        return wilson(self.successes, self.n)


def succeeded(row: EpisodeRow) -> bool:
    """Whether an episode counts as a success: it succeeded and did not end in an error."""
    return bool(row.success) and row.error is None


def tally(rows: Iterable[EpisodeRow]) -> Tally:
    rows = list(rows)
    return Tally(sum(succeeded(r) for r in rows), len(rows))


@dataclass(frozen=True)
class Comparison:
    """A treated group against a control group over the cells both have episodes in."""

    treated: Tally
    control: Tally

    @property
    def difference(self) -> float:
        return self.treated.rate - self.control.rate

    @property
    def interval(self) -> tuple[float, float]:
        return newcombe_diff(self.treated.successes, self.treated.n, self.control.successes, self.control.n)

    @property
    def verdict(self) -> str:
        low, high = self.interval
        return HELPED if low > 0 else HURT if high < 0 else UNCLEAR


def cell_key(row: EpisodeRow) -> tuple:
    """The conditions an episode is run under, apart from the method: matched episodes share it."""
    return (row.suite, row.task, row.init_state, row.perturbation, row.adapt_steps, row.flow_steps)


def compare(treated: Sequence[EpisodeRow], control: Sequence[EpisodeRow]) -> Comparison:
    """Pooled success of ``treated`` against ``control``, both restricted to the cells they share."""
    common = {cell_key(r) for r in treated} & {cell_key(r) for r in control}
    return Comparison(
        tally(r for r in treated if cell_key(r) in common), tally(r for r in control if cell_key(r) in common)
    )


# Selecting and ordering rows


def group_by(rows: Iterable[EpisodeRow], key: Callable[[EpisodeRow], Hashable]) -> dict[Hashable, list[EpisodeRow]]:
    groups = defaultdict(list)
    for row in rows:
        groups[key(row)].append(row)
    return dict(groups)


def ordered(values: Iterable[str], canonical: Sequence[str] = ()) -> list[str]:
    """The distinct ``values``: those of ``canonical`` in its order, then the others sorted."""
    present = set(values)
    return [v for v in canonical if v in present] + sorted(v for v in present if v not in canonical)


def numbers(values: Iterable[float | int | None]) -> list:
    """The distinct numbers of ``values``, sorted, ``None`` last."""
    return sorted(set(values), key=lambda v: (v is None, 0 if v is None else v))


def same_gamma(a: float | None, b: float | None) -> bool:
    return a is not None and b is not None and math.isclose(a, b, abs_tol=1e-9)


def experiment_rows(rows: Iterable[EpisodeRow], experiment: str) -> list[EpisodeRow]:
    return [r for r in rows if experiment in r.experiments]


def main_gamma(rows: Iterable[EpisodeRow], meta: dict) -> float | None:
    """The γ of the steered methods in the main tables: ``meta["gamma"]``, else the commonest steered γ."""
    if meta.get("gamma") is not None:
        return float(meta["gamma"])
    counts = Counter(float(r.gamma) for r in rows if r.method in STEERED)
    return min(counts, key=lambda g: (-counts[g], g)) if counts else None


def method_rows(rows: Iterable[EpisodeRow], experiment: str, meta: dict) -> list[EpisodeRow]:
    """The episodes of a main-table experiment: steered methods at the main γ, the others unsteered."""
    rows = experiment_rows(rows, experiment)
    gamma = main_gamma(rows, meta)

    def wanted(row: EpisodeRow) -> bool:
        if row.method in STEERED:
            return same_gamma(row.gamma, gamma)
        return row.method not in METHODS or same_gamma(row.gamma, 1.0)

    return [r for r in rows if wanted(r)]


def perturbation_columns(rows: Iterable[EpisodeRow], meta: dict, listing: str) -> list[str]:
    """The perturbation labels of ``rows``, in the order ``meta["columns"][listing]`` gives, others after."""
    present = list(dict.fromkeys(r.perturbation for r in rows))
    listed = (meta.get("columns") or {}).get(listing) or []
    return [c for c in listed if c in present] + [c for c in present if c not in listed]


def adapt_label(steps: int | None) -> str:
    return "no adaptation" if steps is None else f"{steps}-steps"


def columns_for(
    experiment: str, rows: Sequence[EpisodeRow], meta: dict
) -> tuple[list[str], Callable[[EpisodeRow], str]]:
    """The table columns of an experiment and the function giving the column of an episode."""
    if experiment == "ood":
        columns = [adapt_label(s) for s in numbers(r.adapt_steps for r in rows)]
        return columns, lambda r: adapt_label(r.adapt_steps)
    listing = "obfuscated" if experiment == "obfuscated" else "destructive"
    return perturbation_columns(rows, meta, listing), lambda r: r.perturbation


def format_gamma(gamma: float | None) -> str:
    if gamma is None:
        return "unknown"
    text = f"{gamma:g}"
    return text if any(ch in text for ch in ".e") else text + ".0"


def training_title(training: str) -> str:
    return TRAINING_TITLES.get(training, f"{training} + RAS")


def mean_measure(rows: Iterable[EpisodeRow], name: str) -> float | None:
    """The mean of an episode measure (``EpisodeRow.measures``) over the rows that have it."""
    values = [r.measures[name] for r in rows if name in r.measures]
    return sum(values) / len(values) if values else None


def null_read_columns(rows: Iterable[EpisodeRow]) -> dict[str, float]:
    """Per column (perturbation label), the share of its episodes whose instruction reached the
    policy as its null in every call (``measures.null_input`` 1.0); columns with none left out."""
    groups = group_by([r for r in rows if "null_input" in r.measures], lambda r: r.perturbation)
    shares = {label: sum(r.measures["null_input"] == 1.0 for r in g) / len(g) for label, g in groups.items()}
    return {label: share for label, share in shares.items() if share > 0}
