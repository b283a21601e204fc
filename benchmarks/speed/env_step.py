"""Env step rate: each Tabletop suite (state mode) side by side with gymnasium-robotics
FetchPickAndPlace-v4 in the same run, and the frame rate in pixel mode at 128x128.

    python benchmarks/speed/env_step.py [--steps 2000] [--repeats 5]

Random actions, one process; reports the median over repeats and the ratio to Fetch.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402

import rss_gym  # noqa: E402


def steps_per_second(env: gym.Env, steps: int, seed: int = 0) -> float:
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
    envs = {"FetchPickAndPlace-v4": gym.make("FetchPickAndPlace-v4")}
    for s in rss_gym.suites():
        envs[rss_gym.suite(s).env_id] = gym.make(rss_gym.suite(s).env_id)
    pixels = gym.make("rss_gym/TabletopGoal-v0", obs_mode="state+pixels", image_size=128, render_size=(128, 128))

    rates: dict[str, list[float]] = {name: [] for name in [*envs, "TabletopGoal pixels 128x128"]}
    for _ in range(args.repeats):  # interleaved, so machine noise hits every env alike
        for name, env in envs.items():
            rates[name].append(steps_per_second(env, args.steps))
        rates["TabletopGoal pixels 128x128"].append(steps_per_second(pixels, max(200, args.steps // 5)))

    fetch = statistics.median(rates["FetchPickAndPlace-v4"])
    print(f"{'env':34s} {'steps/s (median)':>17s} {'min':>8s} {'max':>8s} {'vs Fetch':>9s}")
    for name, r in rates.items():
        med = statistics.median(r)
        print(f"{name:34s} {med:17.0f} {min(r):8.0f} {max(r):8.0f} {med / fetch:8.2f}x")
    print(f"({args.repeats} repeats of {args.steps} random-action steps; pixel mode renders a 128x128 frame per step)")


if __name__ == "__main__":
    main()
