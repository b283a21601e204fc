"""``rss-gym compare RUN_DIR...``: runs side by side, one table of methods x runs (regimes).

Each run's Table 1 (its destructive perturbations, all suites pooled, then per suite), with every
method's difference from the same run's base and its 95% Newcombe interval on the episodes both
have; each run's gamma ablation; and the steering diagnostic: the instruction's share of the
policy's output in the steered episodes, and the perturbations whose instruction reads as the
null. Any run directory with ``results.jsonl`` works: the benchmark's, a regime config's, or
``rss-gym eval`` of a policy of your own.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from rss_gym.benchmark.analysis import (
    STEERED,
    compare,
    experiment_rows,
    format_gamma,
    group_by,
    mean_measure,
    method_rows,
    null_read_columns,
    ordered,
    perturbation_columns,
    tally,
)
from rss_gym.benchmark.regimes import run_regime
from rss_gym.evaluation.labels import GUARDED_METHODS, METHODS
from rss_gym.evaluation.results import EpisodeRow, read_rows
from rss_gym.tasks import suites as all_suites


class Run:
    """A run directory's rows and metadata, and the regime it ran in."""

    def __init__(self, run_dir: str | Path):
        self.dir = Path(run_dir)
        results = self.dir / "results.jsonl"
        if not results.is_file():
            raise FileNotFoundError(f"{results} not found: {self.dir} is no run directory")
        self.rows = read_rows(results)
        meta_path = self.dir / "run.json"
        self.meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
        regime = run_regime(self.dir, self.meta)
        self.regime = regime.label if regime else "regime not recorded"
        self.name = self.meta.get("name") or self.dir.name


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _change(rows: list[EpisodeRow], base: list[EpisodeRow]) -> str:
    c = compare(rows, base)
    if not (c.control.n and c.treated.n):
        return "-"
    lo, hi = c.interval
    return f"{100 * c.difference:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}]"


def _cell(rows: list[EpisodeRow], base: list[EpisodeRow] | None) -> str:
    t = tally(rows)
    if not t.n:
        return "-"
    low, high = t.interval
    text = f"{_pct(t.rate)} [{100 * low:.0f}-{100 * high:.0f}]"
    if base is not None and (change := _change(rows, base)) != "-":
        text += f" ({change})"
    return text


def _table1(run: Run, suite: str | None, column: str | None) -> dict[str, list[EpisodeRow]]:
    rows = method_rows(run.rows, "destructive", run.meta)
    rows = [r for r in rows if (suite is None or r.suite == suite) and (column is None or r.perturbation == column)]
    return group_by(rows, lambda r: r.method)


def methods_table(
    runs: Sequence[Run], suite: str | None = None, column: str | None = None, against: Run | None = None
) -> list[str]:
    """Runs x methods on Table 1's episodes (of ``suite`` and ``column`` if given); each change is
    from the run's own base, or from ``against``'s base (then on the cells the two runs share).
    The paper's four methods are columns always; guarded RAS's where a run has them."""
    present = {r.method for run in runs for r in run.rows}
    methods = [*METHODS, *(m for m in GUARDED_METHODS if m in present)]
    lines = [
        "| run | regime | episodes per method | " + " | ".join(methods) + " |",
        "|---|---|---:|" + "---:|" * len(methods),
    ]
    reference = None if against is None else _table1(against, suite, column).get("base")
    for run in runs:
        by_method = _table1(run, suite, column)
        base = by_method.get("base") if against is None else reference
        counts = sorted({len(v) for v in by_method.values()})
        n = "-" if not counts else f"{counts[0]:,}" if len(counts) == 1 else f"{counts[0]:,}-{counts[-1]:,}"
        cells = [_cell(by_method.get(m, []), None if m == "base" and against is None else base) for m in methods]
        lines.append(f"| {run.name} | {run.regime} | {n} | " + " | ".join(cells) + " |")
    return lines + [""]


def gamma_table(runs: Sequence[Run]) -> list[str]:
    """Each run's steering-coefficient ablation: success per training and gamma, pooled over its columns."""
    gammas = sorted({float(r.gamma) for run in runs for r in experiment_rows(run.rows, "gamma")})
    if not gammas:
        return []
    lines = [
        "| run | regime | training | " + " | ".join(f"γ {format_gamma(g)}" for g in gammas) + " |",
        "|---|---|---|" + "---:|" * len(gammas),
    ]
    for run in runs:
        rows = experiment_rows(run.rows, "gamma")
        for training, group in sorted(group_by(rows, lambda r: r.training).items()):
            by_gamma = group_by(group, lambda r: float(r.gamma))
            base = by_gamma.get(1.0)
            cells = [_cell(by_gamma[g], None if g == 1.0 else base) if g in by_gamma else "-" for g in gammas]
            lines.append(f"| {run.name} | {run.regime} | {training} | " + " | ".join(cells) + " |")
    return lines + [""]


def share_table(runs: Sequence[Run]) -> list[str]:
    """Mean instruction share of the steered episodes, per run, training and suite."""
    suites = ordered((r.suite for run in runs for r in run.rows), all_suites())
    lines = [
        "| run | regime | method | " + " | ".join(suites) + " |",
        "|---|---|---|" + "---:|" * len(suites),
    ]
    found = False
    for run in runs:
        steered = [
            r
            for r in method_rows(run.rows, "destructive", run.meta)
            if r.method in STEERED and "instruction_share" in r.measures
        ]
        for method, group in sorted(group_by(steered, lambda r: r.method).items()):
            found = True
            by_suite = group_by(group, lambda r: r.suite)
            cells = [f"{mean_measure(by_suite[s], 'instruction_share'):.3f}" if s in by_suite else "-" for s in suites]
            lines.append(f"| {run.name} | {run.regime} | {method} | " + " | ".join(cells) + " |")
    return lines + [""] if found else []


def per_suite_table(runs: Sequence[Run]) -> list[str]:
    """Per run and suite, what the base does with the instruction (Origin) and without it (Blank:
    the scene's prior alone), +RAS's and +MCSI's change from that base on Table 1, and the
    instruction's share of +RAS's output."""
    lines = [
        "| run | regime | suite | base, Origin | base, Blank | +RAS - base | +MCSI - base | instruction share (+RAS) |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for run in runs:
        rows = method_rows(run.rows, "destructive", run.meta)
        for suite in ordered((r.suite for r in rows), all_suites()):
            by_method = group_by([r for r in rows if r.suite == suite], lambda r: r.method)
            base = by_method.get("base", [])
            column = group_by(base, lambda r: r.perturbation)
            ras = [r for r in by_method.get("+RAS", []) if "instruction_share" in r.measures]
            cells = [
                _cell(column.get("Origin", []), None),
                _cell(column.get("Blank", []), None),
                _change(by_method.get("+RAS", []), base),
                _change(by_method.get("+MCSI", []), base),
                f"{mean_measure(ras, 'instruction_share'):.3f}" if ras else "-",
            ]
            lines.append(f"| {run.name} | {run.regime} | {suite} | " + " | ".join(cells) + " |")
    return lines + [""]


def null_inputs(runs: Sequence[Run]) -> list[str]:
    """Per run, the perturbations whose instruction reached the policy as its null in every call."""
    lines = []
    for run in runs:
        if not any("null_input" in r.measures for r in run.rows):
            continue
        read = [f"{label} ({100 * share:.0f}% of episodes)" for label, share in null_read_columns(run.rows).items()]
        lines.append(f"- {run.name} ({run.regime}): " + (", ".join(read) if read else "none"))
    return lines + [""] if lines else []


def against_sections(runs: Sequence[Run], against: Run) -> list[str]:
    """Every run's methods, its base included, against ``against``'s base: the contrast of two
    trainings, e.g. the paper's (its base rows from pi0 trained without dropout, its +RAS rows
    from a policy trained with it)."""
    lines = [
        f"## Against the base of {against.name} ({against.regime})",
        "",
        f"The same success rates; in parentheses, the change from the base of run {against.name} on the "
        "cells both runs have, with its 95% Newcombe interval (the two runs' episodes are matched by suite, "
        "task, initial state and perturbation, not by policy).",
        "",
        "### Table 1, all suites pooled",
        "",
        *methods_table(runs, against=against),
        *suite_tables(runs, "###", against),
    ]
    return lines


def suite_tables(runs: Sequence[Run], heading: str, against: Run | None = None) -> list[str]:
    """Table 1 of each suite the runs have, under ``heading``-level titles."""
    lines = []
    for suite in ordered((r.suite for run in runs for r in run.rows), all_suites()):
        lines += [f"{heading} Table 1, {suite}", "", *methods_table(runs, suite=suite, against=against)]
    return lines


def render_comparison(runs: Sequence[Run], against: Run | None = None) -> str:
    """The markdown of ``rss-gym compare`` (with ``--against``: also every run against that run's base)."""
    runs = list(runs)
    lines = [
        "# Runs side by side",
        "",
        "Success on Table 1's episodes (its destructive perturbations) per method, with its 95% Wilson "
        "interval; in parentheses, the change from the same run's base in points, with its 95% Newcombe "
        "interval, on the cells both have. An interval that excludes 0 is a clear difference.",
        "",
        "## Table 1, all suites pooled",
        "",
        *methods_table(runs),
    ]
    columns = list(dict.fromkeys(c for run in runs for c in perturbation_columns(run.rows, run.meta, "destructive")))
    if "Origin" in columns:
        lines += ["## Origin, all suites pooled", "", *methods_table(runs, column="Origin")]
    lines += [
        "## Per suite: the base with and without the instruction, and the methods against it",
        "",
        "Blank success is the scene's prior alone (the instruction removed); the changes are on all of "
        "Table 1's episodes of the suite.",
        "",
        *per_suite_table(runs),
    ]
    lines += suite_tables(runs, "##")
    if gamma := gamma_table(runs):
        lines += ["## Steering-coefficient ablation", "", "Pooled over the ablation's perturbations.", "", *gamma]
    if share := share_table(runs):
        lines += [
            "## The instruction's share of the output",
            "",
            "Mean over the steered episodes of Table 1 of ||cond - null|| / ||cond|| (a Gaussian's mean; a flow "
            "policy's velocity, averaged over the denoising steps): the paper's Proposition 1 says RAS helps where "
            "it is small.",
            "",
            *share,
        ]
    if null := null_inputs(runs):
        lines += ["## Instructions that read as the null", "", *null]
    if against is not None:
        lines += against_sections(runs, against)
    return "\n".join(lines).rstrip() + "\n"
