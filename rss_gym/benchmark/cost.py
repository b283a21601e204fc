"""What a benchmark run will cost on this machine, estimated before it starts.

The plan (demonstrations, optimizer steps, episodes) comes from the config; the rates are
measured here and now, in about 25 seconds: recorded expert demonstrations of each suite, a
spawned worker's start-up, the env's reset and step, the configured policy's build and training
step at its batch (with as many jobs training beside it as its wave trains at once), an
evaluation step in the lockstep runner at the evaluation batch (plain and steered), a video
frame, and how much slower a process steps its env while every worker steps one (a machine's
cores share caches and memory bandwidth, or are two hyperthreads of one core): demos and
evaluation, which keep every worker busy, are estimated at that slowdown. Evaluation is given
as a range, because an episode ends at success: from every episode as short as the expert's
demonstration to every episode running to the step limit (an untrained or failing policy).
Demonstrations already in the cache cost nothing. The pipeline prints the estimate and records
it in ``timings.json`` beside the measured stage times.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Collection
from contextlib import contextmanager
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np
import torch

from rss_gym.benchmark.bench_suites import bench_suite, is_libero
from rss_gym.benchmark.config import BenchmarkConfig
from rss_gym.benchmark.plan import (
    PolicyJob,
    build_units,
    demo_suites,
    env_kwargs,
    observation,
    policy_config,
    policy_jobs,
    runs_dagger,
    training_waves,
)
from rss_gym.demos.rollout import DEMO_INIT_OFFSET, DemoJob, run_demo, run_many
from rss_gym.env_kwargs import frozen_env_kwargs
from rss_gym.evaluation.policy_source import Actor
from rss_gym.evaluation.rollouts import EnvPool, episode, run_episodes
from rss_gym.expert import expert
from rss_gym.policies import build_policy
from rss_gym.policies.protocol import resolve_device


@dataclass(frozen=True)
class Rates:
    """Per-process costs measured on this machine (seconds)."""

    demo: dict[str, float]  # a recorded demonstration (reset, expert, recording), per suite
    env_step: dict[str, float]  # an env step alone, per suite
    reset: dict[str, float]  # an episode's reset, per suite
    demo_length: dict[str, float]  # the expert's episode length, per suite (steps)
    train_step: dict[str, dict[int, float]]  # an optimizer step, per head and torch threads (as the plan trains)
    eval_overhead: float  # an evaluation env step's cost beyond the env's own step (its share of the
    #   batched policy call, the instruction's perturbation and encoding, the lockstep runner)
    steered_overhead: float  # the same, steered (the doubled batch)
    policy_build: float  # a process's first policy (the text encoder's weights loaded from disk)
    policy_load: float  # every further policy of the process (the encoder's weights are cached)
    worker_start: float  # a spawned worker process importing torch, MuJoCo and the library
    frame: float  # rendering one video frame
    slowdown: float  # how many times longer an env step takes while every worker steps one (shared
    #   caches and memory bandwidth, two hyperthreads of one core): applied to demos and evaluation
    train_device: str  # where the training step was timed, as the run trains: "cpu", or e.g. "cuda:0 (NVIDIA L4)"


@dataclass(frozen=True)
class Estimate:
    """Planned work and the seconds it should take, per stage (evaluation as low..high)."""

    workers: int
    demos: int
    cached: list[str]  # the suites whose demonstrations are on disk already
    demo_steps: int
    train_steps: int
    policies: int
    episodes: int
    eval_steps_max: int
    seconds: dict[str, float]  # demos, train, eval_low, eval_high, videos
    rates: Rates

    @property
    def low(self) -> float:
        s = self.seconds
        return s["demos"] + s["train"] + s["eval_low"] + s["videos"]

    @property
    def high(self) -> float:
        s = self.seconds
        return s["demos"] + s["train"] + s["eval_high"] + s["videos"]

    def to_dict(self) -> dict:
        return {**asdict(self), "total_low": self.low, "total_high": self.high}

    def describe(self) -> str:
        s, m = self.seconds, _minutes
        cached = f" ({', '.join(self.cached)} in the cache)" if self.cached else ""
        return (
            f"plan: {self.demos:,} demonstrations, {self.policies} policies ({self.train_steps:,} optimizer steps), "
            f"{self.episodes:,} episodes (at most {self.eval_steps_max:,} env steps)\n"
            f"estimate on this machine, {self.workers} worker(s): demos {m(s['demos'])}{cached}, "
            f"training {m(s['train'])} on {self.rates.train_device}, "
            f"evaluation {m(s['eval_low'])}-{m(s['eval_high'])} (every episode as short as the expert's .. "
            f"every episode to its step limit), videos {m(s['videos'])}; total {m(self.low)}-{m(self.high)}\n"
            f"(demos and evaluation split over the workers, on the CPU: on one, evaluation would take "
            f"{m(s['eval_low'] * self.workers)}-{m(s['eval_high'] * self.workers)})"
        )


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


def _timed(fn, repeats: int) -> float:
    """The median time of ``fn()`` over ``repeats`` calls, after one untimed call."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _demo_job(suite_name: str, task: int, k: int, noise: float, kwargs: dict, seen: dict) -> DemoJob:
    """The job of demonstration ``k`` of ``task`` as collection runs it (a LIBERO suite's from its
    placement draws), its env made with ``kwargs`` and the obs mode ``seen``."""
    if is_libero(suite_name):
        s = bench_suite(suite_name)
        return DemoJob(
            s.env_id, task, k, noise=noise, env_id=s.env_id, env_kwargs=frozen_env_kwargs(kwargs), placement=True
        )
    return DemoJob(suite_name, task, DEMO_INIT_OFFSET + k, noise=noise, env_kwargs=frozen_env_kwargs(kwargs), **seen)


def _demo_start(suite_name: str, k: int) -> dict:
    """The reset options of demonstration ``k``'s start: a LIBERO placement draw, or a Tabletop
    initial state past the evaluation's."""
    return {"placement": k} if is_libero(suite_name) else {"init_state": DEMO_INIT_OFFSET + k}


def _expert_episode(suite_name: str, task: int, kwargs: dict, seen: dict) -> tuple[int, float, float]:
    """One expert episode: its length, its reset's seconds and the median seconds of an env step."""
    s = bench_suite(suite_name)
    env = gym.make(s.env_id, **seen, **kwargs)
    start = time.perf_counter()
    obs, _ = env.reset(options={"task": task, **_demo_start(suite_name, 0)})
    reset = time.perf_counter() - start
    guide = expert(env)
    steps = []
    for _ in range(s.max_episode_steps):
        action = guide.act(obs)
        t = time.perf_counter()
        obs, _, terminated, truncated, info = env.step(action)
        steps.append(time.perf_counter() - t)
        if terminated or truncated or info.get("is_success"):
            break
    env.close()
    return len(steps), reset, float(np.median(steps))


def _demo_seconds(suite_name: str, task: int, noise: float, kwargs: dict, seen: dict) -> float:
    """The seconds of a recorded demonstration as collection runs it (two of them, one env made)."""
    jobs = [_demo_job(suite_name, task, k, noise, kwargs, seen) for k in range(2)]
    start = time.perf_counter()
    list(run_many(run_demo, jobs, workers=1))
    return (time.perf_counter() - start) / len(jobs)


def _lockstep_step(act, suite_name: str, batch: int, pool: EnvPool) -> float:
    """The seconds per env step of ``batch`` masked-instruction episodes of the suite run in
    lockstep by the evaluation's runner (an untrained policy: every episode runs to its limit)."""
    tasks = len(bench_suite(suite_name).tasks)
    specs = [episode(suite_name, k % tasks, k // tasks, "mask:p=0.4") for k in range(batch)]
    start = time.perf_counter()
    results = run_episodes(act, specs, num_envs=batch, pool=pool)
    return (time.perf_counter() - start) / sum(r.steps for r in results)


def _policy_share(act, suite_name: str, batch: int, kwargs: dict) -> float:
    """The seconds per env step of the policy's calls on ``batch`` observations of one reset of
    the suite (with masked instructions). For LIBERO, whose envs cost 0.3-0.5 GB each and whose
    episodes run to 220-520 steps, where a lockstep of ``batch`` envs would take minutes."""
    env = gym.make(bench_suite(suite_name).env_id, **kwargs)
    obs, _ = env.reset(options={"task": 0, "init_state": 0})
    env.close()
    words = obs["instruction"].split()
    texts = [" ".join(w for j, w in enumerate(words) if (i + j) % 3) for i in range(batch)]
    obs_batch = {k: np.stack([v] * batch) for k, v in obs.items() if k != "instruction"}
    obs_batch.update(instruction=texts, slot=np.arange(batch))
    return _timed(lambda: act(obs_batch), 5) / batch


def _expert_steps(suite_name: str, kwargs: dict, seen: dict, seconds: float, ready, steps) -> None:
    """Step the suite's expert (episode after episode of task 0) for ``seconds`` after every
    process has passed ``ready``, and put the number of env steps on ``steps``."""
    torch.set_num_threads(1)
    s = bench_suite(suite_name)
    env = gym.make(s.env_id, **seen, **kwargs)
    episode, count = 0, 0
    obs, _ = env.reset(options={"task": 0, **_demo_start(suite_name, episode)})
    guide = expert(env)
    guide.act(obs)  # the first call builds what the expert caches
    ready.wait()
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        obs, _, terminated, truncated, info = env.step(guide.act(obs))
        count += 1
        if terminated or truncated or info.get("is_success"):
            episode += 1
            obs, _ = env.reset(options={"task": 0, **_demo_start(suite_name, episode)})
            guide = expert(env)
    env.close()
    steps.put(count)


def _shared_slowdown(suite_name: str, kwargs: dict, seen: dict, workers: int, seconds: float = 1.5) -> float:
    """How many times longer an expert's env step takes while ``workers`` processes step at once
    than in one process alone, each process spawned as a worker is (1.0 for one worker)."""
    if workers <= 1:
        return 1.0
    ctx = mp.get_context("spawn")  # MuJoCo's GL contexts do not survive fork

    def steps_per_process(n: int) -> float:
        ready, steps = ctx.Barrier(n), ctx.Queue()
        procs = [
            ctx.Process(target=_expert_steps, args=(suite_name, kwargs, seen, seconds, ready, steps)) for _ in range(n)
        ]
        for proc in procs:
            proc.start()
        counts = [steps.get() for _ in procs]
        for proc in procs:
            proc.join()
        return float(np.mean(counts))

    return max(1.0, steps_per_process(1) / steps_per_process(workers))


def _training_step(policy, config: BenchmarkConfig, state_dim: int, action_dim: int, device: torch.device):
    """One optimizer step of ``policy`` on ``device`` at the run's batch, on random inputs of the
    demonstrations' shapes (its normalizer and instruction table fitted first)."""
    t, rng = config.train, np.random.default_rng(0)
    words = ["put", "the", "red", "cube", "on", "plate", "open", "drawer", "push", "bowl"]
    texts = [" ".join(rng.choice(words, 6)) for _ in range(64)]
    policy.state_encoder.fit(torch.randn(256, state_dim))
    policy.fit_text(texts)
    policy.to(device)  # where the run trains (the caller moves it back to the CPU, where evaluation runs)
    opt = torch.optim.AdamW([q for q in policy.parameters() if q.requires_grad], lr=1e-4)
    n = max(t.batch_size, t.mcsi_batch_size * max(1, t.mcsi_draws))
    obs = {"state": torch.randn(n, state_dim), "instruction": [texts[i % 64] for i in range(n)]}
    for key in policy.camera_encoders:  # a VLA's cameras: images as the demonstrations hold them
        obs[key] = torch.as_tensor(rng.integers(0, 256, (n, *policy.config.image_size, 3), dtype=np.uint8))
    obs = {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in obs.items()}
    actions = (torch.rand(n, policy.config.horizon, action_dim) * 2 - 1).to(device)  # (batch, horizon, action)
    policy.train()

    def step():
        loss = policy.loss(obs, actions).float().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    return step


def _train_until(cfg, config: BenchmarkConfig, state_dim: int, action_dim: int, threads: int, device: str, ready, stop):
    """Train a policy built from ``cfg`` until ``stop`` is set, from when every process has passed
    ``ready``: the load of a job training beside the one timed."""
    torch.set_num_threads(threads)
    step = _training_step(build_policy(cfg), config, state_dim, action_dim, torch.device(device))
    step()
    ready.wait()
    while not stop.is_set():
        step()


@contextmanager
def _training_beside(
    count: int, cfg, config: BenchmarkConfig, state_dim: int, action_dim: int, threads: int, device: str
):
    """Within the block, ``count`` spawned processes train the same policy on ``threads`` threads
    each, as the jobs of a wave train side by side (they share the caches, the memory bandwidth
    and a GPU): a step timed in the block is a step as the run takes it."""
    if count < 1:
        yield
        return
    ctx = mp.get_context("spawn")
    ready, stop = ctx.Barrier(count + 1), ctx.Event()
    args = (cfg, config, state_dim, action_dim, threads, device, ready, stop)
    procs = [ctx.Process(target=_train_until, args=args, daemon=True) for _ in range(count)]
    for proc in procs:
        proc.start()
    try:
        ready.wait()
        yield
    finally:
        stop.set()
        for proc in procs:
            proc.join()


def jobs_beside(waves: list[tuple[list[PolicyJob], int]], head: str, threads: int, workers: int) -> int:
    """How many jobs at most train beside one of ``head`` on ``threads`` threads: a wave trains in
    up to ``workers`` processes at once, and its other jobs wait their turn."""
    widest = max(len(w) for w, t in waves if t == threads and any(j.head == head for j in w))
    return min(widest, workers) - 1


def _worker_start() -> float:
    """The seconds a fresh interpreter takes to import what a spawned demo or evaluation worker imports."""
    start = time.perf_counter()
    code = "import rss_gym.demos.rollout, rss_gym.evaluation.execution"
    subprocess.run([sys.executable, "-c", code], check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    return time.perf_counter() - start


def device_name(device: torch.device) -> str:
    """``cpu``, or a CUDA device with its model, e.g. ``cuda:0 (NVIDIA L4)``."""
    if device.type != "cuda":
        return device.type
    index = device.index if device.index is not None else torch.cuda.current_device()
    return f"cuda:{index} ({torch.cuda.get_device_name(index)})"


def measure_rates(config: BenchmarkConfig, workers: int | None = None, device: str = "auto") -> Rates:
    """Measure this machine's rates for ``config`` on ``workers`` processes (default: one per core;
    a few seconds, one thread as a worker has, training on the threads the plan gives it, on
    ``device`` as the run trains: ``auto`` is CUDA when torch sees one)."""
    train_device = resolve_device(device)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        jobs = policy_jobs(config)
        suites = demo_suites(jobs)
        kwargs, seen = env_kwargs(config), observation(config)
        demo, env_step, reset, length = {}, {}, {}, {}
        for name in suites:
            ends = (0, len(bench_suite(name).tasks) - 1)  # the first and last task
            runs = [_expert_episode(name, t, kwargs, seen) for t in ends]
            length[name] = float(np.mean([r[0] for r in runs]))
            reset[name] = float(np.mean([r[1] for r in runs]))
            env_step[name] = float(np.mean([r[2] for r in runs]))
            demo[name] = float(np.mean([_demo_seconds(name, t, config.demos.noise, kwargs, seen) for t in ends]))
        worker_start = _worker_start()
        n_workers = workers or config.workers or os.cpu_count() or 1
        slowdown = _shared_slowdown(suites[0], kwargs, seen, n_workers)
        frame, v = 0.0, config.videos
        if v and v.count:
            env = gym.make(bench_suite(v.suite).env_id, render_mode="rgb_array", render_size=(v.size, v.size))
            env.reset(seed=0)
            frame = _timed(env.render, 3)
            env.close()
        batch = config.eval.batch
        env = gym.make(bench_suite(suites[0]).env_id, **seen, **kwargs)
        state_dim, action_dim = env.observation_space["state"].shape[0], env.action_space.shape[0]
        env.close()
        policies, builds = {}, []
        for head in [*dict.fromkeys(j.head for j in jobs), jobs[0].head]:
            start = time.perf_counter()
            policies[head] = build_policy(policy_config(config, head, state_dim, action_dim))
            builds.append(time.perf_counter() - start)
        build, load = builds[0], float(np.median(builds[1:]))
        train_step: dict[str, dict[int, float]] = {}
        waves = training_waves(config, n_workers, os.cpu_count() or 1)
        for head, policy in policies.items():
            cfg = policy_config(config, head, state_dim, action_dim)
            step = _training_step(policy, config, state_dim, action_dim, train_device)
            train_step[head] = {}
            for n in sorted({t for wave, t in waves if any(j.head == head for j in wave)}):
                torch.set_num_threads(n)  # as the plan trains it: alone on the cores, or side by side
                beside = jobs_beside(waves, head, n, n_workers)
                with _training_beside(beside, cfg, config, state_dim, action_dim, n, str(train_device)):
                    train_step[head][n] = _timed(step, 3)
            policy.to("cpu")
        torch.set_num_threads(1)
        policy = next(iter(policies.values())).eval()
        first = suites[0]
        actor = Actor(policy)  # as a worker runs it: chunks executed open loop, the measures recorded
        if is_libero(first):
            plain = _policy_share(actor.lockstep_fn(1.0), first, batch, kwargs)
            steered_step = _policy_share(actor.lockstep_fn(config.eval.gamma), first, batch, kwargs)
        else:
            pool = EnvPool(*actor.observation)
            _lockstep_step(actor.lockstep_fn(1.0), first, batch, pool)  # makes the envs
            plain = _lockstep_step(actor.lockstep_fn(1.0), first, batch, pool) - env_step[first]
            steered_step = _lockstep_step(actor.lockstep_fn(config.eval.gamma), first, batch, pool) - env_step[first]
            pool.close()
        return Rates(
            demo, env_step, reset, length, train_step, plain, steered_step, build, load, worker_start, frame,
            slowdown, device_name(train_device),
        )  # fmt: skip
    finally:
        torch.set_num_threads(threads)


def estimate_run(
    config: BenchmarkConfig,
    workers: int | None = None,
    rates: Rates | None = None,
    device: str = "auto",
    cached: Collection[str] = (),
) -> Estimate:
    """The plan of ``config`` and its estimated time on ``workers`` processes (default: one per
    core), its policies training on ``device``; the demonstrations of the suites ``cached`` are
    on disk already and take no time."""
    workers = workers or config.workers or os.cpu_count() or 1
    rates = rates or measure_rates(config, workers, device)
    jobs = policy_jobs(config)
    suites = demo_suites(jobs)
    per_suite = {s: len(bench_suite(s).tasks) * config.demos.episodes_per_task for s in suites}
    demo_steps = {s: n * rates.demo_length[s] for s, n in per_suite.items()}
    # Demos and evaluation keep every worker busy at once: they run at the slowdown measured for that
    # load (a training step is timed with the jobs that train beside it).
    shared = rates.slowdown if workers > 1 else 1.0
    # each suite's demonstrations are collected by a pool of its own, which starts its workers
    collected = {s: n for s, n in per_suite.items() if s not in cached}
    demos_s = sum(n * rates.demo[s] for s, n in collected.items()) / workers * shared
    demos_s += rates.worker_start * len(collected)
    train_s = rates.policy_build + len(jobs) * rates.policy_load
    for wave, threads in training_waves(config, workers, os.cpu_count() or 1):
        seconds = [j.steps * rates.train_step[j.head][threads] for j in wave]  # side by side in a wave
        train_s += max(max(seconds), sum(seconds) / min(workers, len(wave)))
    dagger_s, dagger_steps = 0.0, 0
    if (d := config.dagger) is not None:  # rollouts to the step limit at worst, and the rounds' steps
        lockstep = d.to_config().num_envs  # rollouts sharing one policy call
        for j in (j for j in jobs if runs_dagger(config, j)):
            for s in j.trains_on:
                su = bench_suite(s)
                rollouts = d.rounds * d.episodes_per_task * len(su.tasks)
                expert_step = rates.demo[s] / rates.demo_length[s]  # a step with the expert's label, recorded
                policy_share = rates.eval_overhead * config.eval.batch / lockstep  # the call, at the rollouts' width
                dagger_s += rollouts * su.max_episode_steps * (expert_step + policy_share)
            dagger_s += d.rounds * d.steps * rates.train_step[j.head][os.cpu_count() or 1]
            dagger_steps += d.rounds * d.steps
    units = build_units(config, "policies")
    episodes = Counter()  # (suite, steered) -> episodes
    for u in units:
        episodes[(u.episodes[0].episode.suite, u.gamma != 1.0)] += len(u.episodes)
    low = high = 0.0
    steps_max = 0
    for (s, steered), n in episodes.items():
        su = bench_suite(s)
        overhead = rates.steered_overhead if steered else rates.eval_overhead
        step = rates.env_step.get(s, np.mean(list(rates.env_step.values()))) + overhead
        short = rates.demo_length.get(s, su.max_episode_steps)
        reset = rates.reset.get(s, np.mean(list(rates.reset.values())))
        low += n * (short * step + reset)
        high += n * (su.max_episode_steps * step + reset)
        steps_max += n * su.max_episode_steps
    # A worker imports torch and the library, then loads the policies of its units (at worst all of them).
    startup = rates.worker_start + rates.policy_build + len({u.source for u in units}) * rates.policy_load
    eval_low, eval_high = low / workers * shared + startup, high / workers * shared + startup
    v = config.videos
    videos_s = 0.0
    if v and v.count:
        su = bench_suite(v.suite)
        videos_s = v.count * 2 * su.max_episode_steps * (rates.frame + rates.env_step.get(su.name, 0.0))
    return Estimate(
        workers=workers,
        demos=sum(per_suite.values()),
        cached=sorted(set(per_suite) & set(cached)),
        demo_steps=int(sum(demo_steps.values())),
        train_steps=sum(j.steps for j in jobs) + dagger_steps,
        policies=len(jobs),
        episodes=sum(episodes.values()),
        eval_steps_max=steps_max,
        seconds={
            "demos": demos_s,
            "train": train_s + dagger_s,
            "eval_low": eval_low,
            "eval_high": eval_high,
            "videos": videos_s,
        },
        rates=rates,
    )
