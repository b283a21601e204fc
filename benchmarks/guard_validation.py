"""Choose the guard of guarded RAS on validation episodes only (the protocol was pre-registered in
docs/research/regimes.md before any of these episodes ran).

    python benchmarks/guard_validation.py --policy runs/quick/policies/all/base
        [--taus 0.1,0.2,0.3,0.5,1,inf] [--first-init-state 3000] [--episodes 5] [--seed 1]
        [--gamma 1.5] [--workers 2] [--out runs/guard_validation/quick.json]

For each tau (``inf``: plain RAS) and for the unsteered policy, the policy runs Table 1's ten
columns on every task of the four suites from the fixed initial states ``--first-init-state``
on (``--episodes`` per task and column; no demonstration, DAgger rollout or benchmark episode
starts there) in the run seeded ``--seed``, steered by ``ResidualSteering(policy, gamma,
guard=tau)`` as ``rss-gym eval --guard`` steers it. ``--policy`` is any policy source ``rss-gym
eval`` takes (a checkpoint directory, ``sb3:FILE.zip``, ``module:function``). Prints pooled
success per setting with its 95% interval and the chosen tau: the highest pooled success; within
1 point of it, the largest tau. Writes only ``--out`` (refused if
it exists).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from rss_gym.benchmark.stats import wilson  # noqa: E402
from rss_gym.evaluation.labels import DESTRUCTIVE_LABELS, perturbation_spec  # noqa: E402
from rss_gym.evaluation.policy_source import load_actor  # noqa: E402
from rss_gym.evaluation.rollouts import episode, run_episodes  # noqa: E402
from rss_gym.tasks import suite as get_suite  # noqa: E402
from rss_gym.tasks import suites as all_suites  # noqa: E402


def _successes(job: tuple[str, float | None, float, list, int]) -> list[bool]:
    """One worker's share: the episodes ``specs`` of the policy ``source`` (any source
    ``rss-gym eval --policy`` takes) under one setting, acting as the benchmark's units do
    (``Actor.lockstep_fn``), with torch seeded by the job (a flow policy's noise), so a job gives
    the same episodes in any worker."""
    source, tau, gamma, specs, seed = job
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    guard = None if tau is None or math.isinf(tau) else tau
    act = load_actor(source).lockstep_fn(1.0 if tau is None else gamma, None, guard)  # acts without gradients
    return [r.success for r in run_episodes(act, specs, num_envs=25)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", required=True)
    parser.add_argument("--taus", default="0.1,0.2,0.3,0.5,1,inf")
    parser.add_argument("--first-init-state", type=int, default=3000)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--gamma", type=float, default=1.5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    out = Path(args.out)
    if out.exists():
        raise SystemExit(f"{out} exists; choose another --out")
    if args.first_init_state < 100:
        raise SystemExit(
            f"--first-init-state {args.first_init_state}: the benchmark evaluates 0-49; start at 100 or more"
        )
    taus = [float(t) for t in args.taus.split(",")]
    specs = [
        episode(s, t.index, args.first_init_state + k, perturbation_spec(label), args.seed)
        for s in all_suites()
        for t in get_suite(s).tasks
        for label in DESTRUCTIVE_LABELS
        for k in range(args.episodes)
    ]
    settings: list[float | None] = [None, *taus]  # None: the unsteered policy
    shares = [specs[i :: args.workers] for i in range(args.workers)]
    # torch is seeded per share (a flow policy's noise), the same for every setting
    jobs = [
        (args.policy, tau, args.gamma, part, args.seed * 1000 + i) for tau in settings for i, part in enumerate(shares)
    ]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        done = pool.map(_successes, jobs, chunksize=1)
    rows = []
    print(f"{len(specs)} validation episodes per setting, initial states {args.first_init_state} on, seed {args.seed}")
    print("| setting | success | 95% interval |\n|---|---:|---|")
    for j, tau in enumerate(settings):
        wins = [w for part in done[j * args.workers : (j + 1) * args.workers] for w in part]
        rate = float(np.mean(wins))
        low, high = wilson(sum(wins), len(wins))
        name = "unsteered" if tau is None else f"guard {tau:g}" if not math.isinf(tau) else "plain RAS"
        rows.append({"tau": tau, "setting": name, "success": rate, "n": len(wins), "interval": [low, high]})
        print(f"| {name} | {100 * rate:.1f}% | [{100 * low:.1f}, {100 * high:.1f}] |")
    steered = [r for r in rows if r["tau"] is not None]
    best = max(r["success"] for r in steered)
    chosen = max(r["tau"] for r in steered if r["success"] >= best - 0.01)
    print(f"chosen tau: {chosen:g} (highest pooled success {100 * best:.1f}%; within 1 point of it, the largest tau)")
    out.parent.mkdir(parents=True, exist_ok=True)
    for r in rows:  # JSON has no infinity: plain RAS is the string "inf"
        r["tau"] = "inf" if r["tau"] is not None and math.isinf(r["tau"]) else r["tau"]
    chosen_json = "inf" if math.isinf(chosen) else chosen
    out.write_text(json.dumps({"args": vars(args), "rows": rows, "chosen_tau": chosen_json}, indent=2))


if __name__ == "__main__":
    main()
