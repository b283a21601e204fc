"""Collecting scripted-expert demonstrations of a suite, on all cores."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from rss_gym.demos.hdf5 import write_demos
from rss_gym.demos.rollout import DEMO_INIT_OFFSET, Episode, EpisodeJob, run_expert_episode, run_many
from rss_gym.tasks import suite as get_suite

MAX_ROUNDS = 5


def collect_demos(
    suite: str,
    out: str | Path,
    episodes_per_task: int = 50,
    tasks: Sequence[int] | None = None,
    noise: float = 0.1,
    seed: int = 0,
    obs_mode: str = "state",
    image_size: int = 128,
    workers: int | None = None,
    progress: bool = True,
) -> dict:
    """Collect ``episodes_per_task`` successful expert demonstrations of each task into ``out``.

    Episode k of a task starts from fixed initial state ``DEMO_INIT_OFFSET + k`` (evaluations use
    the states below it); a failed attempt is replaced by the next initial state, so the file is
    the same for the same arguments, whatever ``workers`` is. Returns a summary dict.
    """
    s = get_suite(suite)
    task_ids = list(range(len(s.tasks))) if tasks is None else list(tasks)
    base = EpisodeJob(s.name, 0, 0, noise=noise, seed=seed, obs_mode=obs_mode, image_size=image_size)
    kept: dict[int, list[Episode]] = {t: [] for t in task_ids}
    attempts = {t: 0 for t in task_ids}
    failures = 0
    bar = tqdm(total=episodes_per_task * len(task_ids), desc=f"collect {s.name}", disable=not progress, unit="demo")
    for _ in range(MAX_ROUNDS):
        jobs = []
        for t in task_ids:
            missing = episodes_per_task - len(kept[t])
            for _ in range(missing):
                jobs.append(replace(base, task=t, init_state=DEMO_INIT_OFFSET + attempts[t]))
                attempts[t] += 1
        if not jobs:
            break
        for ep in run_many(run_expert_episode, jobs, workers):
            if ep.success:
                kept[ep.job.task].append(ep)
                bar.update(1)
            else:
                failures += 1
    bar.close()
    short = {t: episodes_per_task - len(v) for t, v in kept.items() if len(v) < episodes_per_task}
    if short:
        raise RuntimeError(f"the expert fell short of {episodes_per_task} successes on tasks {short} of {s.name}")
    episodes = [ep for t in task_ids for ep in sorted(kept[t], key=lambda e: e.job.init_state)]
    env_args = {"suite": s.name, "env_id": s.env_id, "obs_mode": obs_mode, "image_size": image_size, "noise": noise}
    n = write_demos(out, episodes, env_args)
    return {"path": str(out), "demos": n, "failed_attempts": failures, "steps": sum(e.length for e in episodes)}
