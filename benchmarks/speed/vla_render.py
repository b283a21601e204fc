"""What a pixel policy costs per process: the VLA observation (agentview + wrist cameras and the
robot's own state) at several image sizes, side by side in one run.

    python benchmarks/speed/vla_render.py [--sizes 32,48,64,96,128] [--steps 300] [--repeats 3]

Per size, steps per second of:
  mujoco    MuJoCo's own loop on the same scene: the env's physics steps, then its renderer
            (``mujoco.Renderer``) drawing both cameras; no env code
  env       ``env.step`` of TabletopGoal with the VLA observation (random actions)
  eval      ``rss_gym.evaluate`` of a pixel policy (untrained: every episode runs to its step
            limit) on that observation, lockstep batches of 10 in one process, the policy's
            forward included
and the training step rate of that policy (tokens head, batch 256, both cameras, random shift)
on the CPU. One process; medians over repeats, interleaved so machine noise hits all alike.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from rss_gym.envs.tabletop.env import N_SUBSTEPS  # noqa: E402
from rss_gym.evaluation import evaluate  # noqa: E402
from rss_gym.policies import PolicyConfig, build_policy  # noqa: E402

VLA = {"obs_mode": "state+pixels", "wrist_camera": True, "object_states": False}


def mujoco_rate(size: int, steps: int) -> float:
    env = gym.make("rss_gym/TabletopGoal-v0").unwrapped
    env.reset(seed=0, options={"task": 0, "init_state": 0})
    renderer = mujoco.Renderer(env.model, size, size)
    m, d = env.model, env.data
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d, nstep=N_SUBSTEPS)
        for camera in ("agentview", "wrist"):
            renderer.update_scene(d, camera=camera)
            renderer.render()
    rate = steps / (time.perf_counter() - start)
    renderer.close()
    env.close()
    return rate


def env_rate(size: int, steps: int) -> float:
    env = gym.make("rss_gym/TabletopGoal-v0", image_size=size, **VLA)
    env.reset(seed=0, options={"task": 0, "init_state": 0})
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def pixel_policy(size: int):
    torch.manual_seed(0)
    config = PolicyConfig(
        head="tokens", state_dim=12, image_size=(size, size), cameras=["image", "wrist_image"],
        env_kwargs={"object_states": False},
    )  # fmt: skip
    return build_policy(config).eval()


def eval_rate(size: int) -> float:
    policy = pixel_policy(size)
    start = time.perf_counter()
    rows = evaluate(policy, "goal", tasks=list(range(10)), episodes_per_task=1, num_envs=10)
    return sum(r.steps for r in rows) / (time.perf_counter() - start)


def train_rate(size: int, steps: int = 5, batch: int = 256) -> float:
    policy = pixel_policy(size).train()
    rng = np.random.default_rng(0)
    obs = {
        "state": torch.randn(batch, 12),
        "image": torch.as_tensor(rng.integers(0, 256, (batch, size, size, 3), dtype=np.uint8)),
        "wrist_image": torch.as_tensor(rng.integers(0, 256, (batch, size, size, 3), dtype=np.uint8)),
        "instruction": [f"put the cube {i % 10}" for i in range(batch)],
    }
    actions = torch.rand(batch, 1, 4) * 2 - 1
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    policy.loss(obs, actions).mean().backward()  # warm-up
    start = time.perf_counter()
    for _ in range(steps):
        opt.zero_grad()
        policy.loss(obs, actions).mean().backward()
        opt.step()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="32,48,64,96,128")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    rates: dict[tuple[int, str], list[float]] = {}
    for _ in range(args.repeats):
        for size in sizes:
            for name, fn in (
                ("mujoco", lambda: mujoco_rate(size, args.steps)),
                ("env", lambda: env_rate(size, args.steps)),
                ("eval", lambda: eval_rate(size)),
                ("train", lambda: train_rate(size)),
            ):
                rates.setdefault((size, name), []).append(fn())
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"torch threads {torch.get_num_threads()}, {args.repeats} repeats, medians (min-max)")
    print(
        "| size | MuJoCo's loop, steps/s | env.step, steps/s | env / MuJoCo | evaluate, steps/s | evaluate / env | train steps/s (batch 256) |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for size in sizes:

        def cell(name: str) -> str:
            r = rates[(size, name)]
            return (
                f"{med[(size, name)]:.0f} ({min(r):.0f}-{max(r):.0f})"
                if name != "train"
                else f"{med[(size, name)]:.2f}"
            )

        print(
            f"| {size} | {cell('mujoco')} | {cell('env')} | {med[(size, 'env')] / med[(size, 'mujoco')]:.2f} | "
            f"{cell('eval')} | {med[(size, 'eval')] / med[(size, 'env')]:.2f} | {cell('train')} |"
        )
    print("(one step renders both cameras: frames/s is twice steps/s)")


if __name__ == "__main__":
    main()
