"""Collecting scripted-expert demonstrations of a suite, on all cores."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
from tqdm import tqdm

from rss_gym.demos.hdf5 import write_demos
from rss_gym.demos.heap import large_arrays_on_mmap, release_freed_memory
from rss_gym.demos.rollout import DEMO_INIT_OFFSET, DemoJob, DemoRun, run_demo, run_many, task_count
from rss_gym.env_kwargs import frozen_env_kwargs
from rss_gym.envs.scripted_expert import EXPERT_REVISION
from rss_gym.envs.tabletop.env import state_layout
from rss_gym.tasks import suite as get_suite

MAX_ROUNDS = 10  # rounds of replacing failed attempts by the next initial states


def collect_demos(
    suite: str | None,
    out: str | Path,
    episodes_per_task: int = 50,
    tasks: Sequence[int] | None = None,
    noise: float = 0.1,
    seed: int = 0,
    obs_mode: str = "state",
    image_size: int = 128,
    workers: int | None = None,
    progress: bool = True,
    env_id: str | None = None,
    wrist_camera: bool = False,
    env_kwargs: Mapping[str, Any] | None = None,
) -> dict:
    """Collect ``episodes_per_task`` successful expert demonstrations of each task into ``out``.

    Demo k of a task starts from fixed initial state ``DEMO_INIT_OFFSET + k`` (evaluations use
    the states below it); a failed attempt is replaced by the next initial state, so the file is
    the same for the same arguments, whatever ``workers`` is. Another env (``env_id``, made with
    ``env_kwargs``) tells its episodes apart by their seed, and one that ships initial states
    (LIBERO) starts demo k from its placement draw k, never from a shipped state (those are the
    evaluations'). Returns a summary dict.
    """
    kwargs = frozen_env_kwargs(env_kwargs)
    placement, revision = False, EXPERT_REVISION
    if env_id is None:
        s = get_suite(suite)
        name, n_tasks, offset = s.name, len(s.tasks), DEMO_INIT_OFFSET
    else:  # another rss-gym env (e.g. Meta-World MT10): episodes are told apart by their seed
        name, n_tasks, offset = env_id, (task_count(env_id) if tasks is None else 0), 0
        probe = gym.make(env_id, **dict(kwargs))
        placement = callable(getattr(probe.unwrapped, "init_state_count", None))
        layout = getattr(probe.unwrapped, "state_layout", None)
        revision = getattr(probe.unwrapped, "expert_revision", EXPERT_REVISION)
        probe.close()
    task_ids = list(range(n_tasks)) if tasks is None else list(tasks)
    base = DemoJob(
        name, 0, 0, noise=noise, seed=seed, obs_mode=obs_mode, image_size=image_size, env_id=env_id,
        wrist_camera=wrist_camera, env_kwargs=kwargs, placement=placement,
    )  # fmt: skip
    kept: dict[int, list[DemoRun]] = {t: [] for t in task_ids}
    attempts = {t: 0 for t in task_ids}
    failures = 0
    with large_arrays_on_mmap():  # the episodes' images, freed once written, go back to the OS
        bar = tqdm(total=episodes_per_task * len(task_ids), desc=f"collect {name}", disable=not progress, unit="demo")
        for _ in range(MAX_ROUNDS):
            jobs = []
            for t in task_ids:
                missing = episodes_per_task - len(kept[t])
                for _ in range(missing):
                    jobs.append(replace(base, task=t, init_state=offset + attempts[t]))
                    attempts[t] += 1
            if not jobs:
                break
            for run in run_many(run_demo, jobs, workers):
                if run.success:
                    kept[run.job.task].append(run)
                    bar.update(1)
                else:
                    failures += 1
        bar.close()
        short = {t: episodes_per_task - len(v) for t, v in kept.items() if len(v) < episodes_per_task}
        if short:
            raise RuntimeError(f"the expert fell short of {episodes_per_task} successes on tasks {short} of {name}")
        runs = [run for t in task_ids for run in sorted(kept[t], key=lambda r: r.job.init_state)]
        env_args = {
            "suite": name if env_id is None else None,
            "env_id": env_id or s.env_id,
            "noise": noise,
            "seed": seed,
            "episodes_per_task": episodes_per_task,
            "expert_revision": revision,  # rss-gym's scripted experts' (LIBERO's has its own; Meta-World's are its own)
        }
        if env_id is not None:
            env_args["env_kwargs"] = {k: list(v) if isinstance(v, tuple) else v for k, v in kwargs}
            env_args["starts"] = "placement" if placement else "seed"
            if obs_mode != "state":  # what the env was asked for beyond its default observation
                env_args.update(obs_mode=obs_mode, image_size=image_size, camera="agentview", wrist_camera=wrist_camera)
            layout = layout if "state" in obs_mode else None
        else:
            env_args.update(obs_mode=obs_mode, image_size=image_size)
            if "pixels" in obs_mode:
                env_args["camera"] = "agentview"
                env_args["wrist_camera"] = wrist_camera
            if kwargs:  # e.g. object_states=False: the robot's own state, a VLA's observation
                env_args["env_kwargs"] = dict(kwargs)
                probe = gym.make(s.env_id, **dict(kwargs))
                layout = probe.unwrapped.state_layout
                probe.close()
            else:
                layout = state_layout()
            layout = layout if "state" in obs_mode else None
        n = write_demos(out, runs, env_args, layout)
        summary = {"path": str(out), "demos": n, "failed_attempts": failures, "steps": sum(r.length for r in runs)}
        del runs, kept
        release_freed_memory()
    return summary
