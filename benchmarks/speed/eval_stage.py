"""The benchmark's evaluation stage against its floor, at several lockstep widths, side by side.

    python benchmarks/speed/eval_stage.py --run runs/quick [--suite goal] [--batches 10,40] [--workers 2]

A finished run's trained policies run the run's own Table 1 units of one suite (every method
and perturbation, ``eval.episodes_per_task`` episodes per task) through ``execute``, as the
benchmark runs them, once per lockstep width (``eval.batch``, episodes per unit), each into a
fresh results file. The floor of a run is its env steps over the workers at the raw env's rate
(one bare env, random actions, measured in the same run before and after): what the stage
would cost if the policy, the perturbations and the runner were free.

A unit's episodes start together and the batch thins as they end, so a policy call's fixed cost
is shared by fewer envs towards a unit's end; the width is how far that cost is spread.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402

import rss_gym  # noqa: E402
from rss_gym.benchmark import load_config  # noqa: E402
from rss_gym.benchmark.plan import build_units  # noqa: E402
from rss_gym.evaluation.execution import execute  # noqa: E402
from rss_gym.evaluation.results import ResultsLog, read_rows  # noqa: E402

_spec = importlib.util.spec_from_file_location("env_step", Path(__file__).with_name("env_step.py"))
env_step = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(env_step)


def stage(run: Path, suite: str, batch: int, workers: int, out: Path) -> dict:
    config = load_config(run / "config.yaml")
    config = dataclasses.replace(config, eval=dataclasses.replace(config.eval, batch=batch))
    units = [
        u
        for u in build_units(config, str(run / "policies"))
        if u.episodes[0].episode.suite == suite and any("destructive" in ex for ex in u.experiments.values())
    ]
    with ResultsLog(out) as log:
        start = time.perf_counter()
        execute(units, log, workers=workers, progress=False)
        seconds = time.perf_counter() - start
    rows = read_rows(out)
    return {"batch": batch, "units": len(units), "episodes": len(rows), "steps": sum(r.steps for r in rows),
            "seconds": seconds, "rows": rows}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", required=True, type=Path, help="a finished benchmark run (its policies/)")
    parser.add_argument("--suite", default="goal")
    parser.add_argument("--batches", default="10,40")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    s = rss_gym.suite(args.suite)
    raw = [env_step.steps_per_second(gym.make(s.env_id), 3000)]
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for b in (int(x) for x in args.batches.split(",")):
            results.append(stage(args.run, s.name, b, args.workers, Path(tmp) / f"b{b}.jsonl"))
    raw.append(env_step.steps_per_second(gym.make(s.env_id), 3000))
    rate = statistics.mean(raw)
    # a unit of the wider batch may also hold other experiments' episodes: compare the common ones
    outcomes = [{r.key: (r.success, r.steps, r.actions_digest) for r in res.pop("rows")} for res in results]
    common = set.intersection(*(set(o) for o in outcomes))
    differ = sorted(k for k in common if len({o[k] for o in outcomes}) > 1)
    print(f"suite {s.name}, {args.workers} workers, raw env {raw[0]:.0f} / {raw[1]:.0f} steps/s (before / after)")
    print("| eval.batch | units | episodes | env steps | seconds | floor (s) | vs floor |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for res in results:
        floor = res["steps"] / (args.workers * rate)
        print(f"| {res['batch']} | {res['units']} | {res['episodes']} | {res['steps']} | {res['seconds']:.1f} "
              f"| {floor:.1f} | {res['seconds'] / floor:.2f}x |")  # fmt: skip
    print(f"episodes run at every width: {len(common)}; outcomes (success, steps, action digest) that differ: "
          f"{len(differ)}{json.dumps(differ[:5]) if differ else ''}")  # fmt: skip


if __name__ == "__main__":
    main()
