"""Evaluation throughput against the raw env step rate, side by side in one run, so the cost of the
harness (lockstep batching, perturbations, rows) and of the policy (plain, steered) is visible.

    python benchmarks/speed/eval_throughput.py [--episodes 20] [--repeats 3] [--suite goal] [--policy DIR]

Rows (median over repeats; Goal under mask p=0.4, 10 envs in lockstep):
  raw env           one env, random actions, no wrapper: steps/s
  harness, no-op    run_episodes with a policy that returns zeros (1 process)
  evaluate()        the Python API with the quick preset's base policy (``--policy DIR``: a
                    trained one, e.g. runs/quick/policies/all/base; default: the same
                    architecture untrained, the tokens head over MiniLM, whose episodes run to
                    the step limit), plain and steered (gamma 1.5), its envs stepped in one
                    thread and in its default of one thread per core
  + 2 workers       the benchmark's local backend (execute) on both cores, steered policy,
                    --pool-episodes episodes including the start-up of the two spawned processes
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import rss_gym  # noqa: E402
from rss_gym.benchmark import EvalRun, load_config  # noqa: E402
from rss_gym.benchmark.plan import policy_config  # noqa: E402
from rss_gym.evaluation import evaluate  # noqa: E402
from rss_gym.evaluation.execution import execute  # noqa: E402
from rss_gym.evaluation.results import ResultsLog  # noqa: E402
from rss_gym.evaluation.rollouts import EnvPool, Episode, run_episodes  # noqa: E402
from rss_gym.policies import build_policy, load_policy, save_policy  # noqa: E402

_spec = importlib.util.spec_from_file_location("env_step", Path(__file__).with_name("env_step.py"))
env_step = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(env_step)


def raw_env_rate(env_id: str, steps: int) -> float:
    """Random-action steps per second of one bare env (the same measurement as env_step.py)."""
    return env_step.steps_per_second(gym.make(env_id), steps)


def harness_rate(act, specs, pool) -> tuple[float, float]:
    start = time.perf_counter()
    results = run_episodes(act, specs, num_envs=10, pool=pool)
    seconds = time.perf_counter() - start
    return len(results) / seconds, sum(r.steps for r in results) / seconds


def evaluate_rate(policy, suite: str, episodes: int, gamma: float, threads: int | None) -> tuple[float, float]:
    """Episodes and env steps per second of ``evaluate()`` (its env making included, as a user meets it)."""
    tasks = len(rss_gym.tasks(suite))
    start = time.perf_counter()
    rows = evaluate(policy, suite, episodes_per_task=max(1, episodes // tasks), perturbation="mask",
                    perturbation_params={"p": 0.4}, num_envs=10, gamma=gamma, env_threads=threads)  # fmt: skip
    seconds = time.perf_counter() - start
    return len(rows) / seconds, sum(r.steps for r in rows) / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--suite", default="goal")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--pool-episodes", type=int, default=100, help="episodes for the 2-worker row")
    parser.add_argument("--policy", default=None, help="a trained checkpoint (default: the quick preset's, untrained)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    s = rss_gym.suite(args.suite)
    specs = [Episode(s.name, i % len(s.tasks), i // len(s.tasks), "mask:p=0.4", i) for i in range(args.episodes)]
    steps = args.episodes * s.max_episode_steps

    state_dim = gym.make(s.env_id).observation_space["state"].shape[0]
    if args.policy:
        policy = load_policy(args.policy).eval()
    else:
        policy = build_policy(policy_config(load_config(preset="quick"), "tokens", state_dim)).eval()
    pool = EnvPool()
    cores = len(os.sched_getaffinity(0))
    zero = lambda batch: np.zeros((len(batch["instruction"]), 4))  # noqa: E731
    rows: dict[str, list[tuple[float, float]]] = {}
    run_episodes(zero, specs[:10], num_envs=10, pool=pool)  # make the pool's envs before timing
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = save_policy(policy, os.path.join(tmp, "policy"))
        units = EvalRun(str(ckpt), [s.name], ["M4"], [1.5], max(1, args.pool_episodes // len(s.tasks))).units()
        for _ in range(args.repeats):
            raw = raw_env_rate(s.env_id, steps)
            rows.setdefault("raw env (1 process)", []).append((raw / s.max_episode_steps, raw))
            rows.setdefault("harness, no-op policy", []).append(harness_rate(zero, specs, pool))
            for threads, where in ((1, "1 env thread"), (None, f"{cores} env threads")):
                for gamma, steered in ((1.0, ""), (1.5, ", steered")):
                    rows.setdefault(f"evaluate(), quick base policy{steered}, {where}", []).append(
                        evaluate_rate(policy, s.name, args.episodes, gamma, threads)
                    )
            with ResultsLog(os.path.join(tmp, f"r{_}.jsonl")) as log:
                start = time.perf_counter()
                execute(units, log, workers=2, progress=False)
                seconds = time.perf_counter() - start
                n = len(log.keys)
            rows.setdefault("steered, 2 workers (execute, incl. start-up)", []).append(
                (n / seconds, n * s.max_episode_steps / seconds)
            )
    raw_sps = statistics.median(r[1] for r in rows["raw env (1 process)"])
    print(
        f"suite {s.name}: {s.max_episode_steps} steps per episode, {args.episodes} episodes, median of {args.repeats}"
    )
    print(f"| {'configuration':<60} | episodes/s | steps/s | vs raw env |")
    print(f"|{'-' * 62}|-----------:|--------:|-----------:|")
    for name, vals in rows.items():
        eps, sps = statistics.median(v[0] for v in vals), statistics.median(v[1] for v in vals)
        print(f"| {name:<60} | {eps:10.2f} | {sps:7.0f} | {sps / raw_sps:9.2f}x |")


if __name__ == "__main__":
    main()
