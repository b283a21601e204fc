"""The ``rss-gym`` command."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import click

os.environ.setdefault("MUJOCO_GL", "egl")


def _suites(value: str) -> list[str]:
    from rss_gym.tasks import suite, suites

    names = suites() if value == "all" else [v.strip() for v in value.split(",")]
    return [suite(n).name for n in names]  # validates each name


@click.group()
def main() -> None:
    """rss-gym: language robustness of language-conditioned robot policies."""


@main.command()
@click.option("--suite", "suite_name", required=True, help="spatial, object, goal or long")
@click.option("--episodes-per-task", default=50, show_default=True, type=int)
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="HDF5 file to write")
@click.option("--tasks", default=None, help="comma-separated task indices (default: all)")
@click.option("--noise", default=0.1, show_default=True, type=float, help="expert action noise")
@click.option("--obs-mode", default="state", show_default=True, type=click.Choice(["state", "pixels", "state+pixels"]))
@click.option("--image-size", default=128, show_default=True, type=int)
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--workers", default=None, type=int, help="processes (default: one per core)")
def collect(suite_name, episodes_per_task, out, tasks, noise, obs_mode, image_size, seed, workers) -> None:
    """Collect scripted-expert demonstrations into a robomimic-layout HDF5 file."""
    from rss_gym.demos import collect_demos

    task_list = [int(t) for t in tasks.split(",")] if tasks else None
    summary = collect_demos(suite_name, out, episodes_per_task, task_list, noise, seed, obs_mode, image_size, workers)
    click.echo(json.dumps(summary))
    click.echo(f"wrote {summary['demos']} demos to {out}")


@main.command()
@click.option("--suites", "suite_names", default="all", show_default=True, help="comma-separated suites or 'all'")
@click.option("--episodes", default=50, show_default=True, type=int, help="episodes per task")
@click.option("--out", default=None, type=click.Path(dir_okay=False), help="also write the table here")
@click.option("--workers", default=None, type=int)
def experts(suite_names, episodes, out, workers) -> None:
    """Measure each scripted expert's success per task and print a markdown table."""
    from rss_gym.expert_success import expert_success, success_table

    rows = expert_success(_suites(suite_names), episodes, workers=workers)
    table = success_table(rows)
    click.echo(table)
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(table + "\n")
        click.echo(f"wrote {out}")
    worst = min(r.rate for r in rows)
    click.echo(f"lowest task success: {100 * worst:.0f}%")


@main.command()
@click.option("--out", default="runs/demo", show_default=True, type=click.Path(file_okay=False))
@click.option("--suites", "suite_names", default="all", show_default=True)
@click.option("--tasks-per-suite", default=3, show_default=True, type=int)
@click.option("--size", default=384, show_default=True, type=int, help="video frame size (pixels)")
@click.option("--workers", default=None, type=int)
def demo(out, suite_names, tasks_per_suite, size, workers) -> None:
    """Run each suite's expert on a few tasks; write one captioned video per suite."""
    from rss_gym.demos.rollout import EpisodeJob, run_expert_episode, run_many
    from rss_gym.tasks import suite
    from rss_gym.video import VideoWriter, caption

    names = _suites(suite_names)
    jobs = []
    for name in names:
        n = len(suite(name).tasks)
        for i in range(min(tasks_per_suite, n)):
            jobs.append(EpisodeJob(name, (i * n) // tasks_per_suite, 0, record=False, frames=True, frame_size=size))
    episodes = list(run_many(run_expert_episode, jobs, workers))
    for name in names:
        path = Path(out) / f"{name}.mp4"
        with VideoWriter(path) as video:
            for ep in (e for e in episodes if e.job.suite == name):
                status = "success" if ep.success else "failure"
                for frame in ep.frames:
                    video.write(caption(frame, f"{ep.instruction}  [{ep.task_id}]"))
                for _ in range(12):  # hold the last frame for half a second, with the outcome
                    video.write(caption(ep.frames[-1], f"{ep.instruction}  [{status}]"))
        ok = sum(e.success for e in episodes if e.job.suite == name)
        total = sum(1 for e in episodes if e.job.suite == name)
        click.echo(f"{name}: {ok}/{total} expert episodes succeeded; video: {path} ({video.frames} frames)")


if __name__ == "__main__":
    sys.exit(main())
