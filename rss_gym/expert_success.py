"""Measuring the scripted experts' success rate per task, as the README's env table reports it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from tqdm import tqdm

from rss_gym.demos.rollout import DemoJob, run_demo, run_many
from rss_gym.evaluation.env_source import env_source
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
    env_tasks: Sequence[int] | None = None,
) -> list[TaskSuccess]:
    """Success of each suite's expert on each task, over fixed initial states 0..episodes-1
    (for the other ``env_ids``, named as :func:`~rss_gym.evaluation.env_source.env_source` names
    them: over their shipped initial states 0..episodes-1 if they have them, as LIBERO's suites,
    else over the episodes of seeds drawn from 0..episodes-1), on their tasks ``env_tasks`` (by
    index; default: all)."""
    jobs = [
        DemoJob(s, t.index, k, noise=noise, record=False)
        for s in suites
        for t in get_suite(s).tasks
        for k in range(episodes)
    ]
    for e in env_ids:
        source = env_source(e)
        if source.env_id is None:
            raise ValueError(
                f"env {e!r} has no Gymnasium id to make it by; the experts run on a Tabletop suite (--suites) "
                "or an env registered with gymnasium that has make_expert() (e.g. rss_gym/MetaWorldMT10Lang-v0, libero_object)"
            )
        tasks = range(len(source.tasks)) if env_tasks is None else env_tasks
        unknown = [t for t in tasks if not 0 <= t < len(source.tasks)]
        if unknown:
            raise ValueError(f"unknown task {unknown[0]!r} of env {e!r}; valid: 0..{len(source.tasks) - 1}")
        jobs += [
            DemoJob(source.name, t, k, noise=noise, record=False, env_id=source.env_id)
            for t in tasks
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
