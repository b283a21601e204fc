"""LIBERO through rss-gym against LIBERO's own loop on the same task, cameras off and on.

    .venv-libero/bin/python benchmarks/speed/libero_step.py [--suites libero_object,...] [--repeats 3]

Per suite (task 0), side by side in one process: steps per CPU-second of ``gym.make`` of rss-gym's
LIBERO env, and of hf-libero's ``ControlEnv`` (robosuite's env, what LIBERO's own scripts and
openpi's example step) on the same BDDL file and shipped init state, with random actions; cameras
off (no offscreen renderer), then 128x128 agentview + wrist. Also the cost of a reset to another
init state with its 10 wait steps (rss-gym's, against LIBERO's ``reset`` + ``set_init_state``).
Median over ``--repeats``; needs the libero extra.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import rss_gym  # noqa: E402, F401
from rss_gym.envs.libero.offline_import import import_libero  # noqa: E402
from rss_gym.envs.libero.suites import init_states, suite_tasks  # noqa: E402
from rss_gym.registration import LIBERO_SUITES  # noqa: E402

WAIT = [0, 0, 0, 0, 0, 0, -1.0]


def cpu_rate(step, actions) -> float:
    start = time.process_time()
    for a in actions:
        step(a)
    return len(actions) / (time.process_time() - start)


def measure(suite: str, cameras: bool, steps: int, rng: np.random.Generator) -> dict[str, float]:
    import_libero()
    from libero.libero.envs.env_wrapper import ControlEnv

    task = suite_tasks(suite)[0]
    states = init_states(task.init_states_file)
    actions = rng.uniform(-1, 1, (steps, 7))
    options = {"obs_mode": "state+pixels", "image_size": 128, "wrist_camera": True} if cameras else {}
    ours = gym.make(LIBERO_SUITES[suite][0], task=0, max_episode_steps=10**6, **options)
    ours.reset(seed=0, options={"init_state": 0})
    start = time.process_time()
    ours.reset(seed=0, options={"init_state": 1})
    our_reset = time.process_time() - start
    our_rate = cpu_rate(ours.step, actions)
    ours.close()
    theirs = ControlEnv(bddl_file_name=str(task.bddl_file), use_camera_obs=cameras, has_offscreen_renderer=cameras,
                        camera_names=["agentview", "robot0_eye_in_hand"], camera_heights=128, camera_widths=128,
                        ignore_done=True)  # fmt: skip
    theirs.reset()
    theirs.set_init_state(states[0])
    start = time.process_time()
    theirs.reset()
    theirs.set_init_state(states[1])
    for _ in range(10):
        theirs.step(WAIT)
    their_reset = time.process_time() - start
    their_rate = cpu_rate(theirs.step, actions)
    theirs.close()
    return {"ours": our_rate, "theirs": their_rate, "our_reset": our_reset, "their_reset": their_reset}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--suites", default=",".join(LIBERO_SUITES))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=200, help="steps without cameras (a fifth with them)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print("| suite | cameras | rss-gym steps/s | LIBERO loop steps/s | ratio | reset + wait, rss-gym / LIBERO (s) |")
    print("|---|---|---:|---:|---:|---:|")
    for suite in args.suites.split(","):
        for cameras in (False, True):
            runs = [
                measure(suite, cameras, args.steps // 5 if cameras else args.steps, rng) for _ in range(args.repeats)
            ]
            m = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            ratio = statistics.median(r["ours"] / r["theirs"] for r in runs)
            print(f"| {suite} | {'128x128 x2' if cameras else 'off'} | {m['ours']:.1f} | {m['theirs']:.1f} | "
                  f"{ratio:.2f}x | {m['our_reset']:.2f} / {m['their_reset']:.2f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
