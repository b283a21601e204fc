"""Running work units: in this process, on a pool of local processes, or on a Ray cluster; and
:func:`evaluate`, the Python API's front door to the same unit runner.

A unit runs its episodes in lockstep with one batched policy call per step (see
:func:`~rss_gym.evaluation.rollouts.run_episodes`) and returns one row per episode; the driver appends
the rows to ``results.jsonl`` as each unit finishes. A unit whose process dies is run again (up to
``retries`` times), so a killed worker costs time but no episode; units already recorded are
skipped, which is how ``--resume`` works.
"""

from __future__ import annotations

import os
import time
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import torch
from tqdm import tqdm

from rss_gym.evaluation import ray_cluster
from rss_gym.evaluation.env_source import EnvFactory, env_source, register_env_factory
from rss_gym.evaluation.labels import PERTURBATION_LABELS
from rss_gym.evaluation.policy_source import Actor, load_actor
from rss_gym.evaluation.results import EpisodeRow, ResultsLog
from rss_gym.evaluation.rollouts import ActFn, EnvPool, EpisodeResult, run_episodes
from rss_gym.evaluation.rollouts import env_threads as env_threads_for
from rss_gym.evaluation.units import PolicyEpisode, Unit, cell_episodes, chunked
from rss_gym.language.registry import format_spec, parse_spec

BACKENDS = ("local", "ray")
_worker: dict[str, Any] = {"actors": {}, "pools": {}}  # pools by Actor.observation


def run_unit(
    unit: Unit,
    act: ActFn | None = None,
    pool: EnvPool | None = None,
    device: str | None = None,
    env_threads: int = 1,
) -> list[EpisodeRow]:
    """Run one unit's episodes (one torch thread, seeded by the unit's id; the envs stepped in
    ``env_threads`` threads) and return their rows.

    Without ``act`` the policy is ``unit.source``, loaded once per process (on ``device``) and
    steered at ``unit.gamma``; with it, ``act`` runs as it is (``evaluate()``'s in-process policy).
    """
    if act is None:
        if (unit.source, device) not in _worker["actors"]:
            _worker["actors"][unit.source, device] = load_actor(unit.source, device)
        actor = _worker["actors"][unit.source, device]
        act = actor.lockstep_fn(unit.gamma, unit.flow_steps, unit.guard)
        if actor.observation not in _worker["pools"]:  # (obs_mode, image_size, wrist_camera, env_kwargs)
            _worker["pools"][actor.observation] = EnvPool(*actor.observation)
        pool = _worker["pools"][actor.observation]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with torch.random.fork_rng():
            torch.manual_seed(zlib.crc32(unit.id.encode()))
            specs = [e.episode for e in unit.episodes]
            results = run_episodes(
                act, specs, num_envs=len(specs), pool=pool, rewrites=unit.rewrites, env_threads=env_threads
            )
    finally:
        torch.set_num_threads(threads)
    return [episode_row(unit, e, r) for e, r in zip(unit.episodes, results, strict=True)]


def episode_row(unit: Unit, ep: PolicyEpisode, r: EpisodeResult) -> EpisodeRow:
    """The row of ``results.jsonl`` that records ``ep``'s result ``r``."""
    steps = parse_spec(ep.episode.perturbation)
    params = steps[0][1] if len(steps) == 1 else {name: p for name, p in steps}
    return EpisodeRow(
        key=ep.key,
        experiments=list(unit.experiments.get(ep.key, ())),
        suite=ep.episode.suite,
        task=ep.episode.task,
        task_id=r.task_id,
        init_state=ep.episode.init_state,
        perturbation=ep.label,
        perturbation_spec=ep.episode.perturbation,
        perturbation_params=params,
        instruction_original=r.instruction_original,
        instruction=r.instruction,
        policy=unit.policy,
        training=unit.training,
        head=unit.head,
        adapt_steps=unit.adapt_steps,
        gamma=unit.gamma,
        method=unit.method,
        flow_steps=unit.flow_steps,
        seed=ep.episode.seed,
        success=r.success,
        steps=r.steps,
        wall_time=round(r.seconds, 4),
        error=r.error,
        unit=unit.id,
        actions_digest=r.actions_digest,
        measures=r.measures,
        guard=unit.guard,
    )


def evaluate(
    policy: Callable[..., Any],
    env: str | EnvFactory = "goal",
    tasks: Sequence[int] | None = None,
    episodes_per_task: int = 10,
    perturbation: str = "origin",
    perturbation_params: dict[str, Any] | None = None,
    seed: int = 0,
    num_envs: int = 8,
    obs_mode: str | None = None,
    image_size: int | None = None,
    name: str = "policy",
    progress: bool = False,
    gamma: float = 1.0,
    device: str | torch.device | None = None,
    env_threads: int | None = None,
) -> list[EpisodeRow]:
    """Run ``policy`` on initial states 0..episodes_per_task-1 of ``tasks`` (default: all) of
    ``env`` under ``perturbation``; one row per episode.

    ``policy`` follows the policy protocol (:mod:`rss_gym.policies.protocol`): an rss-gym policy,
    a torch module or any callable on a batch of observations, returning actions or chunks (torch
    or numpy); it is steered by RAS at ``gamma`` (1: not steered), on ``device`` if given. ``env``
    is a Tabletop suite (``"goal"``), any Gymnasium id whose observation carries the instruction
    (``"rss_gym/MetaWorldMT10Lang-v0"``), or a callable of no arguments returning such an env
    (e.g. your env wrapped in ``LanguageConditioned``). The env's ``obs_mode`` and ``image_size``
    default to what the policy declares (``obs_keys``: state, ``image``, ``wrist_image``); the
    env is also made with the policy's ``env_kwargs`` (e.g. LIBERO's ``object_states``), if any.
    ``env_threads`` threads step the envs (default: one per core for rss-gym's own envs without
    cameras, else 1; see :func:`~rss_gym.evaluation.rollouts.env_threads`); the rows do not
    depend on it.

    The episodes are made and run as ``rss-gym eval`` and the benchmark make and run theirs (one
    seed per episode from its full spec, :func:`run_unit` on lockstep batches of ``num_envs``), so
    an episode here gives the row it gives there. ``name`` is the policy's name in the rows' keys;
    ``progress`` shows a bar of the episodes done. If the policy or an env raised in any episode,
    it raises ``RuntimeError`` with the first error once all have run (``rss-gym eval`` and the
    benchmark record such errors in the rows instead, and the report counts them).
    """
    source = env_source(env if isinstance(env, str) else register_env_factory(env))
    spec = format_spec(perturbation, perturbation_params or {})
    label = next((k for k, v in PERTURBATION_LABELS.items() if v == spec), spec)
    tasks = None if tasks is None else list(tasks)
    g = float(gamma)
    episodes = cell_episodes(source.name, label, spec, name, g, episodes_per_task, seed, tasks)
    units = chunked(
        f"{source.name}/{name}/gamma{g:g}", episodes, {e.key: () for e in episodes}, num_envs, source="", policy=name,
        training="base", head="", adapt_steps=None, gamma=g, flow_steps=None,
    )  # fmt: skip
    actor = Actor(policy, device)
    mode, size, wrist, env_kwargs = actor.observation
    act = actor.lockstep_fn(g)
    pool = EnvPool(obs_mode or mode, image_size or size, wrist, env_kwargs)
    threads = env_threads_for(env_threads, pool, [source.name])
    rows: list[EpisodeRow] = []
    try:
        with tqdm(total=len(episodes), disable=not progress, desc="eval", unit="ep") as bar:
            for unit in units:
                rows += run_unit(unit, act, pool, env_threads=threads)
                bar.update(len(unit.episodes))
    finally:
        pool.close()
    failed = [r for r in rows if r.error is not None]
    if failed:  # a policy that raised is not a policy that failed its tasks
        raise RuntimeError(
            f"{len(failed)} of {len(rows)} episodes raised; the first, {failed[0].key}: {failed[0].error}"
        )
    return rows


def pending_units(units: Sequence[Unit], done: set[str]) -> list[Unit]:
    return [u for u in units if any(e.key not in done for e in u.episodes)]


def execute(
    units: Sequence[Unit],
    log: ResultsLog,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    retries: int = 3,
    progress: bool = True,
    device: str | None = None,
) -> dict[str, Any]:
    """Run every unit with an episode missing from ``log`` (its policy on ``device``: a torch
    device name, default the CPU); returns counts and wall time."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends: {list(BACKENDS)}")
    todo = pending_units(units, log.keys)
    total = sum(len(u.episodes) for u in units)
    bar = tqdm(total=total, initial=total - sum(len(u.episodes) for u in todo), disable=not progress, unit="ep")
    start = time.perf_counter()
    before = len(log.keys)

    def record(rows: list[dict]) -> None:
        log.write(rows)
        bar.update(len(rows))

    if backend == "ray":
        _run_ray(todo, record, address, retries, device)
    elif (workers or os.cpu_count() or 1) == 1 or len(todo) <= 1:
        try:
            for unit in todo:
                record(run_unit(unit, device=device))
        finally:  # in this process: close the envs (their renderers) rather than leave them to exit
            for pool in _worker["pools"].values():
                pool.close()
            _worker["pools"].clear()
    else:
        _run_processes(todo, record, workers or os.cpu_count() or 1, retries, device)
    bar.close()
    return {"units": len(todo), "episodes": len(log.keys) - before, "seconds": time.perf_counter() - start}


def exit_with_parent(parent: int) -> None:
    """Pool initializer: end this worker when the driver is gone (even killed with -9), rather
    than wait forever on a queue nobody writes to."""
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _run_processes(todo: list[Unit], record, workers: int, retries: int, device: str | None) -> None:
    import multiprocessing as mp

    left = list(todo)
    attempts = {u.id: 0 for u in todo}
    while left:
        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=exit_with_parent, initargs=(os.getpid(),)) as ex:
            futures = {ex.submit(run_unit, u, None, None, device): u for u in left}
            left = []
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for f in done:
                    unit = futures.pop(f)
                    try:
                        record(f.result())
                    except BrokenProcessPool:  # a worker died: its unit, and every unfinished one, run again
                        attempts[unit.id] += 1
                        if attempts[unit.id] > retries:
                            raise RuntimeError(f"unit {unit.id} lost its worker {attempts[unit.id]} times") from None
                        left.append(unit)


def _run_ray(todo: list[Unit], record, address: str | None, retries: int, device: str | None) -> None:
    try:
        import ray
    except ImportError as e:
        raise ImportError("--backend ray needs Ray: pip install 'rss-gym[ray]'") from e
    if not ray.is_initialized():
        env = {k: v for k, v in os.environ.items() if k in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
        ray_cluster.connect(address, log_to_driver=False, runtime_env={"env_vars": env} if env else None)
    remote = ray.remote(num_cpus=1, max_retries=retries)(run_unit)  # a dead worker's unit is retried
    pending = {remote.remote(u, None, None, device): u for u in todo}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        unit = pending.pop(done[0])
        try:
            rows = ray.get(done[0])
        except ray.exceptions.RayError as e:
            raise RuntimeError(f"unit {unit.id} failed on the Ray cluster after {retries} retries: {e}") from e
        record(rows)
