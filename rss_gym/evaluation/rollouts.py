"""Rolling a policy out on many episodes at once: envs in lockstep, one batched policy call per step."""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from rss_gym.tasks import suite as get_suite

ActFn = Callable[[dict[str, Any]], np.ndarray]


@dataclass(frozen=True)
class EpisodeResult:
    suite: str
    task: int
    task_id: str
    init_state: int
    perturbation: str
    instruction: str
    instruction_original: str
    success: bool
    steps: int
    seconds: float


def _episode_seed(suite: str, task: int, k: int, perturbation: str, seed: int) -> int:
    return zlib.crc32(f"{suite}/{task}/{k}/{perturbation}/{seed}".encode())


def evaluate(
    act: ActFn,
    suite: str,
    tasks: Sequence[int] | None = None,
    episodes_per_task: int = 10,
    perturbation: str = "origin",
    perturbation_params: dict[str, Any] | None = None,
    seed: int = 0,
    num_envs: int = 8,
    obs_mode: str = "state",
    progress: bool = False,
) -> list[EpisodeResult]:
    """Run ``act`` (batched observations -> (N, 4) actions) on fixed initial states 0..episodes-1.

    Each episode's initial state and instruction perturbation depend only on (suite, task,
    initial state, perturbation, seed), so results do not depend on ``num_envs``.
    """
    from rss_gym.wrappers import InstructionNoise

    s = get_suite(suite)
    task_ids = list(range(len(s.tasks))) if tasks is None else list(tasks)
    jobs = [(t, k) for t in task_ids for k in range(episodes_per_task)]
    params = perturbation_params or {}
    envs = [
        InstructionNoise(gym.make(s.env_id, obs_mode=obs_mode), perturbation, **params)
        for _ in range(min(num_envs, len(jobs)))
    ]
    running: list[dict | None] = [None] * len(envs)
    obs: list[Any] = [None] * len(envs)
    results: list[EpisodeResult] = []
    bar = tqdm(total=len(jobs), disable=not progress, desc=f"eval {suite} {perturbation}")

    def start(i: int) -> None:
        t, k = jobs.pop(0)
        o, info = envs[i].reset(
            seed=_episode_seed(suite, t, k, perturbation, seed), options={"task": t, "init_state": k}
        )
        obs[i] = o
        running[i] = {"task": t, "k": k, "steps": 0, "t0": time.perf_counter(), "info": info}

    for i in range(len(envs)):
        start(i)
    while any(r is not None for r in running):
        live = [i for i, r in enumerate(running) if r is not None]
        batch = {"instruction": [obs[i]["instruction"] for i in live]}
        for key in obs[live[0]]:
            if key != "instruction":
                batch[key] = np.stack([obs[i][key] for i in live])
        actions = np.asarray(act(batch))
        for j, i in enumerate(live):
            o, _, terminated, truncated, info = envs[i].step(actions[j])
            r = running[i]
            r["steps"] += 1
            obs[i] = o
            if terminated or truncated:
                results.append(
                    EpisodeResult(
                        suite=s.name,
                        task=r["task"],
                        task_id=info["task_id"],
                        init_state=r["k"],
                        perturbation=perturbation,
                        instruction=o["instruction"],
                        instruction_original=info["instruction_original"],
                        success=bool(info["is_success"]),
                        steps=r["steps"],
                        seconds=time.perf_counter() - r["t0"],
                    )
                )
                bar.update(1)
                running[i] = None
                if jobs:
                    start(i)
    bar.close()
    for e in envs:
        e.close()
    return sorted(results, key=lambda e: (e.task, e.init_state))
