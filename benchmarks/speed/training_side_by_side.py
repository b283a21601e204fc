"""The benchmark's training stage: its policies one after another on all the cores, against side
by side in one process per policy with the cores shared out (``plan.training_waves``, what
``rss-gym benchmark`` does), in the same run.

    python benchmarks/speed/training_side_by_side.py [--steps 500] [--rounds 3] [--config quick]

The quick preset's base and MCSI policies (its recipe and demonstrations, from the shared cache
``runs/demos/``, collected there if missing), ``--steps`` optimizer steps each; rounds interleaved,
medians of the wall time of the whole stage (spawned processes' start-up included) and of the
per-round ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from rss_gym.benchmark import load_config  # noqa: E402
from rss_gym.benchmark.pipeline import demos_for, train_policies, train_policy  # noqa: E402
from rss_gym.benchmark.plan import policy_jobs, training_waves  # noqa: E402


def one_after_another(config, demos, folder: Path, cores: int) -> float:
    torch.set_num_threads(cores)
    start = time.perf_counter()
    for job in policy_jobs(config):
        train_policy(job, [demos[s] for s in job.trains_on], folder, config, progress=False)
    return time.perf_counter() - start


def side_by_side(config, demos, folder: Path, cores: int) -> float:
    start = time.perf_counter()
    train_policies(config, demos, folder, workers=cores, progress=False, log=lambda m: None)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--config", default=None, help="a benchmark config file (default: the quick preset)")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    config = load_config(args.config, train={"steps": args.steps})
    jobs = policy_jobs(config)
    demos = {s: demos_for(s, config, Path("runs"), None, progress=True) for s in config.suites}
    waves = training_waves(config, cores, cores)
    seconds: dict[str, list[float]] = {"one after another": [], "side by side": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            seconds["one after another"].append(one_after_another(config, demos, Path(tmp) / f"seq{r}", cores))
            seconds["side by side"].append(side_by_side(config, demos, Path(tmp) / f"par{r}", cores))
    steps = sum(j.steps for j in jobs)
    plan = "; ".join(f"{', '.join(j.name for j in w)} on {t} thread(s) each" for w, t in waves)
    print(f"{len(jobs)} policies, {args.steps} steps each, {cores} cores; side by side: {plan}")
    print("| training stage | seconds (median) | steps/s, all policies | speed vs one after another |")
    print("|---|---:|---:|---:|")
    base = seconds["one after another"]
    for name, secs in seconds.items():
        ratio = statistics.median(b / s for b, s in zip(base, secs, strict=True))
        med = statistics.median(secs)
        print(f"| {name} | {med:.1f} | {steps / med:.1f} | {ratio:.2f}x |")


if __name__ == "__main__":
    main()
