"""DAgger's data: a policy's own rollouts, every state it visits labelled with the expert's action.

The Tabletop experts are functions of the simulator state (see :mod:`rss_gym.envs.skills`), so
the expert can be asked what to do in any state a learner reaches. A rollout here executes the
policy's action (or, with probability ``beta``, the expert's: DAgger's mixture) and records the
expert's clean action as the label, with the simulator ``states`` so that any state can be
labelled again. The runs are :class:`DemoRun` objects, written by ``write_demos`` into the same
robomimic-shaped HDF5 as the demonstrations, marked as relabelled.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from rss_gym.demos.hdf5 import write_demos
from rss_gym.demos.rollout import DemoJob, DemoRun
from rss_gym.envs.tabletop.env import state_layout
from rss_gym.expert import expert
from rss_gym.tasks import suite as get_suite

#: Rollouts start from the fixed initial states from here on (demonstrations use 1000 on,
#: evaluations 0 on), so that no benchmark episode is ever a training state.
DAGGER_INIT_OFFSET = 2000

#: A batch of observations (``{"instruction": [str], "state": (N, d), ...}``) -> (N, action_dim) actions.
ActFn = Callable[[dict[str, Any]], np.ndarray]


@dataclass(frozen=True)
class Rollout:
    """One policy rollout to label: a suite's task from its ``init_state``-th fixed initial state,
    executing the expert's action with probability ``beta`` at each step (else the policy's)."""

    suite: str
    task: int
    init_state: int
    beta: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not 0.0 <= self.beta <= 1.0:
            raise ValueError(f"beta must be in [0, 1], got {self.beta}")


def relabelled_rollouts(
    act: ActFn,
    rollouts: Sequence[Rollout],
    num_envs: int = 10,
    obs_mode: str = "state",
    image_size: int = 128,
    attrs: dict[str, Any] | None = None,
    progress: bool = False,
) -> list[DemoRun]:
    """Roll ``act`` out on ``rollouts`` (``num_envs`` in lockstep, one batched policy call per step)
    and return one :class:`DemoRun` per rollout, in order: the observations, the states, the
    expert's clean action at every step (``actions``, the labels) and what was executed
    (``executed_actions``). ``attrs`` (e.g. the DAgger round) are stored with each run. The same
    rollouts give the same runs, for a policy that is deterministic given its batch."""
    queue = list(enumerate(rollouts))
    runs: list[DemoRun | None] = [None] * len(queue)
    envs: dict[str, list[gym.Env]] = {}
    slots: list[dict | None] = [None] * min(num_envs, len(queue))
    bar = tqdm(total=len(queue), disable=not progress, desc="dagger rollouts", unit="ep")

    def start(i: int) -> None:
        if not queue:
            slots[i] = None
            return
        index, job = queue.pop(0)
        free = envs.setdefault(job.suite, [])
        env = free.pop() if free else gym.make(get_suite(job.suite).env_id, obs_mode=obs_mode, image_size=image_size)
        key = zlib.crc32(f"dagger/{job.suite}/{job.task}/{job.init_state}/{job.seed}".encode())
        obs, info = env.reset(seed=key, options={"task": job.task, "init_state": job.init_state})
        keys = [k for k in obs if k != "instruction"]
        slots[i] = {
            "index": index, "job": job, "env": env, "obs": obs, "info": info, "expert": expert(env),
            "rng": np.random.default_rng(key), "log": {k: [] for k in keys}, "states": [], "labels": [],
            "executed": [], "rewards": [], "dones": [],
        }  # fmt: skip

    def finish(i: int, success: bool) -> None:
        s = slots[i]
        job, obs = s["job"], s["obs"]
        run = DemoRun(
            DemoJob(job.suite, job.task, job.init_state, seed=job.seed, obs_mode=obs_mode, image_size=image_size),
            obs["instruction"],
            s["info"]["task_id"],
            success,
            len(s["labels"]),
            relabelled={"beta": job.beta, **(attrs or {})},
        )
        run.obs = {k: np.asarray(v) for k, v in s["log"].items()}
        run.next_obs = {k: np.concatenate([run.obs[k][1:], np.asarray(obs[k])[None]]) for k in run.obs}
        run.states = np.asarray(s["states"], dtype=np.float64)
        run.actions = np.asarray(s["labels"], dtype=np.float32)
        run.executed_actions = np.asarray(s["executed"], dtype=np.float32)
        run.rewards = np.asarray(s["rewards"], dtype=np.float32)
        run.dones = np.asarray(s["dones"], dtype=bool)
        runs[s["index"]] = run
        envs[job.suite].append(s["env"])
        bar.update(1)
        start(i)

    for i in range(len(slots)):
        start(i)
    while any(s is not None for s in slots):
        live = [i for i, s in enumerate(slots) if s is not None]
        batch: dict[str, Any] = {"instruction": [slots[i]["obs"]["instruction"] for i in live]}
        for key in slots[live[0]]["log"]:
            batch[key] = np.stack([slots[i]["obs"][key] for i in live])
        actions = np.asarray(act(batch))
        for j, i in enumerate(live):
            s = slots[i]
            env, obs = s["env"], s["obs"]
            for key, log in s["log"].items():
                log.append(obs[key])
            s["states"].append(env.unwrapped.get_state())
            s["expert"].act(obs)
            label = s["expert"].clean_action.copy()
            executed = label if s["rng"].random() < s["job"].beta else np.clip(actions[j], -1.0, 1.0)
            obs, reward, terminated, truncated, info = env.step(executed)
            s["labels"].append(label)
            s["executed"].append(executed)
            s["rewards"].append(reward)
            s["dones"].append(terminated or truncated)
            s["obs"], s["info"] = obs, info
            if terminated or truncated:
                finish(i, bool(info["is_success"]))
    bar.close()
    for pool in envs.values():
        for env in pool:
            env.close()
    return runs  # type: ignore[return-value]


def write_relabelled(
    path: str | Path, runs: Sequence[DemoRun], suite: str, plan: dict, obs_mode: str = "state", image_size: int = 128
) -> int:
    """Write a suite's relabelled ``runs`` to ``path`` (``write_demos``), with how they were
    collected (``plan``: beta, episodes per task, seed, ...) as the file's ``env_args["dagger"]``."""
    s = get_suite(suite)
    env_args = {"suite": s.name, "env_id": s.env_id, "noise": 0.0, "obs_mode": obs_mode, "image_size": image_size}
    return write_demos(path, runs, {**env_args, "dagger": plan}, state_layout() if "state" in obs_mode else None)


def collect_relabelled(
    act: ActFn,
    suite: str,
    out: str | Path,
    episodes_per_task: int = 10,
    tasks: Sequence[int] | None = None,
    beta: float = 0.0,
    seed: int = 0,
    first_init_state: int = DAGGER_INIT_OFFSET,
    obs_mode: str = "state",
    image_size: int = 128,
    num_envs: int = 10,
    progress: bool = True,
) -> dict:
    """Roll ``act`` out ``episodes_per_task`` times per task of ``suite`` (from fixed initial states
    ``first_init_state`` on), label every visited state with the expert's action and write the
    runs to ``out`` (robomimic layout, marked relabelled), ready to train on beside the
    demonstrations. Returns a summary dict."""
    s = get_suite(suite)
    task_ids = [t.index for t in s.tasks] if tasks is None else list(tasks)
    jobs = [Rollout(s.name, t, first_init_state + k, beta, seed) for t in task_ids for k in range(episodes_per_task)]
    runs = relabelled_rollouts(act, jobs, num_envs, obs_mode, image_size, progress=progress)
    plan = {"beta": beta, "episodes_per_task": episodes_per_task, "seed": seed}
    n = write_relabelled(out, runs, s.name, plan, obs_mode, image_size)
    return {
        "path": str(out),
        "rollouts": n,
        "policy_success": float(np.mean([r.success for r in runs])),
        "states_labelled": sum(r.length for r in runs),
    }
