"""``rss-gym benchmark``: demonstrations -> policies -> episodes -> report, resumable at every stage.

Each stage writes its outputs atomically into ``runs/<name>/`` and is skipped when they exist, so
a run interrupted anywhere (even by kill -9) finishes with ``resume=True`` and gives the rows an
uninterrupted run with the same config gives.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from pathlib import Path

import torch
import yaml

from rss_gym.benchmark.bench_suites import bench_suite, expert_revision, is_libero
from rss_gym.benchmark.config import BenchmarkConfig
from rss_gym.benchmark.cost import estimate_run
from rss_gym.benchmark.plan import (
    PolicyJob,
    action_horizon,
    build_units,
    demo_suites,
    env_kwargs,
    find_job,
    observation,
    policy_config,
    policy_jobs,
    runs_dagger,
    training_waves,
)
from rss_gym.benchmark.report import write_report
from rss_gym.benchmark.run_files import atomic_json, atomic_text, versions
from rss_gym.benchmark.videos import side_by_side
from rss_gym.demos import cached_demos, demos_in_cache
from rss_gym.demos.dataset import DemoDataset
from rss_gym.evaluation.execution import execute, exit_with_parent
from rss_gym.evaluation.labels import PERTURBATION_LABELS, perturbation_spec
from rss_gym.evaluation.policy_source import load_actor
from rss_gym.evaluation.results import EpisodeRow, ResultsLog, read_rows
from rss_gym.evaluation.rollouts import episode
from rss_gym.language.rewrite_sources import GRAMMAR, rewrite_source, source_teacher
from rss_gym.policies import TrainConfig, build_policy, load_policy, save_policy, train_bc
from rss_gym.policies.dagger import dagger
from rss_gym.policies.protocol import resolve_device
from rss_gym.tasks import suite as get_suite


def prepare_run(run_dir: Path, config: BenchmarkConfig, resume: bool) -> dict:
    """Create ``run_dir`` with its config and metadata, or check that a resumed run has the same config."""
    saved = run_dir / "config.yaml"
    as_dict = config.to_dict()
    revision = expert_revision(config.suites)
    if saved.exists():
        if not resume:
            raise FileExistsError(
                f"{run_dir} holds a run already; pass --resume to finish it, or choose another --name"
            )
        old = yaml.safe_load(saved.read_text())
        if old != as_dict:
            diff = sorted(k for k in set(old) | set(as_dict) if old.get(k) != as_dict.get(k))
            raise ValueError(f"{run_dir} was started with another config (differs in {diff}); resume it with that one")
        meta = json.loads((run_dir / "run.json").read_text())
        started_with = meta.get("expert_revision", 1)  # runs from before the revision was recorded: 1
        if started_with != revision:
            raise ValueError(
                f"{run_dir} was started with the scripted experts' revision {started_with}, and this rss-gym's are "
                f"revision {revision}: its demonstrations and policies come from other experts; "
                "choose another --name to run it again"
            )
        return meta
    other = [run_dir / n for n in ("results.jsonl", "run.json", "report.md", "policies") if (run_dir / n).exists()]
    if other:  # e.g. an `rss-gym eval` run: its rows must not be mixed with the benchmark's
        raise FileExistsError(
            f"{other[0]} exists and {run_dir} holds no benchmark run; choose another --name or --runs"
        )
    run_dir.mkdir(parents=True, exist_ok=True)
    ex = config.experiments
    meta = {
        "name": run_dir.name,
        "preset": config.preset,
        "seed": config.seed,
        "gamma": config.eval.gamma,
        "columns": {k: list(e.perturbations) if (e := getattr(ex, k)) else [] for k in ("destructive", "obfuscated")},
        "perturbations": dict(PERTURBATION_LABELS),
        "config": as_dict,
        "versions": versions(),
        "expert_revision": revision,
        "command": sys.argv,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    atomic_json(run_dir / "run.json", meta)
    atomic_text(saved, yaml.safe_dump(as_dict, sort_keys=False))  # written last: it marks the run as started
    return meta


def demos_for(suite: str, config: BenchmarkConfig, run_dir: Path, workers: int | None, progress: bool) -> Path:
    """The suite's demonstrations: reused from the cache (or the run) when present, else collected."""
    return cached_demos(**_demo_request(suite, config, run_dir), workers=workers, progress=progress)


def cached_suites(config: BenchmarkConfig, run_dir: Path) -> set[str]:
    """The suites of the plan whose demonstrations are already in the cache (or the run)."""
    suites = demo_suites(policy_jobs(config))
    return {s for s in suites if demos_in_cache(**_demo_request(s, config, run_dir))}


def _demo_request(suite: str, config: BenchmarkConfig, run_dir: Path) -> dict:
    d = config.demos
    folder = Path(d.cache) if d.cache else Path(run_dir) / "demos"
    made = {"env_kwargs": env_kwargs(config)} | ({"env_id": bench_suite(suite).env_id} if is_libero(suite) else {})
    return dict(
        suite=suite, folder=folder, episodes_per_task=d.episodes_per_task, noise=d.noise, seed=config.seed,
        **observation(config), **made,
    )  # fmt: skip


def trained(policy: Path) -> bool:
    """Whether a policy folder of the run holds a saved policy (both files are written atomically)."""
    return (policy / "config.json").exists() and (policy / "model.safetensors").exists()


def train_policy(
    job: PolicyJob, demos: list[Path], policy_dir: Path, config: BenchmarkConfig, progress: bool, device: str = "auto"
) -> Path:
    """Train (or adapt) one policy of the plan on ``demos`` into ``policy_dir/<suite>/<name>`` on
    ``device`` (a torch device name, or ``auto``); skipped if it exists."""
    out = policy_dir / job.suite / job.name
    if trained(out):
        return out
    t = config.train
    mcsi = job.training == "mcsi"
    horizon = action_horizon(config, job.head)
    keys = ("state", *(policy_config(config, job.head, 1).cameras or ()))  # what the run's policies read
    data = DemoDataset(demos, split=job.split, obs_keys=keys, action_horizon=horizon, max_per_task=job.max_per_task)
    # Seeded here, before the weights are drawn: a resumed run that trains only some policies
    # must initialise each exactly as an uninterrupted run does.
    torch.manual_seed(config.seed)
    if job.init_from:
        policy = load_policy(policy_dir / job.suite / job.init_from).train()
    else:
        first = data.demos[0]
        policy = build_policy(
            policy_config(config, job.head, state_dim=first.obs["state"].shape[1], action_dim=first.actions.shape[-1])
        )
    cfg = TrainConfig(
        steps=job.steps,
        batch_size=t.mcsi_batch_size if mcsi else t.batch_size,
        mcsi_k=t.mcsi_k if mcsi else 0,
        mcsi_draws=t.mcsi_draws if mcsi else 0,
        lr=t.lr,
        cond_dropout=t.cond_dropout,
        warmup=min(200, max(1, job.steps // 10)),
        seed=config.seed,
    )
    teacher = None
    if mcsi and job.teacher != GRAMMAR:
        teacher = source_teacher(rewrite_source(job.teacher, config.rewrites.get(job.teacher)))
    start = time.perf_counter()
    policy, history = train_bc(policy, data, cfg, teacher=teacher, progress=progress, device=device)
    dagger_history = []
    if runs_dagger(config, job):
        # DAgger after BC: the policy's own rollouts, labelled by the expert, in the run's dagger/<name>/
        rollouts = policy_dir.parent / "dagger" / job.name
        policy, dagger_history, _ = dagger(
            policy,
            demos,
            rollouts,
            config.dagger.to_config(),
            cfg,
            teacher,
            progress,
            log=lambda m: None,
            device=device,
        )
    meta = {
        "job": asdict(job),
        "train": asdict(cfg),
        "demos": [str(d) for d in demos],
        "seconds": time.perf_counter() - start,
        "device": str(resolve_device(device)),
        "history": history,
        "dagger": dagger_history,
    }
    meta["final_loss"] = history[-1]["loss"]
    return save_policy(policy, out, meta)


def _train_in_worker(
    job: PolicyJob, demos: list[Path], policy_dir: Path, config: BenchmarkConfig, threads: int, device: str
):
    torch.set_num_threads(threads)
    start = time.perf_counter()
    train_policy(job, demos, policy_dir, config, progress=False, device=device)
    return time.perf_counter() - start


def train_policies(
    config: BenchmarkConfig,
    demos: dict[str, Path],
    policy_dir: Path,
    workers: int,
    progress: bool,
    log=print,
    device: str = "auto",
) -> None:
    """Train every policy of the plan that is not in ``policy_dir`` yet, wave by wave
    (:func:`~rss_gym.benchmark.plan.training_waves`) on ``device``: the jobs of a wave side by side
    in spawned processes, each on the threads the plan gives it (on a GPU, sharing it)."""
    cores = os.cpu_count() or 1
    for wave, threads in training_waves(config, workers, cores):
        todo = [j for j in wave if not trained(policy_dir / j.suite / j.name)]
        if not todo:
            continue
        paths = {j.name: [demos[s] for s in j.trains_on] for j in todo}
        if len(todo) == 1:
            before = torch.get_num_threads()
            torch.set_num_threads(threads)
            try:
                train_policy(todo[0], paths[todo[0].name], policy_dir, config, progress, device)
            finally:
                torch.set_num_threads(before)
            continue
        log(f"training {', '.join(j.name for j in todo)} side by side, {threads} thread(s) each (no progress bars)")
        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(
            min(workers, len(todo)), mp_context=ctx, initializer=exit_with_parent, initargs=(os.getpid(),)
        ) as ex:
            futures = {
                ex.submit(_train_in_worker, j, paths[j.name], policy_dir, config, threads, device): j for j in todo
            }
            for f in as_completed(futures):
                log(f"trained {futures[f].suite}/{futures[f].name} in {f.result():.0f} s")


def run_benchmark(
    config: BenchmarkConfig,
    run_dir: str | Path,
    resume: bool = False,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    log=print,
    device: str = "auto",
) -> Path:
    """Run the whole benchmark into ``run_dir``; returns the report's path. The policies train on
    ``device`` (``auto``: CUDA when torch sees one, else the CPU); demonstrations and evaluation
    run in CPU worker processes, one per core unless the config says."""
    run_dir = Path(run_dir).resolve()
    resolve_device(device)  # an unknown or absent device is an error before anything runs
    prepare_run(run_dir, config, resume)
    workers = config.workers
    # measured here, before any stage runs
    estimate = estimate_run(config, workers, device=device, cached=cached_suites(config, run_dir))
    log(estimate.describe())
    timings = {}
    t0 = time.perf_counter()
    jobs = policy_jobs(config)
    suites = demo_suites(jobs)
    demos = {s: demos_for(s, config, run_dir, workers, progress) for s in suites}
    timings["demos"] = time.perf_counter() - t0
    log(f"demos ready ({timings['demos']:.0f} s): " + ", ".join(str(p) for p in demos.values()))

    t0 = time.perf_counter()
    policy_dir = run_dir / "policies"
    train_policies(config, demos, policy_dir, workers or os.cpu_count() or 1, progress, log, device)
    timings["train"] = time.perf_counter() - t0
    log(f"{len(jobs)} policies ready ({timings['train']:.0f} s) in {policy_dir}")

    t0 = time.perf_counter()
    units = build_units(config, str(policy_dir))
    with ResultsLog(run_dir / "results.jsonl") as results:
        summary = execute(units, results, backend=backend, workers=workers, address=address, progress=progress)
    # elapsed, not a sum of the rows' wall_time (which overlap within a unit); a resumed run adds
    # this session's time to that of the sessions that finished before it
    earlier = run_dir / "timings.json"
    timings["eval"] = (
        time.perf_counter() - t0 + (json.loads(earlier.read_text()).get("eval", 0.0) if earlier.exists() else 0.0)
    )
    log(f"{summary['episodes']} episodes in {summary['units']} units ({timings['eval']:.0f} s)")

    t0 = time.perf_counter()
    videos = write_videos(config, run_dir, policy_dir)
    timings["videos"] = time.perf_counter() - t0
    # the estimate beside what each stage took (a resumed run's stages count this session only,
    # but for evaluation, which adds the earlier sessions')
    atomic_json(run_dir / "timings.json", {**timings, "estimate": estimate.to_dict(), "videos_written": videos})
    return write_report(run_dir)


def video_episodes(config: BenchmarkConfig, rows: list[EpisodeRow]) -> list[tuple[int, int, str]]:
    """(task, initial state, label) of the episodes to film: first those where +RAS changed the
    base policy's outcome (the configured perturbation first), then spread over the tasks."""
    v, gamma = config.videos, config.eval.gamma
    s = get_suite(v.suite)
    outcome = {
        (r.task, r.init_state, r.perturbation, r.gamma): r.success
        for r in rows
        if r.suite == s.name and r.policy == "base" and r.flow_steps is None
    }
    flips = sorted(
        {
            (t, k, label)
            for (t, k, label, g) in outcome
            if g == 1.0 and outcome.get((t, k, label, gamma)) not in (None, outcome[(t, k, label, g)])
        },
        key=lambda e: (e[2] != v.perturbation, e[2], e[0], e[1]),
    )
    spread = [((i * len(s.tasks)) // v.count, 0, v.perturbation) for i in range(v.count)]
    chosen = flips[: v.count]
    chosen += [e for e in spread if e not in chosen][: v.count - len(chosen)]
    return chosen


def write_videos(config: BenchmarkConfig, run_dir: Path, policy_dir: Path) -> list[dict]:
    """The configured side-by-side rollouts (base vs steered), skipped when already written."""
    v = config.videos
    if not v or not v.count:
        return []
    s = get_suite(v.suite)
    jobs = {(j.suite, j.name): j for j in policy_jobs(config)}
    if not any(name == "base" for _, name in jobs):
        return []
    source = policy_dir / find_job(jobs, s.name, "base").suite / "base"
    if not source.exists():
        return []
    actor = load_actor(str(source))
    gamma = config.eval.gamma
    out = []
    for task, k, label in video_episodes(config, read_rows(run_dir / "results.jsonl")):
        path = run_dir / "videos" / f"{s.name}_task{task}_init{k}_{label}.mp4"
        name = str(path.relative_to(run_dir))  # recorded relative to the run, which may be moved or copied
        if path.exists():
            out.append({"path": name})
            continue
        tmp = path.with_suffix(".partial.mp4")
        spec = episode(s.name, task, k, perturbation_spec(label), config.seed)
        result = side_by_side(
            tmp, ("base", actor.lockstep_fn(1.0)), (f"+RAS gamma {gamma:g}", actor.lockstep_fn(gamma)), spec, v.size
        )
        os.replace(tmp, path)
        out.append({**result, "path": name})
    return out
