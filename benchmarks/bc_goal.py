"""BC on TabletopGoal (50 demonstrations per task): success per head type, with and without MCSI,
each evaluated with the canonical instruction, plain and with ResidualSteering (gamma 1.5).

    python benchmarks/bc_goal.py [--steps 2000] [--out runs/bc_goal.md]

Runs examples/train_bc.py's main() for each configuration, one after the other.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("train_bc", ROOT / "examples" / "train_bc.py")
train_bc = importlib.util.module_from_spec(spec)
sys.modules["train_bc"] = train_bc  # dataclasses look their module up there
spec.loader.exec_module(train_bc)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--heads", default="gaussian,tokens,flow")
    parser.add_argument("--mcsi-k", type=int, default=8)
    parser.add_argument("--out", default="runs/bc_goal.md")
    args = parser.parse_args()
    rows = []
    for head in args.heads.split(","):
        for k in (0, args.mcsi_k):
            run = train_bc.Args(
                suite="goal", head=head, steps=args.steps, mcsi_k=k, eval_episodes=args.eval_episodes,
                batch_size=256 if k == 0 else 64,  # MCSI: 64 samples x K paraphrases per step
            )  # fmt: skip
            summary = train_bc.main(run)
            rows.append((head, k, summary))
            print(json.dumps({"head": head, "mcsi_k": k, **summary["success"]}), flush=True)
    lines = [
        f"# BC on TabletopGoal: {args.steps} steps, 50 demonstrations per task, {args.eval_episodes} episodes per task",
        "",
        "Made by `python benchmarks/bc_goal.py`. Canonical instructions, fixed initial states 0-9 of each task;",
        "MCSI trains on 64 samples x K paraphrases per step (the grammar teacher's train partition),",
        "plain BC on 256 samples per step.",
        "",
        "| head | training | success (100 episodes) | + RAS (gamma 1.5) | train time (s) |",
        "|---|---|---|---|---|",
    ]
    for head, k, s in rows:
        base, steered = list(s["success"].values())
        name = f"MCSI K={k}" if k else "plain BC"
        lines.append(f"| {head} | {name} | {100 * base:.0f}% | {100 * steered:.0f}% | {s['train_seconds']:.0f} |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
