"""PNG plots of a benchmark run: success per perturbation, the γ and denoising-steps ablations, OOD adaptation.

Each plot is skipped when its experiment has no episodes. matplotlib is imported only when a plot is drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from rss_gym.benchmark.analysis import (
    Tally,
    columns_for,
    experiment_rows,
    format_gamma,
    group_by,
    method_rows,
    numbers,
    ordered,
    perturbation_columns,
    tally,
    training_title,
)
from rss_gym.evaluation.labels import METHODS, TRAININGS
from rss_gym.evaluation.results import EpisodeRow

FIGSIZE = (8, 4)
DPI = 100


def plot_all(
    rows: Sequence[EpisodeRow],
    meta: dict,
    out_dir: str | Path,
    histories: dict[str, list[dict]] | None = None,
    dagger_histories: dict[str, list[dict]] | None = None,
) -> list[Path]:
    """Draw every plot the rows (and the policies' training and DAgger ``histories``) have data
    for into ``out_dir``; returns the paths written."""
    out_dir = Path(out_dir)
    rows = list(rows)
    paths = _training_curves(histories or {}, out_dir)
    paths += _dagger_curves(dagger_histories or {}, out_dir)
    for experiment in ("destructive", "obfuscated"):
        paths += _perturbation_bars(rows, meta, experiment, out_dir)
    paths += _gamma_curves(rows, meta, out_dir)
    paths += _flow_steps_curve(rows, meta, out_dir)
    paths += _ood_curve(rows, meta, out_dir)
    return paths


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    figure = Figure(figsize=FIGSIZE, dpi=DPI)
    return figure, figure.subplots()


def _save(figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.tight_layout()
    figure.savefig(path)
    return path


def _training_curves(histories: dict[str, list[dict]], out_dir: Path) -> list[Path]:
    """Each trained policy's training loss against the optimizer step (the paper's base vs MCSI curves)."""
    trained = {name: h for name, h in sorted(histories.items()) if len(h) > 1}
    if not trained:
        return []
    figure, ax = _figure()
    for name, history in trained.items():
        ax.plot([h["step"] for h in history], [h["loss"] for h in history], label=name)
    ax.set_xlabel("optimizer step")
    ax.set_ylabel("loss (MCSI: over the drawn points)")
    ax.set_title("Training loss")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return [_save(figure, out_dir / "training_loss.png")]


def _dagger_curves(histories: dict[str, list[dict]], out_dir: Path) -> list[Path]:
    """Each DAgger-trained policy's rollout success against the round (before that round's training)."""
    if not histories:
        return []
    figure, ax = _figure()
    for name, history in sorted(histories.items()):
        rounds = [h["round"] for h in history]
        ax.plot(rounds, [100 * h["rollout_success"] for h in history], marker="o", label=f"{name}, pooled")
        for suite in history[0]["rollout_success_by_suite"]:
            values = [100 * h["rollout_success_by_suite"][suite] for h in history]
            ax.plot(rounds, values, ls="--", alpha=0.6, label=f"{name}, {suite}")
    ax.set_xlabel("DAgger round (rollouts of the policy trained before it)")
    ax.set_xticks(sorted({h["round"] for hs in histories.values() for h in hs}))
    _success_axis(ax, "DAgger: the policy's rollout success (Origin) by round")
    ax.legend(fontsize=7, ncol=2)
    return [_save(figure, out_dir / "dagger_rounds.png")]


def _percent(tallies: Sequence[Tally]) -> tuple[list[float], list[list[float]]]:
    """Success in % (NaN for an empty cell) and the Wilson error bars as matplotlib's [below, above]."""
    values, below, above = [], [], []
    for t in tallies:
        if not t.n:
            values.append(float("nan"))
            below.append(0.0)
            above.append(0.0)
            continue
        low, high = t.interval
        values.append(100 * t.rate)
        below.append(100 * (t.rate - low))
        above.append(100 * (high - t.rate))
    return values, [below, above]


def _success_axis(ax, title: str) -> None:
    ax.set_ylim(0, 105)
    ax.set_ylabel("success (%)")
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize="small", ncols=2)


def _perturbation_bars(rows: list[EpisodeRow], meta: dict, experiment: str, out_dir: Path) -> list[Path]:
    selected = method_rows(rows, experiment, meta)
    if not selected:
        return []
    columns, column_of = columns_for(experiment, selected, meta)
    by_method = group_by(selected, lambda r: r.method)
    methods = ordered(by_method, METHODS)
    width = 0.8 / len(methods)
    figure, ax = _figure()
    for i, method in enumerate(methods):
        by_column = group_by(by_method[method], column_of)
        values, errors = _percent([tally(by_column.get(c, ())) for c in columns])
        x = [j + (i - (len(methods) - 1) / 2) * width for j in range(len(columns))]
        ax.bar(x, values, width, yerr=errors, capsize=2, label=method)
    ax.set_xticks(range(len(columns)), columns)
    _success_axis(ax, f"{experiment}: success by perturbation (95% Wilson intervals)")
    return [_save(figure, out_dir / f"success_by_perturbation_{experiment}.png")]


def _ablation_lines(
    ax, rows: list[EpisodeRow], x_of, columns: list[str], label: str = "", per_column: bool = True
) -> None:
    """Success against ``x_of(row)``: a thin line per perturbation column and the column average in bold."""
    by_x = group_by(rows, x_of)
    xs = numbers(by_x)
    rates = {c: [] for c in columns}
    for x in xs:
        by_column = group_by(by_x[x], lambda r: r.perturbation)
        for c in columns:
            rates[c].append(tally(by_column.get(c, ())).rate)
    if per_column:
        for c in columns:
            ax.plot(xs, [100 * r if r is not None else float("nan") for r in rates[c]], marker="o", lw=1, label=c)
    averages = []
    for i in range(len(xs)):
        present = [rates[c][i] for c in columns if rates[c][i] is not None]
        averages.append(100 * sum(present) / len(present) if present else float("nan"))
    ax.plot(xs, averages, marker="o", lw=3, color="black", label=f"{label}Average".strip())
    ax.set_xticks(xs, [f"{x:g}" for x in xs])


def _gamma_curves(rows: list[EpisodeRow], meta: dict, out_dir: Path) -> list[Path]:
    every = experiment_rows(rows, "gamma")
    by_training = group_by(every, lambda r: r.training)
    columns = perturbation_columns(every, meta, "destructive")
    paths = []
    for training in ordered(by_training, TRAININGS):
        figure, ax = _figure()
        _ablation_lines(ax, by_training[training], lambda r: float(r.gamma), columns)
        ax.set_xlabel("steering coefficient γ")
        _success_axis(ax, f"{training_title(training)}: success vs γ")
        paths.append(_save(figure, out_dir / f"gamma_ablation_{training}.png"))
    return paths


def _flow_steps_curve(rows: list[EpisodeRow], meta: dict, out_dir: Path) -> list[Path]:
    every = [r for r in experiment_rows(rows, "flow_steps") if r.flow_steps is not None]
    if not every:
        return []
    columns = perturbation_columns(every, meta, "destructive")
    groups = group_by(every, lambda r: (r.method, float(r.gamma)))
    figure, ax = _figure()
    for method, gamma in sorted(groups):
        # With several (method, γ) groups only their averages are drawn, to keep the plot readable.
        label = f"{method}, γ = {format_gamma(gamma)}: "
        _ablation_lines(ax, groups[method, gamma], lambda r: r.flow_steps, columns, label, len(groups) == 1)
    ax.set_xlabel("denoising steps")
    _success_axis(ax, "success vs denoising steps")
    return [_save(figure, out_dir / "flow_steps_ablation.png")]


def _ood_curve(rows: list[EpisodeRow], meta: dict, out_dir: Path) -> list[Path]:
    selected = [r for r in method_rows(rows, "ood", meta) if r.adapt_steps]
    if not selected:
        return []
    steps = numbers(r.adapt_steps for r in selected)
    by_method = group_by(selected, lambda r: r.method)
    figure, ax = _figure()
    for method in ordered(by_method, METHODS):
        by_steps = group_by(by_method[method], lambda r: r.adapt_steps)
        values, errors = _percent([tally(by_steps.get(s, ())) for s in steps])
        ax.errorbar(steps, values, yerr=errors, marker="o", capsize=3, label=method)
    ax.set_xscale("log")
    ax.set_xticks(steps, [str(s) for s in steps])
    ax.minorticks_off()
    ax.set_xlabel("adaptation steps")
    _success_axis(ax, "OOD instructions: success vs adaptation steps (95% Wilson intervals)")
    return [_save(figure, out_dir / "ood_adaptation.png")]
