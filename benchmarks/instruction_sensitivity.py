"""How much a trained policy's action depends on its instruction, per suite: the part of the
action that ResidualSteering amplifies, and whether the instruction picks the right motion.

    python benchmarks/instruction_sensitivity.py --policies runs/quick/policies [--states 10]

``--policies`` holds the checkpoints as ``rss-gym benchmark`` writes them: ``<dir>/<suite>/<name>``
for a suite's own policy, else the shared ``<dir>/all/<name>`` (``--name base`` by default). At
the first observation of each task from fixed initial states 0..N-1, with the motion part of the
action (xyz):

  delta   ||a(s, l) - a(s, null)|| / ||a(s, l)||, l the task's instruction: what the instruction
          adds over the null one (RAS scales this difference; near 0, steering has nothing to amplify)
  swap    the mean of ||a(s, l') - a(s, l)|| / ||a(s, l)|| over the suite's other instructions l'
  picks   how often the policy, given the task's own instruction, makes the task's expert's
          motion rather than another task's: each instruction l of the suite has its expert's
          motion e_l(s) in this very scene (a fresh expert of task l, so no hidden phase is
          involved), and the policy's action under the own instruction must be closest (cosine)
          to an e_l that is the own task's motion (cos(e_l, e_own) > 0.95: tasks whose experts
          start the same way, e.g. "put the red cube on the plate" and "... in the bowl", are
          not told apart by a first motion). Chance: the share of the suite's tasks whose expert
          motion there is the own task's (what an instruction drawn at random would score).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import rss_gym  # noqa: E402
from rss_gym.policies import load_policy  # noqa: E402


def cosine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a @ b) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b) + 1e-8)


def expert_motions(env, obs) -> np.ndarray:
    """(tasks, 3): the first motion of each task's expert in the env's current scene."""
    base = env.unwrapped
    own, out = base.task, []
    try:
        for t in base.suite.tasks:
            base.task = t
            out.append(rss_gym.expert(env).act(obs)[:3])
    finally:
        base.task = own
    return np.asarray(out)


def find_checkpoint(root: Path, suite: str, name: str) -> Path:
    """``root/<suite>/<name>`` if that suite has its own policy, else the shared ``root/all/<name>``."""
    own = root / suite / name
    return own if own.exists() else root / "all" / name


def measure(policy, suite: str, states: int) -> dict[str, float]:
    s = rss_gym.suite(suite)
    instructions = [t.instruction for t in s.tasks]
    env = gym.make(s.env_id)
    delta, swap, picks, chance = [], [], [], []
    for task in range(len(s.tasks)):
        for k in range(states):
            obs, _ = env.reset(seed=0, options={"task": task, "init_state": k})
            motions = expert_motions(env, obs)
            texts = [*instructions, getattr(policy, "null_instruction", "")]
            torch.manual_seed(0)  # the flow head samples: the same noise for every instruction
            acts = policy.act({"state": np.stack([obs["state"]] * len(texts)), "instruction": texts})[:, :3]
            own, others, null = acts[task], np.delete(acts[:-1], task, axis=0), acts[-1]
            scale = np.linalg.norm(own) + 1e-8
            delta.append(np.linalg.norm(own - null) / scale)
            swap.append(np.linalg.norm(others - own, axis=1).mean() / scale)
            nearest = motions[int(np.argmax(cosine(motions, own)))]
            picks.append(int(cosine(nearest[None], motions[task])[0] > 0.95))
            chance.append(float(np.mean(cosine(motions, motions[task]) > 0.95)))
    env.close()
    return {
        "delta": float(np.mean(delta)),
        "swap": float(np.mean(swap)),
        "picks": float(np.mean(picks)),
        "chance": float(np.mean(chance)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policies", required=True, help="directory with <suite>/<name> checkpoints")
    parser.add_argument("--name", default="base", help="checkpoint name inside each suite's directory")
    parser.add_argument("--suites", default="spatial,object,goal,long")
    parser.add_argument("--states", type=int, default=10, help="fixed initial states per task")
    args = parser.parse_args()
    print(f"{'suite':8s} {'delta':>6s} {'swap':>6s} {'picks':>6s} {'chance':>6s}")
    for suite in args.suites.split(","):
        path = find_checkpoint(Path(args.policies), suite, args.name)
        if not path.exists():
            print(f"{suite:8s} (no checkpoint at {path})")
            continue
        r = measure(load_policy(path), suite, args.states)
        print(f"{suite:8s} {r['delta']:6.2f} {r['swap']:6.2f} {r['picks']:6.0%} {r['chance']:6.0%}")


if __name__ == "__main__":
    main()
