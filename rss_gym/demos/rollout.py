"""One scripted-expert demonstration run in an rss-gym env, and running many of them on all cores."""

from __future__ import annotations

import multiprocessing as mp
import os
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from rss_gym.expert import expert
from rss_gym.tasks import suite

#: Demonstrations start from these fixed initial states on; evaluations use the ones below.
DEMO_INIT_OFFSET = 1000


@dataclass(frozen=True)
class DemoJob:
    """What to run the expert on: a suite's task from its ``init_state``-th fixed initial state."""

    suite: str
    task: int
    init_state: int
    noise: float = 0.0
    seed: int = 0
    obs_mode: str = "state"
    image_size: int = 128
    record: bool = True
    frames: bool = False
    frame_size: int = 256
    env_id: str | None = None  # an env other than a Tabletop suite (then ``suite`` is only a label)
    wrist_camera: bool = False  # pixel modes: also the eye-in-hand image
    env_kwargs: tuple[tuple[str, Any], ...] = ()  # what else the env is made with (name, value)
    # an env that ships initial states (LIBERO): start from its placement draw ``init_state``
    # instead of shipped state ``init_state`` (the scenes evaluations start from)
    placement: bool = False


@dataclass
class DemoRun:
    """One run of the expert: its outcome and, when its job says ``record``, what it saw and did."""

    job: DemoJob
    instruction: str
    task_id: str
    success: bool
    length: int
    obs: dict[str, np.ndarray] = field(default_factory=dict)
    actions: np.ndarray | None = None  # the expert's commands (labels)
    executed_actions: np.ndarray | None = None  # what was sent to the env: the commands plus noise
    rewards: np.ndarray | None = None
    dones: np.ndarray | None = None
    frames: list[np.ndarray] = field(default_factory=list)
    next_obs: dict[str, np.ndarray] = field(default_factory=dict)  # the observation after each step
    states: np.ndarray | None = None  # the simulator state before each step (envs with get_state)
    # A policy's rollout relabelled by the expert (DAgger), with what it was run with (beta,
    # round, ...); None for an expert demonstration.
    relabelled: dict | None = None
    bddl_file: str | None = None  # a LIBERO task's BDDL file


def task_count(env_id: str) -> int:
    """How many tasks an env registered by rss-gym has (its ``task=`` choices)."""
    env = gym.make(env_id)
    names = getattr(env.unwrapped, "names", None) or getattr(env.unwrapped, "task_names", None)
    env.close()
    if names is None:
        raise ValueError(f"{env_id} does not list its tasks; give them with tasks=")
    return len(names)


_ENVS: dict[tuple, object] = {}


def _env(job: DemoJob):
    key = (
        job.env_id, job.suite, job.obs_mode, job.image_size, job.frames, job.frame_size, job.wrist_camera, job.env_kwargs
    )  # fmt: skip
    if key not in _ENVS:
        if job.env_id is not None:  # the obs mode only when it asks for more than the state, as evaluation makes it
            wrist = {"wrist_camera": True} if job.wrist_camera else {}
            pixels = (
                {} if job.obs_mode == "state" else {"obs_mode": job.obs_mode, "image_size": job.image_size, **wrist}
            )
            _ENVS[key] = gym.make(
                job.env_id, render_mode="rgb_array" if job.frames else None, **pixels, **dict(job.env_kwargs)
            )
        else:
            _ENVS[key] = gym.make(
                suite(job.suite).env_id,
                obs_mode=job.obs_mode,
                image_size=job.image_size,
                wrist_camera=job.wrist_camera,
                render_mode="rgb_array" if job.frames else None,
                render_size=(job.frame_size, job.frame_size),
                **dict(job.env_kwargs),
            )
    return _ENVS[key]


def run_demo(job: DemoJob) -> DemoRun:
    """Run the env's scripted expert once; deterministic in ``job``."""
    env = _env(job)
    noise_seed = zlib.crc32(f"{job.env_id or job.suite}/{job.task}/{job.init_state}/{job.seed}".encode())
    if job.env_id is None:
        obs, info = env.reset(seed=job.seed, options={"task": job.task, "init_state": job.init_state})
    elif callable(getattr(env.unwrapped, "init_state_count", None)):  # it ships initial states (LIBERO): the k-th
        start = "placement" if job.placement else "init_state"
        obs, info = env.reset(seed=noise_seed, options={"task": job.task, start: job.init_state})
    else:  # no fixed initial states: the k-th episode of a task is the one of this seed
        obs, info = env.reset(seed=noise_seed, options={"task": job.task})
    policy = expert(env, noise=job.noise, seed=noise_seed)
    keys = [k for k in obs if k != "instruction"]
    # an env's own dataset keys (LIBERO's proprioception under the names its datasets use)
    dataset_obs = getattr(env.unwrapped, "dataset_obs", None) if job.record else None
    extra = list(dataset_obs()) if dataset_obs is not None else []
    obs_log: dict[str, list] = {k: [] for k in [*keys, *extra]}
    actions, rewards, dones, frames = [], [], [], []
    if job.frames:
        frames.append(env.render())
    success, length = False, 0
    executed, states = [], []
    get_state = getattr(env.unwrapped, "get_state", None)
    while True:
        action = policy.act(obs)
        if job.record:
            for k in keys:
                obs_log[k].append(obs[k])
            if extra:
                for k, v in dataset_obs().items():
                    obs_log[k].append(v)
            if get_state is not None:
                states.append(get_state())
        obs, reward, terminated, truncated, info = env.step(action)
        length += 1
        if job.record:
            actions.append(policy.clean_action)  # the label: the expert's command before its noise
            executed.append(action)
            rewards.append(reward)
            dones.append(terminated or truncated)
        if job.frames:
            frames.append(env.render())
        if terminated or truncated:
            success = bool(info["is_success"])
            break
    run = DemoRun(job, obs["instruction"], info["task_id"], success, length, frames=frames)
    bddl = getattr(getattr(env.unwrapped, "task", None), "bddl_file", None)
    run.bddl_file = None if bddl is None else str(bddl)
    if job.record:
        run.obs = {k: np.asarray(v) for k, v in obs_log.items()}
        last = {**obs, **(dataset_obs() if extra else {})}
        run.next_obs = {k: np.concatenate([run.obs[k][1:], np.asarray(last[k])[None]]) for k in run.obs}
        run.states = np.asarray(states, dtype=np.float64) if states else None
        run.actions = np.asarray(actions, dtype=np.float32)
        run.executed_actions = np.asarray(executed, dtype=np.float32)
        run.rewards = np.asarray(rewards, dtype=np.float32)
        run.dones = np.asarray(dones, dtype=bool)
    return run


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 8))


def run_many(
    fn: Callable[[DemoJob], DemoRun], jobs: Iterable[DemoJob], workers: int | None = None
) -> Iterator[DemoRun]:
    """``fn`` over ``jobs`` on ``workers`` processes, yielding results in job order."""
    jobs = list(jobs)
    workers = default_workers() if workers is None else workers
    if workers <= 1 or len(jobs) <= 1:
        try:
            yield from map(fn, jobs)
        finally:  # in this process: close the envs (their renderers) rather than leave them to exit
            for env in _ENVS.values():
                env.close()
            _ENVS.clear()
        return
    ctx = mp.get_context("spawn")  # MuJoCo's GL contexts do not survive fork
    with ctx.Pool(workers) as pool:
        yield from pool.imap(fn, jobs, chunksize=1)
