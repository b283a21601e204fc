"""``rss-gym eval``: any policy on suites x perturbations x gammas, into a run directory with
``results.jsonl``, ``run.json`` and a report, resumable as the benchmark is."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rss_gym.benchmark.report import write_report
from rss_gym.benchmark.run_files import atomic_json, versions
from rss_gym.evaluation.env_source import env_source
from rss_gym.evaluation.execution import execute
from rss_gym.evaluation.labels import OBFUSCATED_LABELS, rewrite_spec
from rss_gym.evaluation.policy_source import load_actor
from rss_gym.evaluation.results import ResultsLog
from rss_gym.evaluation.units import Unit, cell_episodes, chunked, rewrite_tables, with_tables
from rss_gym.language.rewrite_sources import GRAMMAR


@dataclass(frozen=True)
class EvalRun:
    """What ``rss-gym eval`` runs: a policy ``source`` (see ``policy_source``) on every task of
    ``suites`` (envs: Tabletop suites, Gymnasium ids or ``module:factory``, see ``env_source``),
    ``episodes_per_task`` fixed initial states per cell of ``labels`` x ``gammas``.

    ``rewrites`` = (name, definition) of a rewrite source (see ``rewrite_sources``): R0-R4 and
    Multi then come from it rather than from the grammar. ``guard``: the steered gammas run guarded
    RAS with that tau (``ResidualSteering(guard=...)``). ``training``: what the policy's rows name
    as its training (``labels.TRAININGS``), so an MCSI checkpoint's rows are +MCSI and +RAS & MCSI.
    """

    source: str
    suites: list[str]
    labels: list[str]
    gammas: list[float]
    episodes_per_task: int = 5
    seed: int = 0
    batch: int = 10
    flow_steps: int | None = None
    name: str = "policy"
    rewrites: tuple[str, dict | None] | None = None
    guard: float | None = None
    training: str = "base"
    extra: dict[str, Any] = field(default_factory=dict)  # recorded in run.json's config (e.g. the CLI's text)

    def units(self) -> list[Unit]:
        """The run's episodes as lockstep units. They land in the report's tables by their labels:
        Table 1's columns under "destructive" and R0-R4 under "obfuscated" (unsteered and at the
        first steered gamma), and every cell under "gamma" when more than one steered gamma is
        given, so that every episode run is in a table."""
        source_name = GRAMMAR if self.rewrites is None else self.rewrites[0]
        defined = {} if self.rewrites is None or self.rewrites[1] is None else {source_name: self.rewrites[1]}
        steered = [g for g in self.gammas if g != 1.0]
        main = steered[0] if steered else None
        units = []
        for s_name in self.suites:
            s = env_source(s_name)
            for g in self.gammas:
                guard = self.guard if g != 1.0 else None  # the unsteered cells have no steering to guard
                eps, experiments = [], {}
                for label in self.labels:
                    obfuscated = label in OBFUSCATED_LABELS
                    ex = []
                    if g in (1.0, main):
                        ex.append("obfuscated" if obfuscated else "destructive")
                    if len(steered) > 1:
                        ex.append("gamma")
                    spec = rewrite_spec(label, source_name)
                    cell = cell_episodes(
                        s.name,
                        label,
                        spec,
                        self.name,
                        float(g),
                        self.episodes_per_task,
                        self.seed,
                        None,
                        self.flow_steps,
                        guard,
                    )
                    eps += cell
                    experiments.update({ep.key: tuple(ex) for ep in cell})
                units += chunked(
                    f"{s.name}/{self.name}/gamma{g:g}",
                    eps,
                    experiments,
                    self.batch,
                    source=self.source,
                    policy=self.name,
                    training=self.training,
                    head="",
                    adapt_steps=None,
                    gamma=float(g),
                    flow_steps=self.flow_steps,
                    guard=guard,
                )
        tables = rewrite_tables(defined, [e for u in units for e in u.episodes])
        return [with_tables(u, tables) for u in units]

    def experiments(self) -> list[str]:
        """The report's tables this run fills (its rows' ``experiments``)."""
        names = []
        if any(x not in OBFUSCATED_LABELS for x in self.labels):
            names.append("destructive")
        if any(x in OBFUSCATED_LABELS for x in self.labels):
            names.append("obfuscated")
        if len([g for g in self.gammas if g != 1.0]) > 1:
            names.append("gamma")
        return names

    def meta(self, run_dir: Path) -> dict[str, Any]:
        """``run.json``: what the run is, for the report and for a resumed run."""
        steered = [g for g in self.gammas if g != 1.0]
        return {
            "name": run_dir.name,
            "preset": "eval",
            "seed": self.seed,
            "gamma": steered[0] if steered else 1.0,
            "policy": self.source,
            "columns": {
                "destructive": [x for x in self.labels if x not in OBFUSCATED_LABELS],
                "obfuscated": [x for x in self.labels if x in OBFUSCATED_LABELS],
            },
            "experiments": self.experiments(),
            "config": {
                "suites": self.suites,
                "perturbations": self.labels,
                "gammas": self.gammas,
                "episodes": self.episodes_per_task,
                "batch": self.batch,
                "flow_steps": self.flow_steps,
                # only when set, so that a run from before these existed still resumes
                **({"guard": self.guard} if self.guard is not None else {}),
                **({"training": self.training} if self.training != "base" else {}),
                "rewrites": None if self.rewrites is None else {self.rewrites[0]: self.rewrites[1]},
                **self.extra,
            },
            "versions": versions(),
            "command": sys.argv,
        }


OUTPUTS = ("results.jsonl", "run.json", "timings.json", "report.md")  # a run's own files, with plots/*.png
RESUMED_KEYS = ("policy", "seed", "config")  # what a resumed run must share with the saved one


def _differing_keys(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """The keys (``config.<name>`` for the config's) in which two ``run.json`` contents differ."""
    keys = [k for k in RESUMED_KEYS if k != "config" and old.get(k) != new.get(k)]
    before, after = old.get("config") or {}, new.get("config") or {}
    return keys + [f"config.{k}" for k in sorted(set(before) | set(after)) if before.get(k) != after.get(k)]


def prepare_eval_dir(run: EvalRun, run_dir: Path, resume: bool = False, overwrite: bool = False) -> dict[str, Any]:
    """Check that ``run`` may write into ``run_dir`` and return its ``run.json`` content; nothing is
    written or removed before every check has passed.

    A directory that holds an earlier run's files is refused unless ``resume`` (which needs the
    same arguments as the saved ``run.json``; the differing keys are named) or ``overwrite``
    (which removes that run's own files, and only them)."""
    if resume and overwrite:
        raise ValueError("give --resume or --overwrite, not both")
    meta = run.meta(run_dir)
    present = [run_dir / name for name in OUTPUTS if (run_dir / name).exists()]
    if resume and present:
        saved_path = run_dir / "run.json"
        if not saved_path.is_file():
            raise FileExistsError(f"{run_dir} holds {present[0].name} but no run.json: it cannot be resumed")
        saved = json.loads(saved_path.read_text())
        differ = _differing_keys(saved, meta)
        if differ:
            raise ValueError(
                f"{run_dir} was run with other arguments (differs in {differ}); resume it with the saved ones "
                f"(see {saved_path}), or pass --overwrite to start it again"
            )
    elif present and not overwrite:
        raise FileExistsError(
            f"{present[0]} exists; pass --resume to finish that run, --overwrite to replace it, or choose another --out"
        )
    elif present:
        for path in present:
            path.unlink()
        for plot in (run_dir / "plots").glob("*.png"):
            plot.unlink()
    return meta


def run_eval(
    run: EvalRun,
    run_dir: str | Path,
    resume: bool = False,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    overwrite: bool = False,
    device: str | None = None,
) -> tuple[dict[str, Any], Path]:
    """Run ``run`` into ``run_dir``; returns the executor's summary (with ``seconds``, the elapsed
    time of this session's episodes) and the report's path. ``device``: where the policy runs.

    The policy is loaded and the directory checked first (see :func:`prepare_eval_dir`), so a bad
    source, a bad rewrite table or a resume with other arguments fails before any file changes."""
    load_actor(run.source, device)
    units = run.units()  # a bad rewrite table fails here, before any file is written
    run_dir = Path(run_dir)
    meta = prepare_eval_dir(run, run_dir, resume, overwrite)
    timings_path = run_dir / "timings.json"
    earlier = json.loads(timings_path.read_text()).get("eval", 0.0) if timings_path.is_file() else 0.0
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_json(run_dir / "run.json", meta)
    with ResultsLog(run_dir / "results.jsonl") as log:
        summary = execute(
            units, log, backend=backend, workers=workers, address=address, progress=progress, device=device
        )
    # the elapsed time of the evaluation (of every session of a resumed run), not a sum over episodes
    atomic_json(timings_path, {"eval": earlier + summary["seconds"]})
    return summary, write_report(run_dir)
