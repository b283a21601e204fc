"""The report of a benchmark run: ``report.md`` with the paper's tables, findings in words and links to the plots.

:func:`render_report` turns the rows of ``results.jsonl`` and the metadata of ``run.json`` into markdown;
:func:`write_report` reads a run directory, draws the plots and writes ``report.md``. Rates count an
episode that ended in an error as a failure; such episodes are also listed in an "Errors" section.
"""

from __future__ import annotations

import datetime
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

from rss_gym.atomic_files import atomic_text
from rss_gym.benchmark.analysis import (
    HELPED,
    HURT,
    STEERED,
    UNCLEAR,
    Tally,
    columns_for,
    compare,
    experiment_rows,
    format_gamma,
    group_by,
    main_gamma,
    mean_measure,
    method_rows,
    null_read_columns,
    numbers,
    ordered,
    perturbation_columns,
    same_gamma,
    tally,
    training_title,
)
from rss_gym.benchmark.plots import plot_all
from rss_gym.benchmark.regimes import Regime, run_regime
from rss_gym.benchmark.stats import newcombe_diff
from rss_gym.evaluation.labels import METHODS, REWRITE_VARIANTS, TRAININGS
from rss_gym.evaluation.results import EpisodeRow, read_rows
from rss_gym.language.registry import PERTURBATIONS, parse_spec
from rss_gym.tasks import suites as all_suites

MAIN_EXPERIMENTS = {  # experiment: (table, subject)
    "destructive": ("Table 1", "destructive perturbations"),
    "obfuscated": ("Table 2", "obfuscated instructions"),
    "ood": ("Table 4", "out-of-distribution instructions, few-step adaptation"),
}
ERRORS_LISTED = 5

READING_NOTE = (
    "Cells give the success rate in %, for non-base rows the change against the base row in percentage points "
    "in parentheses, and the 95% interval in whole % in brackets; the best value of each column is in bold. "
    "Average is the mean of the column rates, its interval is over all the episodes of the row. "
    "Episodes that ended in an error count as failures. "
    "Intervals are 95% Wilson score intervals for rates and 95% Newcombe hybrid score intervals for differences; "
    "cells of the quick preset hold few episodes, so their intervals are wide."
)


# Tables


def _signed(value: float) -> str:
    value = round(value, 1)
    return f"{0.0 if value == 0 else value:+.1f}"


def _percent(t: Tally) -> str:
    return f"{100 * t.rate:.1f}% ({t.successes}/{t.n})"


def _row_values(
    rows: list[EpisodeRow], columns: list[str], column_of: Callable[[EpisodeRow], str]
) -> tuple[list[tuple], bool]:
    """(value, tally) for each column and then the Average (``None`` for an empty cell), and whether every
    column has episodes: an Average over fewer columns is not compared with the others."""
    by_column = group_by(rows, column_of)
    cells = [tally(by_column.get(c, ())) for c in columns]
    rates = [t.rate for t in cells if t.n]
    average = sum(rates) / len(rates) if rates else None
    pooled = tally(r for c in columns for r in by_column.get(c, ()))
    return [(t.rate, t) for t in cells] + [(average, pooled)], len(rates) == len(columns)


def _format_cell(value: float | None, t: Tally, bold: bool, change: float | None, mark: str = "") -> str:
    if value is None:
        return "–"
    text = f"{100 * value:.1f}"
    if bold:
        text = f"**{text}**"
    text += mark
    if change is not None:
        text += f" ({_signed(100 * change)})"
    low, high = t.interval
    return f"{text} [{round(100 * low)}–{round(100 * high)}]"


def success_table(
    label: str,
    groups: dict[str, list[EpisodeRow]],
    columns: list[str],
    column_of: Callable[[EpisodeRow], str],
    baseline: str | None = None,
) -> list[str]:
    """Markdown lines of a table with one line per group and one column per label, then Average.

    Changes are shown against the ``baseline`` group; a line under the table says how many episodes a cell holds.
    """
    values, complete = {}, {}
    for name, rows in groups.items():
        values[name], complete[name] = _row_values(rows, columns, column_of)
    width = len(columns) + 1

    def comparable(name: str, i: int) -> bool:
        return values[name][i][0] is not None and (i < len(columns) or complete[name])

    best = [
        max((round(100 * values[n][i][0], 1) for n in values if comparable(n, i)), default=None) for i in range(width)
    ]
    lines = ["| " + " | ".join([label, *columns, "Average"]) + " |", "|---" + "|---:" * width + "|"]
    for name, row in values.items():
        cells = []
        for i, (value, t) in enumerate(row):
            change = None
            if baseline in values and name != baseline and comparable(name, i) and comparable(baseline, i):
                change = value - values[baseline][i][0]
            bold = comparable(name, i) and round(100 * value, 1) == best[i]
            cells.append(_format_cell(value, t, bold, change, mark="" if comparable(name, i) else "†"))
        lines.append("| " + " | ".join([name, *cells]) + " |")
    sizes = sorted({t.n for row in values.values() for _, t in row[:-1] if t.n}) or [0]
    notes = [f"Episodes per cell: {sizes[0] if len(sizes) == 1 else f'{sizes[0]} to {sizes[-1]}'}."]
    errors = sum(r.error is not None for rows in groups.values() for r in rows)
    if errors:
        notes.append(f"Episodes that ended in an error, counted as failures: {errors}.")
    if not all(complete.values()):
        notes.append("† Average over only the columns this row has episodes in; not compared with the others.")
    return [*lines, "", " ".join(notes), ""]


def _methods_table(rows: list[EpisodeRow], columns: list[str], column_of: Callable[[EpisodeRow], str]) -> list[str]:
    by_method = group_by(rows, lambda r: r.method)
    groups = {m: by_method[m] for m in ordered(by_method, METHODS)}
    return success_table("Method", groups, columns, column_of, baseline="base")


def planned(meta: dict, experiment: str) -> bool:
    """Whether the run planned ``experiment``: ``meta["experiments"]`` lists them (``rss-gym eval``),
    or the benchmark config switches them on; a run.json saying neither plans every one."""
    if "experiments" in meta:
        return experiment in meta["experiments"]
    config = (meta.get("config") or {}).get("experiments")
    if isinstance(config, dict):
        return config.get(experiment) is not None
    return True


def _suites_text(rows: list[EpisodeRow]) -> str:
    suites = ordered((r.suite for r in rows), all_suites())
    return "All suites pooled" if len(suites) > 1 else f"Suite `{suites[0]}`" if suites else "No suite"


def _steering_text(rows: list[EpisodeRow], every: list[EpisodeRow], meta: dict) -> str:
    if not any(r.method in STEERED for r in rows):
        return "no steered method in these episodes"
    return f"steered methods at γ = {format_gamma(main_gamma(every, meta))}"


def _outside_the_set(columns: list[str], rows: list[EpisodeRow], category: str) -> list[str]:
    """The columns of a table whose perturbations are not of its ``category`` (Origin aside), e.g.
    ``typo`` (noise, keeping the meaning) in the destructive table."""
    by_column = group_by(rows, lambda r: r.perturbation)
    out = []
    for column in columns:
        cell = by_column.get(column)
        if not cell:
            continue
        try:
            names = [name for name, _ in parse_spec(cell[0].perturbation_spec)]
        except ValueError:
            continue
        kinds = {PERTURBATIONS[n].category for n in names if n != "origin"}
        if kinds and kinds != {category}:
            keeps = all(PERTURBATIONS[n].preserves_meaning for n in names)
            meaning = "keeps the task's meaning" if keeps else "changes what the task is"
            out.append(f"`{column}` ({', '.join(sorted(kinds))}; {meaning})")
    return out


def _not_run(experiment: str) -> list[str]:
    return [f"Not run: no episodes of experiment `{experiment}`.", ""]


def _none_at_main_gamma(experiment: str) -> list[str]:
    return [f"No episodes of experiment `{experiment}` at the main γ or unsteered.", ""]


def _main_section(rows: list[EpisodeRow], meta: dict, experiment: str) -> list[str]:
    title = "{}: {}".format(*MAIN_EXPERIMENTS[experiment])
    lines = [f"## {title}", ""]
    every = experiment_rows(rows, experiment)
    if not every:
        return lines + _not_run(experiment)
    selected = method_rows(rows, experiment, meta)
    if not selected:
        return lines + _none_at_main_gamma(experiment)
    columns, column_of = columns_for(experiment, selected, meta)
    lines += [f"{_suites_text(selected)}; {_steering_text(selected, every, meta)}.", ""]
    outside = _outside_the_set(columns, selected, experiment) if experiment != "ood" else []
    if outside:
        lines += [f"Columns outside the {experiment} set: {', '.join(outside)}.", ""]
    lines += _methods_table(selected, columns, column_of)
    if len(every) > len(selected):
        lines += [f"{len(every) - len(selected)} episodes of this experiment at other γ values are not shown.", ""]
    suites = ordered((r.suite for r in selected), all_suites())
    if len(suites) > 1:
        for suite in suites:
            lines += [f"### {title}: suite `{suite}`", ""]
            lines += _methods_table([r for r in selected if r.suite == suite], columns, column_of)
    return lines


def _gamma_label(gamma: float) -> str:
    return f"{format_gamma(gamma)} (no steering)" if same_gamma(gamma, 1.0) else format_gamma(gamma)


def _gamma_section(rows: list[EpisodeRow], meta: dict) -> list[str]:
    lines = ["## Steering-coefficient ablation", ""]
    every = experiment_rows(rows, "gamma")
    if not every:
        return lines + _not_run("gamma")
    columns = perturbation_columns(every, meta, "destructive")
    by_training = group_by(every, lambda r: r.training)
    for training in ordered(by_training, TRAININGS):
        by_gamma = group_by(by_training[training], lambda r: float(r.gamma))
        groups = {_gamma_label(g): by_gamma[g] for g in numbers(by_gamma)}
        lines += [f"### {training_title(training)}", ""]
        lines += success_table("γ", groups, columns, lambda r: r.perturbation)
    return lines


def _share_section(rows: list[EpisodeRow], meta: dict) -> list[str]:
    """The steering diagnostic of Table 1's steered episodes: the instruction's mean share of the
    output per suite and column, and the columns whose instruction reads as the null."""
    selected = method_rows(rows, "destructive", meta)
    steered = [r for r in selected if r.method in STEERED and "instruction_share" in r.measures]
    if not steered:
        return []
    columns = perturbation_columns(steered, meta, "destructive")
    lines = [
        "## The instruction's share of the output",
        "",
        "Table 1's steered episodes: the mean over each episode's policy calls of ||cond - null|| / ||cond|| (a "
        "Gaussian's mean; a flow policy's velocity, averaged over its denoising steps). The paper's Proposition 1 "
        "says RAS helps where this share is small (the scene dominates the output).",
        "",
        "| method | suite | " + " | ".join(columns) + " |",
        "|---|---|" + "---:|" * len(columns),
    ]
    for method, by_method in sorted(group_by(steered, lambda r: r.method).items()):
        groups = group_by(by_method, lambda r: r.suite)
        for suite in [*ordered(groups, all_suites()), "all"]:
            group = by_method if suite == "all" else groups[suite]
            if suite == "all" and len(groups) < 2:
                continue
            by_column = group_by(group, lambda r: r.perturbation)
            cells = [
                f"{v:.3f}" if (v := mean_measure(by_column.get(c, []), "instruction_share")) is not None else "-"
                for c in columns
            ]
            lines.append(f"| {method} | {suite} | " + " | ".join(cells) + " |")
    read = [f"{c} ({100 * share:.0f}%)" for c, share in null_read_columns(selected).items()]
    lines += [
        "",
        "Episodes whose instruction reached the policy as its null does: "
        + (", ".join(read) if read else "none")
        + ".",
        "",
    ]
    return lines


LOW_TASK = 0.7  # a task under this Origin success rate is named under the per-task table


def _per_task_section(rows: list[EpisodeRow], meta: dict) -> list[str]:
    """Table 1's Origin episodes per task and method (successes / episodes), then each method's
    lowest task and its tasks under ``LOW_TASK``: a suite's rate can hide a task that always fails."""
    origin = [r for r in method_rows(rows, "destructive", meta) if r.perturbation == "Origin"]
    if not origin:
        return []
    by_method = group_by(origin, lambda r: r.method)
    methods = ordered(by_method, METHODS)
    suites = ordered((r.suite for r in origin), all_suites())
    by_task = group_by(origin, lambda r: (suites.index(r.suite), r.task))
    lines = [
        "## Origin per task",
        "",
        "Table 1's Origin episodes (the instruction unchanged), per task: successes / episodes.",
        "",
        "| suite | task | instruction | " + " | ".join(methods) + " |",
        "|---|---|---|" + "---:|" * len(methods),
    ]
    per_method: dict[str, list[tuple[str, Tally]]] = {m: [] for m in methods}
    for key in sorted(by_task):
        task_rows = by_task[key]
        first = task_rows[0]
        cells = []
        for method in methods:
            t = tally(r for r in task_rows if r.method == method)
            cells.append(f"{t.successes}/{t.n}" if t.n else "–")
            if t.n:
                per_method[method].append((first.task_id, t))
        instruction = first.instruction_original.replace("|", "\\|")
        lines.append(f"| {first.suite} | {first.task_id} | {instruction} | " + " | ".join(cells) + " |")
    lines.append("")
    for method in methods:
        tasks = per_method[method]
        lowest = min(t.rate for _, t in tasks)
        named = [f"`{label}` {t.successes}/{t.n}" for label, t in tasks if t.rate == lowest]
        low = [f"`{label}` {t.successes}/{t.n}" for label, t in tasks if t.rate < LOW_TASK]
        lines.append(
            f"- {method}: lowest task {', '.join(named)} ({100 * lowest:.0f}%); "
            f"{len(low)} of {len(tasks)} tasks under {100 * LOW_TASK:.0f}%" + (f": {', '.join(low)}" if low else "")
        )
    return [*lines, ""]


REWRITE_COLUMNS = tuple(REWRITE_VARIANTS)  # R0-R4, Multi


def source_of(row: EpisodeRow) -> str:
    """The rewrite source of an episode: ``grammar`` unless its perturbation is ``rewrite:source=...``."""
    if row.perturbation_spec.startswith("rewrite"):
        return str(row.perturbation_params.get("source", "grammar"))
    return "grammar"


def _teacher_sources(rows: list[EpisodeRow], meta: dict) -> list[str]:
    configured = (((meta.get("config") or {}).get("experiments") or {}).get("teacher") or {}).get("sources") or []
    present = list(dict.fromkeys(source_of(r) for r in rows))
    return [s for s in configured if s in present] + [s for s in present if s not in configured]


def _drift(rows: list[EpisodeRow], sources: list[str]) -> dict[str, tuple[Tally, ...]]:
    """Per method, the pooled tally under each source."""
    by_method = group_by(rows, lambda r: r.method)
    return {
        m: tuple(tally(r for r in by_method[m] if source_of(r) == s) for s in sources)
        for m in ordered(by_method, METHODS)
    }


def _teacher_section(rows: list[EpisodeRow], meta: dict) -> list[str]:
    lines = ["## Table 5: rewrites from different sources (teacher drift)", ""]
    selected = method_rows(rows, "teacher", meta)
    if not selected:
        return lines + (_none_at_main_gamma("teacher") if experiment_rows(rows, "teacher") else _not_run("teacher"))
    sources = _teacher_sources(selected, meta)
    columns = ordered((r.perturbation for r in selected), REWRITE_COLUMNS)
    lines += [
        f"The same policies under {', '.join(columns)} written by each source; steered methods at "
        f"γ = {format_gamma(main_gamma(selected, meta))}. Drift is the relative change of a method's average "
        f"against the first source, `{sources[0]}` (the paper: base -10.5%, MCSI -1.3%).",
        "",
    ]
    for source in sources:
        lines += [f"### Source `{source}`", ""]
        lines += _methods_table([r for r in selected if source_of(r) == source], columns, lambda r: r.perturbation)
    header = ["Method", *(f"`{s}` average" for s in sources), *(f"Drift `{s}`" for s in sources[1:])]
    lines += ["### Drift", "", "| " + " | ".join(header) + " |", "|---" + "|---:" * (len(header) - 1) + "|"]
    for method, tallies in _drift(selected, sources).items():
        cells = [_format_cell(t.rate, t, False, None) for t in tallies]
        ref = tallies[0].rate
        for t in tallies[1:]:
            cells.append("–" if not ref or t.rate is None else f"{_signed(100 * (t.rate / ref - 1))}%")
        lines.append("| " + " | ".join([method, *cells]) + " |")
    return [
        *lines,
        "",
        "Averages pool the episodes of the source's columns (equal cells: the mean of the columns).",
        "",
    ]


def _teacher_findings(rows: list[EpisodeRow], meta: dict) -> list[str]:
    """Whether each method's drift differs from base's: the change of its pooled success from the
    first source to another, minus base's change (95% normal-approximation interval)."""
    selected = method_rows(rows, "teacher", meta)
    if not selected:
        return _not_run("teacher")
    sources = _teacher_sources(selected, meta)
    if len(sources) < 2:
        return [f"- Only one rewrite source (`{sources[0]}`): no drift to compare.", ""]
    drift = _drift(selected, sources)
    base = drift.get("base")
    lines = []
    for j, source in enumerate(sources[1:], start=1):
        for method, tallies in drift.items():
            if method == "base" or base is None:
                continue
            parts = (tallies[j], tallies[0], base[j], base[0])
            if not all(t.n for t in parts):
                continue
            change = (parts[0].rate - parts[1].rate) - (parts[2].rate - parts[3].rate)
            se = math.sqrt(sum(t.rate * (1 - t.rate) / t.n for t in parts))
            low, high = change - 1.96 * se, change + 1.96 * se
            verdict = "drifts less than base" if low > 0 else "drifts more than base" if high < 0 else UNCLEAR
            lines.append(
                f"- **{method}**, `{sources[0]}` -> `{source}`: {_signed(100 * (parts[0].rate - parts[1].rate))} pp "
                f"against base's {_signed(100 * (parts[2].rate - parts[3].rate))} pp; difference {_signed(100 * change)} pp, "
                f"95% CI [{_signed(100 * low)}, {_signed(100 * high)}]: {verdict}."
            )
    return [*(lines or ["- No method besides base to compare."]), ""]


def _mcsi_teachers_section(rows: list[EpisodeRow], meta: dict) -> list[str]:
    lines = ["## Table 6: MCSI trained with different teachers", ""]
    every = experiment_rows(rows, "mcsi_teachers")
    if not every:
        return lines + _not_run("mcsi_teachers")
    columns = ordered((r.perturbation for r in every), REWRITE_COLUMNS)
    lines += ["One MCSI policy per teacher (the neighbourhoods' paraphrases), unsteered, on the same cells.", ""]
    for source in _teacher_sources(every, {}):
        by_teacher = group_by((r for r in every if source_of(r) == source), lambda r: r.policy.removeprefix("mcsi-"))
        groups = {t: by_teacher[t] for t in ordered(by_teacher)}
        lines += [f"### Rewrites from `{source}`", ""]
        lines += success_table("MCSI teacher", groups, columns, lambda r: r.perturbation)
        averages = [_row_values(g, columns, lambda r: r.perturbation)[0][-1][0] for g in groups.values()]
        averages = [a for a in averages if a is not None]
        if len(averages) > 1:
            lines += [f"Spread of the teachers' averages: {100 * (max(averages) - min(averages)):.1f} pp.", ""]
        lines += _against_first(groups, "teacher")
    return lines


def _against_first(groups: dict[str, list[EpisodeRow]], what: str) -> list[str]:
    """Each group's success over all its episodes against the first group's, with the 95% interval
    of the difference (the groups ran the same cells)."""
    (first, base), *others = groups.items()
    if not others:
        return []
    s0, n0 = sum(r.success for r in base), len(base)
    parts = []
    for name, group in others:
        s, n = sum(r.success for r in group), len(group)
        low, high = newcombe_diff(s, n, s0, n0)
        parts.append(
            f"{name} {_signed(100 * (s / n - s0 / n0))} pp [{_signed(100 * low)}, {_signed(100 * high)}] (n = {n})"
        )
    return [
        f"Each {what} against {first} ({100 * s0 / n0:.1f}%, n = {n0}), over all its episodes: {'; '.join(parts)}.",
        "",
    ]


def _flow_groups(rows: list[EpisodeRow]) -> dict[tuple[str, float], list[EpisodeRow]]:
    """The episodes of each (method, γ), methods in the paper's order."""
    groups = group_by(rows, lambda r: (r.method, float(r.gamma)))
    rank = {m: i for i, m in enumerate(ordered((m for m, _ in groups), METHODS))}
    return {k: groups[k] for k in sorted(groups, key=lambda k: (rank[k[0]], k[1]))}


def _flow_section(rows: list[EpisodeRow], meta: dict) -> list[str]:
    lines = ["## Denoising-steps ablation", ""]
    every = experiment_rows(rows, "flow_steps")
    if not every:
        return lines + _not_run("flow_steps")
    columns = perturbation_columns(every, meta, "destructive")
    for (method, gamma), group in _flow_groups(every).items():
        by_steps = group_by(group, lambda r: r.flow_steps)
        table = {str(s) if s is not None else "default": by_steps[s] for s in numbers(by_steps)}
        lines += [f"Method `{method}` at γ = {format_gamma(gamma)} (from the episodes).", ""]
        lines += success_table("Denoising steps", table, columns, lambda r: r.perturbation)
        lines += _against_first({f"{k} steps": v for k, v in table.items()}, "step count")
    return lines


# Findings


def _finding(
    label: str,
    treated: list[EpisodeRow],
    control_label: str,
    control: list[EpisodeRow],
    columns: list[str],
    column_of: Callable[[EpisodeRow], str],
) -> list[str]:
    """Plain statements comparing ``treated`` with ``control`` pooled over shared cells, then per column."""
    if not control:
        return [f"- {label}: no {control_label} episodes to compare against."]
    overall = compare(treated, control)
    if not overall.treated.n:
        return [f"- {label}: no cell in common with {control_label}."]
    low, high = overall.interval
    lines = [
        f"- **{label}** vs {control_label}: {_percent(overall.treated)} vs {_percent(overall.control)} over the same "
        f"cells; difference {_signed(100 * overall.difference)} pp, 95% CI [{_signed(100 * low)}, "
        f"{_signed(100 * high)}]: {overall.verdict}."
    ]
    treated_by, control_by = group_by(treated, column_of), group_by(control, column_of)
    verdicts = {HELPED: [], HURT: []}
    for column in columns:
        comparison = compare(treated_by.get(column, []), control_by.get(column, []))
        if comparison.treated.n and comparison.verdict in verdicts:
            verdicts[comparison.verdict].append(column)
    if verdicts[HELPED] or verdicts[HURT]:
        helped, hurt = (", ".join(verdicts[v]) or "none" for v in (HELPED, HURT))
        lines.append(f"  - Per column: helped in {helped}; hurt in {hurt}.")
    else:
        lines.append("  - Per column: no clear difference in any column.")
    return lines


def _method_findings(rows: list[EpisodeRow], columns: list[str], column_of: Callable[[EpisodeRow], str]) -> list[str]:
    by_method = group_by(rows, lambda r: r.method)
    lines = []
    widths = []
    for method in ordered(by_method, METHODS):
        if method != "base":
            lines += _finding(method, by_method[method], "base", by_method.get("base", []), columns, column_of)
            comparison = compare(by_method[method], by_method.get("base", []))
            if comparison.treated.n:
                low, high = comparison.interval
                widths.append(f"{method} ±{50 * (high - low):.1f} pp (n = {comparison.treated.n})")
    if widths:
        lines.append(
            "- Half-width of the pooled 95% interval of each method's difference from base: " + "; ".join(widths) + "."
        )
    return lines or ["- Only `base` episodes; nothing to compare."]


def _description(name: str, params: dict) -> str:
    """A perturbation's one-line description with its parameters' values in place of their names
    (``token`` reads ``<MASK>``)."""
    p = PERTURBATIONS[name]
    text = p.description.rstrip(".")
    for key, value in {**p.defaults, **params}.items():
        text = text.replace(f"``{key}``", f"`{value}`" if isinstance(value, str) else f"{key} = {value}")
    return text


def _perturbation_findings(
    rows: list[EpisodeRow], columns: list[str], column_of: Callable[[EpisodeRow], str]
) -> list[str]:
    """Per column: what the perturbation does to the instruction, and every method against base there."""
    lines = ["By perturbation (each method against base in that column):", ""]
    by_column = group_by(rows, column_of)
    for column in columns:
        cell = by_column.get(column, [])
        if not cell:
            continue
        spec = cell[0].perturbation_spec
        try:
            names = [name for name, _ in parse_spec(spec)]
        except ValueError:  # rows from elsewhere may name a perturbation this install does not have
            names = []
        if names:
            what = "; ".join(_description(n, params) for n, params in parse_spec(spec))
            keeps = all(PERTURBATIONS[n].preserves_meaning for n in names)
            meaning = "keeps the task's meaning" if keeps else "removes or changes what the task is"
        else:
            what, meaning = f"spec {spec!r}", "not in this install's registry"
        by_method = group_by(cell, lambda r: r.method)
        base = by_method.get("base", [])
        parts = [f"base {_percent(tally(base))}"] if base else []
        for method in ordered(by_method, METHODS):
            if method == "base" or not base:
                continue
            c = compare(by_method[method], base)
            low, high = c.interval
            parts.append(
                f"{method} {100 * c.treated.rate:.0f}% ({_signed(100 * c.difference)} pp, [{_signed(100 * low)}, {_signed(100 * high)}], {c.verdict})"
            )
        lines.append(f"- **{column}** ({what}; {meaning}): " + "; ".join(parts) + ".")
    return [*lines, ""]


def _findings_section(rows: list[EpisodeRow], meta: dict) -> list[str]:
    lines = ["## Findings", ""]
    for experiment, (table, _) in MAIN_EXPERIMENTS.items():
        if not _shown(rows, meta, experiment):
            continue
        lines += [f"### {table} ({experiment})", ""]
        selected = method_rows(rows, experiment, meta)
        if not selected:
            lines += _none_at_main_gamma(experiment) if experiment_rows(rows, experiment) else _not_run(experiment)
            continue
        columns, column_of = columns_for(experiment, selected, meta)
        lines += [*_method_findings(selected, columns, column_of), ""]
        lines += _perturbation_findings(selected, columns, column_of)

    if _shown(rows, meta, "teacher"):
        lines += ["### Table 5 (teacher)", "", *_teacher_findings(rows, meta)]
    every = experiment_rows(rows, "gamma")
    if _shown(rows, meta, "gamma"):
        lines += ["### Steering-coefficient ablation (gamma)", ""]
    if every:
        columns = perturbation_columns(every, meta, "destructive")
        by_training = group_by(every, lambda r: r.training)
        for training in ordered(by_training, TRAININGS):
            by_gamma = group_by(by_training[training], lambda r: float(r.gamma))
            control = next((by_gamma[g] for g in by_gamma if same_gamma(g, 1.0)), [])
            for gamma in numbers(g for g in by_gamma if not same_gamma(g, 1.0)):
                label = f"{training_title(training)}, γ = {format_gamma(gamma)}"
                lines += _finding(label, by_gamma[gamma], "γ = 1.0", control, columns, lambda r: r.perturbation)
        lines.append("")
    elif _shown(rows, meta, "gamma"):
        lines += _not_run("gamma")

    every = experiment_rows(rows, "flow_steps")
    if _shown(rows, meta, "flow_steps"):
        lines += ["### Denoising-steps ablation (flow_steps)", ""]
    if every:
        lines += [*_method_findings(every, perturbation_columns(every, meta, "destructive"), lambda r: r.perturbation)]
        lines.append("")
    elif _shown(rows, meta, "flow_steps"):
        lines += _not_run("flow_steps")
    return lines


# Header and errors


def _links(title: str, paths: Sequence[str | Path]) -> list[str]:
    if not paths:
        return [f"- {title}: none"]
    return [f"- {title}:"] + [f"  - [{Path(p).name}]({Path(p).as_posix()})" for p in paths]


def _header(rows: list[EpisodeRow], meta: dict, plots: Sequence[str | Path], videos: Sequence[str | Path]) -> list[str]:
    errors = sum(r.error is not None for r in rows)
    elapsed = (meta.get("timings") or {}).get("eval")
    if elapsed is not None:
        time_line = f"- Evaluation time, elapsed: {elapsed:.1f} s ({datetime.timedelta(seconds=round(elapsed))})"
    else:
        time_line = "- Evaluation time: not recorded"
    versions = meta.get("versions") or {}
    version_text = ", ".join(f"{k} {versions[k]}" for k in sorted(versions)) if versions else "not recorded"
    episodes = f"{len(rows)}" + (f", of which {errors} ended in an error" if errors else "")
    return [
        f"# Benchmark report: {meta.get('name', 'unnamed run')}",
        "",
        f"- Preset: {meta.get('preset', 'not recorded')}",
        f"- Seed: {meta.get('seed', 'not recorded')}",
        f"- Main steering coefficient: γ = {format_gamma(main_gamma(rows, meta))}",
        f"- Regime: {_regime(meta).label if _regime(meta) else 'not recorded'}",
        f"- Null instruction: {_null_text(meta)}",
        f"- Training: {_training_text(meta)}",
        f"- Episodes: {episodes}",
        time_line,
        f"- Versions: {version_text}",
        *_links("Plots", plots),
        *_links("Videos", videos),
        "",
        READING_NOTE,
        "",
    ]


def _training_text(meta: dict) -> str:
    config = meta.get("config") or {}
    demos, train, d = config.get("demos") or {}, config.get("train") or {}, config.get("dagger")
    if not demos:
        return "not recorded"
    text = (
        f"behaviour cloning on {demos['episodes_per_task']} expert demonstrations per task, {train.get('steps')} steps"
    )
    if d:
        text += (
            f"; then {d['rounds']} DAgger round(s) of {d['episodes_per_task']} policy rollouts per task labelled by "
            f"the expert, {d['steps']} {'fine-tuning' if d['mode'] == 'finetune' else 'retraining'} steps each "
            f"(beta {d['beta']:g})"
        )
    return text


def _regime(meta: dict) -> Regime | None:
    return Regime(**meta["regime"]) if meta.get("regime") else run_regime(None, meta)


def _null_text(meta: dict) -> str:
    regime = _regime(meta)
    return regime.describe_null() if regime else "not recorded"


def _errors_section(rows: list[EpisodeRow]) -> list[str]:
    failed = sorted((r for r in rows if r.error is not None), key=lambda r: r.key)
    lines = ["## Errors", ""]
    if not failed:
        return lines + ["No episode ended in an error.", ""]
    lines += [f"Episodes that ended in an error: {len(failed)}. Each counts as a failure in every rate.", ""]
    for row in failed[:ERRORS_LISTED]:
        message = (str(row.error).strip().splitlines() or [""])[0][:200]
        lines.append(f"- `{row.key}`: {message}")
    if len(failed) > ERRORS_LISTED:
        lines.append(f"- and {len(failed) - ERRORS_LISTED} more")
    return [*lines, ""]


def render_report(
    rows: Sequence[EpisodeRow], meta: dict, plots: Sequence[str | Path] = (), videos: Sequence[str | Path] = ()
) -> str:
    """The markdown report of ``rows`` (episodes) and ``meta`` (run.json); ``plots`` and ``videos`` are
    paths relative to the report, listed in its header."""
    rows = list(rows)
    lines = _header(rows, meta, plots, videos) + _errors_section(rows) + _findings_section(rows, meta)
    if meta.get("preset") == "eval":
        lines += _cells_section(rows)
    for experiment in MAIN_EXPERIMENTS:
        if _shown(rows, meta, experiment):
            lines += _main_section(rows, meta, experiment)
    if _shown(rows, meta, "destructive"):
        lines += _per_task_section(rows, meta)
    lines += _share_section(rows, meta)
    sections = (
        ("teacher", _teacher_section),
        ("mcsi_teachers", _mcsi_teachers_section),
        ("gamma", _gamma_section),
        ("flow_steps", _flow_section),
    )
    for experiment, section in sections:
        if _shown(rows, meta, experiment):
            lines += section(rows, meta)
    lines += _cost_section(meta)
    return "\n".join(lines).rstrip() + "\n"


def _shown(rows: list[EpisodeRow], meta: dict, experiment: str) -> bool:
    """An experiment's table is shown if the run planned it or holds episodes of it."""
    return planned(meta, experiment) or bool(experiment_rows(rows, experiment))


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min"


def _ratio(took: float, estimated: float) -> str:
    return f"{took / estimated:.2f}" if estimated > 0 else "-"


def _cost_section(meta: dict) -> list[str]:
    """Each stage's estimate beside what it took, and the per-process rates the estimate was
    made from (what a user scales from to size a run on other hardware)."""
    timings = meta.get("timings") or {}
    estimate = timings.get("estimate")
    if not estimate or not all(k in timings for k in ("demos", "train", "eval")):
        return []
    est, rates = estimate["seconds"], estimate["rates"]
    device = rates.get("train_device", "cpu")
    lines = [
        "## What the run cost",
        "",
        f"The estimate printed before the run, on {estimate['workers']} worker(s), beside what each stage took "
        "(a resumed run's stages count its last session, but evaluation, which adds every session's).",
        "",
        "| stage | estimated | took | took / estimated |",
        "|---|---:|---:|---:|",
    ]
    cached = estimate.get("cached") or []
    demos = "demonstrations" + (f" ({', '.join(cached)} in the cache)" if cached else "")
    for stage, label in (("demos", demos), ("train", f"training (on {device})")):
        lines.append(
            f"| {label} | {_minutes(est[stage])} | {_minutes(timings[stage])} | {_ratio(timings[stage], est[stage])} |"
        )
    low, high, took = est["eval_low"], est["eval_high"], timings["eval"]
    where = "within the range" if low <= took <= high else ("under the range" if took < low else "over the range")
    lines.append(
        f"| evaluation | {_minutes(low)}-{_minutes(high)} | {_minutes(took)} | {_ratio(took, high)} of the high end, {where} |"
    )
    if est.get("videos") or timings.get("videos", 0.0) >= 1.0:  # a run that filmed nothing has no videos row
        lines.append(
            f"| videos | {_minutes(est['videos'])} | {_minutes(timings['videos'])} | {_ratio(timings['videos'], est['videos'])} |"
        )
    demo = ", ".join(f"{s} {v:.3f} s" for s, v in rates["demo"].items())
    step = ", ".join(f"{s} {v * 1000:.2f} ms" for s, v in rates["env_step"].items())
    train = "; ".join(
        f"{head}: " + ", ".join(f"{t} thread(s) {v:.3f} s" for t, v in by_threads.items())
        for head, by_threads in rates["train_step"].items()
    )
    lines += [
        "",
        "Rates measured before the run, one process each:",
        "",
        f"- a recorded demonstration: {demo}",
        f"- an env step: {step}; the policy's share of an evaluation step {rates['eval_overhead'] * 1000:.2f} ms "
        f"(steered {rates['steered_overhead'] * 1000:.2f} ms)",
        f"- an optimizer step on {device}: {train}",
    ]
    if "slowdown" in rates:
        lines.append(f"- with every worker busy, a process's work takes {rates['slowdown']:.2f}x as long as alone")
    return lines + [""]


def _cells_section(rows: list[EpisodeRow]) -> list[str]:
    """Every cell the run ran, perturbation x (policy, γ): no episode goes unreported."""
    columns = list(dict.fromkeys(r.perturbation for r in rows))
    groups = group_by(rows, lambda r: (r.policy, float(r.gamma)))
    table = {f"{policy}, {_gamma_label(g)}": groups[(policy, g)] for policy, g in sorted(groups)}
    lines = ["## Every cell run", "", f"{_suites_text(rows)}; every episode of the run, by policy and γ.", ""]
    return lines + success_table("Policy, γ", table, columns, lambda r: r.perturbation)


def write_report(run_dir: str | Path) -> Path:
    """Write ``run_dir/report.md`` and the plots under ``run_dir/plots/``; returns the report's path."""
    run_dir = Path(run_dir)
    results = run_dir / "results.jsonl"
    if not results.is_file():
        raise FileNotFoundError(f"{results} not found: no results to report (is {run_dir} a run directory?)")
    rows = read_rows(results)
    if not rows:
        raise ValueError(f"{results} holds no episodes yet: nothing to report")
    meta_path = run_dir / "run.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    regime = run_regime(run_dir, meta)
    if regime:
        meta["regime"] = asdict(regime)
    timings_path = run_dir / "timings.json"
    if timings_path.is_file():
        meta["timings"] = json.loads(timings_path.read_text())
    histories, dagger_histories = {}, {}
    for config in sorted((run_dir / "policies").glob("*/*/config.json")):
        saved = json.loads(config.read_text())
        name = f"{config.parent.parent.name}/{config.parent.name}"
        if saved.get("history"):
            histories[name] = saved["history"]
        if saved.get("dagger"):
            dagger_histories[name] = saved["dagger"]
    plots = [p.relative_to(run_dir) for p in plot_all(rows, meta, run_dir / "plots", histories, dagger_histories)]
    videos = sorted(p.relative_to(run_dir) for p in (run_dir / "videos").glob("*.mp4"))
    path = run_dir / "report.md"
    atomic_text(path, render_report(rows, meta, plots, videos))
    return path
