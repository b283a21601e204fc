"""DAgger on one task at a small size: behaviour cloning against one DAgger round, per beta and seed.

    python benchmarks/dagger_small.py [--task 0] [--demos 20] [--steps 1000] [--seeds 0,1,2]
                                      [--betas 0,0.5] [--rollouts 20] [--rounds 1] [--episodes 40]
                                      [--out runs/dagger_small]

For each seed: a Gaussian policy with the pointer (hidden 128) is cloned from ``--demos``
demonstrations of TabletopGoal's task ``--task`` (``--steps`` steps of 128 samples); then, per
beta, ``--rounds`` DAgger rounds (``dagger()``: ``--rollouts`` rollouts from initial states 2000 on, the
expert's action executed with probability beta (halved each round, the default decay), every
state labelled with the expert's, a fresh policy trained on the demonstrations and the labelled
rollouts with the same recipe). The control, per seed: the same rounds with beta 1 and no decay,
so the same number of episodes from the same initial states, through the same code, driven by
the expert alone: what the added episodes are worth when the states are the expert's. All are
evaluated with ``evaluate()`` on the same held-out initial states 0..episodes-1. Prints one
Markdown row per seed and beta, and the means over seeds. Writes only into ``--out`` (refused if it exists).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from rss_gym.demos import DemoDataset, collect_demos
from rss_gym.envs.tabletop.env import state_slots
from rss_gym.evaluation import evaluate
from rss_gym.policies import DaggerConfig, PolicyConfig, TrainConfig, build_policy, dagger, train_bc


def success(policy, task: int, episodes: int) -> float:
    policy.eval()
    rows = evaluate(policy.act, "goal", tasks=[task], episodes_per_task=episodes, num_envs=10)
    return float(np.mean([r.success for r in rows]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", type=int, default=0)
    parser.add_argument("--demos", type=int, default=20)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--betas", default="0,0.5")
    parser.add_argument("--rollouts", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--out", default="runs/dagger_small")
    args = parser.parse_args()
    out = Path(args.out)
    if out.exists():
        raise SystemExit(f"{out} exists; choose another --out")
    out.mkdir(parents=True)
    torch.set_num_threads(1)
    demos = out / "demos.hdf5"
    collect_demos("goal", demos, args.demos, tasks=[args.task], workers=1, progress=False)
    data = DemoDataset(demos)
    config = PolicyConfig(
        head="gaussian", state_dim=data.demos[0].obs["state"].shape[1], hidden=128, slots=state_slots()
    )
    rows = []
    print(
        "| seed | beta | BC | after DAgger | states added | control: as many expert-driven episodes |\n"
        "|---:|---:|---:|---:|---:|---:|"
    )
    for seed in [int(s) for s in args.seeds.split(",")]:
        recipe = TrainConfig(steps=args.steps, batch_size=128, warmup=50, seed=seed)
        torch.manual_seed(seed)
        bc, _ = train_bc(build_policy(config), data, recipe, progress=False)
        before = success(bc, args.task, args.episodes)

        def run(beta: float, decay: float, name: str) -> tuple[float, int]:
            cfg = DaggerConfig(rounds=args.rounds, episodes_per_task=args.rollouts, beta=beta, beta_decay=decay)
            improved, history, _ = dagger(bc, [demos], out / name, cfg, recipe, progress=False, log=lambda m: None)
            return success(improved, args.task, args.episodes), sum(h["states_added"] for h in history)

        control, _ = run(1.0, 1.0, f"seed{seed}_expert")
        for beta in [float(b) for b in args.betas.split(",")]:
            after, added = run(beta, 0.5, f"seed{seed}_beta{beta:g}")
            rows.append({"seed": seed, "beta": beta, "bc": before, "dagger": after, "added": added, "control": control})
            print(f"| {seed} | {beta:g} | {before:.0%} | {after:.0%} | {added} | {control:.0%} |", flush=True)
    for beta in sorted({r["beta"] for r in rows}):
        mine = [r for r in rows if r["beta"] == beta]
        mean = {k: np.mean([r[k] for r in mine]) for k in ("bc", "dagger", "control")}
        print(f"| mean | {beta:g} | {mean['bc']:.0%} | {mean['dagger']:.0%} | | {mean['control']:.0%} |")
    (out / "results.json").write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
