"""Measuring the scripted experts' success rate per task, as the README's env table reports it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from tqdm import tqdm

from rss_gym.demos.rollout import DemoJob, run_demo, run_many, task_count
from rss_gym.tasks import suite as get_suite


@dataclass(frozen=True)
class TaskSuccess:
    suite: str
    task_id: str
    instruction: str
    successes: int
    episodes: int
    mean_length: float

    @property
    def rate(self) -> float:
        return self.successes / self.episodes


def expert_success(
    suites: Sequence[str],
    episodes: int = 50,
    noise: float = 0.0,
    workers: int | None = None,
    progress: bool = True,
    env_ids: Sequence[str] = (),
) -> list[TaskSuccess]:
    """Success of each suite's expert on each task, over fixed initial states 0..episodes-1
    (for the other ``env_ids``, over the episodes of seeds drawn from 0..episodes-1)."""
    jobs = [
        DemoJob(s, t.index, k, noise=noise, record=False)
        for s in suites
        for t in get_suite(s).tasks
        for k in range(episodes)
    ]
    jobs += [
        DemoJob(e, t, k, noise=noise, record=False, env_id=e)
        for e in env_ids
        for t in range(task_count(e))
        for k in range(episodes)
    ]
    results: dict[tuple[str, int], list] = {}
    for run in tqdm(run_many(run_demo, jobs, workers), total=len(jobs), disable=not progress, desc="experts"):
        results.setdefault((run.job.suite, run.job.task), []).append(run)
    out = []
    for (s, t), runs in results.items():
        if runs[0].job.env_id is None:
            task_id, instruction = get_suite(s).tasks[t].id, get_suite(s).tasks[t].instruction
        else:
            task_id, instruction = runs[0].task_id, runs[0].instruction
        out.append(
            TaskSuccess(
                s,
                task_id,
                instruction,
                sum(r.success for r in runs),
                len(runs),
                sum(r.length for r in runs) / len(runs),
            )
        )
    return out


def success_table(rows: list[TaskSuccess]) -> str:
    """A markdown table of per-task expert success."""
    lines = ["| task | instruction | expert success | mean steps |", "|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r.task_id} | {r.instruction} | {r.successes}/{r.episodes} ({100 * r.rate:.0f}%) | {r.mean_length:.0f} |"
        )
    return "\n".join(lines)
