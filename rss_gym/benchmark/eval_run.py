"""``rss-gym eval``: any policy on suites x perturbations x gammas, into a run directory with
``results.jsonl``, ``run.json`` and a report, resumable as the benchmark is."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rss_gym.benchmark.report import write_report
from rss_gym.benchmark.run_files import atomic_json, versions
from rss_gym.evaluation.execution import execute
from rss_gym.evaluation.labels import OBFUSCATED_LABELS, rewrite_spec
from rss_gym.evaluation.policy_source import load_actor
from rss_gym.evaluation.results import ResultsLog
from rss_gym.evaluation.units import Unit, cell_episodes, chunked, rewrite_tables, with_tables
from rss_gym.language.rewrite_sources import GRAMMAR
from rss_gym.tasks import suite as get_suite


@dataclass(frozen=True)
class EvalRun:
    """What ``rss-gym eval`` runs: a policy ``source`` (see ``policy_source``) on every task of
    ``suites``, ``episodes_per_task`` fixed initial states per cell of ``labels`` x ``gammas``.

    ``rewrites`` = (name, definition) of a rewrite source (see ``rewrite_sources``): R0-R4 and
    Multi then come from it rather than from the grammar.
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
    extra: dict[str, Any] = field(default_factory=dict)  # recorded in run.json's config (e.g. the CLI's text)

    def units(self) -> list[Unit]:
        """The run's episodes as lockstep units. They land in the report's tables by their labels:
        Table 1's columns under "destructive", R0-R4 under "obfuscated", and every gamma under
        "gamma" when more than one steered gamma is given."""
        source_name = GRAMMAR if self.rewrites is None else self.rewrites[0]
        defined = {} if self.rewrites is None or self.rewrites[1] is None else {source_name: self.rewrites[1]}
        steered = [g for g in self.gammas if g != 1.0]
        main = steered[0] if steered else None
        units = []
        for s_name in self.suites:
            s = get_suite(s_name)
            for g in self.gammas:
                eps, experiments = [], {}
                for label in self.labels:
                    obfuscated = label in OBFUSCATED_LABELS
                    ex = []
                    if g in (1.0, main):
                        ex.append("obfuscated" if obfuscated else "destructive")
                    if len(steered) > 1 and not obfuscated:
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
                    training="base",
                    head="",
                    adapt_steps=None,
                    gamma=float(g),
                    flow_steps=self.flow_steps,
                )
        tables = rewrite_tables(defined, [e for u in units for e in u.episodes])
        return [with_tables(u, tables) for u in units]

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
            "config": {
                "suites": self.suites,
                "perturbations": self.labels,
                "gammas": self.gammas,
                "episodes": self.episodes_per_task,
                "rewrites": None if self.rewrites is None else {self.rewrites[0]: self.rewrites[1]},
                **self.extra,
            },
            "versions": versions(),
            "command": sys.argv,
        }


def run_eval(
    run: EvalRun,
    run_dir: str | Path,
    resume: bool = False,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
) -> tuple[dict[str, Any], Path]:
    """Run ``run`` into ``run_dir``; returns the executor's summary and the report's path.

    The policy is loaded here first, so a bad source fails before any file is written."""
    load_actor(run.source)
    units = run.units()  # a bad rewrite table fails here, before any file is written
    run_dir = Path(run_dir)
    results_path = run_dir / "results.jsonl"
    if results_path.exists() and not resume:
        raise FileExistsError(f"{results_path} exists; pass --resume to finish it or choose another --out")
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_json(run_dir / "run.json", run.meta(run_dir))
    with ResultsLog(results_path) as log:
        summary = execute(units, log, backend=backend, workers=workers, address=address, progress=progress)
    return summary, write_report(run_dir)
