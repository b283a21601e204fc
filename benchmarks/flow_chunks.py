"""A regime's base policy on Origin: success and evaluation cost per executed chunk length k.

    python benchmarks/flow_chunks.py [--regime flow-learned] [--executes 1,2,5,10]
                                     [--gaussian runs/quick/policies/all/base] [--episodes 5]
                                     [--steps N] [--out runs/flow_chunks]

Trains the regime's base policy (the quick preset's all-suite recipe with the regime's head and
null; for the flow head its horizon H and 10 Euler steps; ``--steps`` optimizer steps, by default
the preset's) on the quick preset's demonstrations
(the cache ``runs/demos``, or collected there), as ``rss-gym benchmark --config <regime>`` trains it; then evaluates it on
Origin, ``--episodes`` fixed initial states per task of every suite (the quick run's Origin
episodes), executing the first k actions of each chunk open loop for each k of ``--executes``,
unsteered and steered at gamma 1.5 on Goal. The Gaussian base given with ``--gaussian`` (the quick
run's) runs the same episodes beside it. Two processes at a time, one variant each; prints a
Markdown table of success per suite and seconds per episode. Writes only into ``--out``; a
policy trained there before is reused (its config must be the regime's).
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch

from rss_gym.benchmark.config import load_config
from rss_gym.benchmark.pipeline import demos_for, train_policy
from rss_gym.benchmark.plan import SHARED, PolicyJob, shared_suites
from rss_gym.benchmark.regimes import regime_config
from rss_gym.evaluation import evaluate
from rss_gym.evaluation.policy_source import Actor
from rss_gym.policies import load_policy
from rss_gym.tasks import suites


def run_variant(source: str, execute: int | None, gamma: float, suite_names: list[str], episodes: int) -> dict:
    """Success per suite and seconds per episode of one (policy, k, gamma) on Origin."""
    torch.set_num_threads(1)
    policy = load_policy(source)
    if execute is not None:
        policy.config.execute = execute  # the chunk's first k actions, executed open loop
    act = Actor(policy).lockstep_fn(gamma)
    out = {"source": source, "execute": execute, "gamma": gamma, "success": {}, "episodes": 0}
    start = time.perf_counter()
    for name in suite_names:
        rows = evaluate(act, name, episodes_per_task=episodes, num_envs=10)
        out["success"][name] = float(np.mean([r.success for r in rows]))
        out["episodes"] += len(rows)
    out["seconds_per_episode"] = (time.perf_counter() - start) / out["episodes"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--regime", default="flow-learned")
    parser.add_argument("--executes", default="1,2,5,10")
    parser.add_argument("--gaussian", default="runs/quick/policies/all/base")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--steps", type=int, default=None, help="optimizer steps (default: the preset's)")
    parser.add_argument("--out", default="runs/flow_chunks")
    args = parser.parse_args()
    overrides = {"train": {"steps": args.steps}} if args.steps is not None else {}
    config = load_config(regime_config(args.regime), **overrides)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    policy_dir = out / "policies"
    shared = shared_suites(config)
    demos = [demos_for(s, config, out, None, True) for s in shared]
    job = PolicyJob(SHARED, "base", config.policy.head, "base", config.train.steps, demo_suites=shared)
    source = train_policy(job, demos, policy_dir, config, progress=True)
    saved = json.loads((source / "config.json").read_text())
    trained_for = (saved["train"]["cond_dropout"], saved["train"].get("steps"), saved["policy"]["head"])
    if trained_for != (config.train.cond_dropout, config.train.steps, config.policy.head):
        raise SystemExit(f"{source} was trained for another regime; choose another --out")
    horizon = load_policy(source).config.horizon
    executes = [int(k) for k in args.executes.split(",")]
    names = suites()
    variants = [(str(source), k, 1.0, names) for k in executes]
    variants += [(str(source), k, config.eval.gamma, ["goal"]) for k in executes]
    if Path(args.gaussian).is_dir():
        variants += [(args.gaussian, None, 1.0, names), (args.gaussian, None, config.eval.gamma, ["goal"])]
    with ProcessPoolExecutor(2) as pool:
        futures = [pool.submit(run_variant, *v, args.episodes) for v in variants]
        results = [f.result() for f in futures]
    (out / "results.json").write_text(json.dumps(results, indent=2))
    print(
        f"\nOrigin, {args.episodes} episodes per task; {config.policy.head} (H {horizon}) trained as {args.regime}, "
        f"{config.train.steps} steps"
    )
    print("| policy | k | γ | " + " | ".join(names) + " | pooled | s / episode |")
    print("|---|---:|---:|" + "---:|" * (len(names) + 2))
    head = config.policy.head
    for r in results:
        kind = f"{head} ({args.regime})" if r["source"] == str(source) else "gaussian (--gaussian)"
        cells = [f"{100 * r['success'][n]:.0f}%" if n in r["success"] else "-" for n in names]
        pooled = float(np.mean(list(r["success"].values())))
        k = r["execute"] if r["execute"] is not None else "-"
        print(
            f"| {kind} | {k} | {r['gamma']:g} | " + " | ".join(cells) + f" | {100 * pooled:.1f}% | "
            f"{r['seconds_per_episode']:.3f} |"
        )


if __name__ == "__main__":
    main()
