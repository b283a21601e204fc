"""What a benchmark run will cost on this machine, estimated before it starts.

The plan (demonstrations, optimizer steps, episodes) comes from the config; the rates are
measured here and now, in a few seconds: the expert stepping each suite's env, the configured
policy's training step at its batch, its lockstep call at the evaluation batch (plain and
steered), and a video frame. Evaluation is given as a range, because an episode ends at success:
from every episode as short as the expert's demonstration to every episode running to the step
limit (an untrained or failing policy). The pipeline prints the estimate and records it in
``timings.json`` beside the measured stage times.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np
import torch

from rss_gym.benchmark.config import BenchmarkConfig
from rss_gym.benchmark.plan import SHARED, build_units, demo_suites, policy_config, policy_jobs
from rss_gym.demos.rollout import DEMO_INIT_OFFSET
from rss_gym.expert import expert
from rss_gym.policies import build_policy
from rss_gym.tasks import suite as get_suite
from rss_gym.wrappers import ResidualSteering


@dataclass(frozen=True)
class Rates:
    """Per-process costs measured on this machine (seconds)."""

    expert_step: dict[str, float]  # an env step with the expert's action, per suite (demo collection)
    env_step: dict[str, float]  # an env step alone, per suite
    demo_length: dict[str, float]  # the expert's episode length, per suite (steps)
    train_step: dict[str, float]  # an optimizer step, per head
    policy_call: float  # one batched policy call at the evaluation batch
    steered_call: float  # the same, steered (the doubled batch)
    policy_build: float  # making a policy (the text encoder's weights loaded): a worker's start-up
    frame: float  # rendering one video frame


@dataclass(frozen=True)
class Estimate:
    """Planned work and the seconds it should take, per stage (evaluation as low..high)."""

    workers: int
    demos: int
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
        return (
            f"plan: {self.demos:,} demonstrations, {self.policies} policies ({self.train_steps:,} optimizer steps), "
            f"{self.episodes:,} episodes (at most {self.eval_steps_max:,} env steps)\n"
            f"estimate on this machine, {self.workers} worker(s): demos {m(s['demos'])}, training {m(s['train'])}, "
            f"evaluation {m(s['eval_low'])}-{m(s['eval_high'])} (every episode as short as the expert's .. "
            f"every episode to its step limit), videos {m(s['videos'])}; total {m(self.low)}-{m(self.high)}\n"
            f"(demos and evaluation split over the workers: on one, evaluation would take "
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


def _expert_episode(suite_name: str, task: int) -> tuple[int, float, float]:
    """One expert episode: its length, and the median seconds of a step with and without the expert."""
    s = get_suite(suite_name)
    env = gym.make(s.env_id)
    obs, _ = env.reset(options={"task": task, "init_state": DEMO_INIT_OFFSET})
    guide = expert(env)
    with_expert, alone = [], []
    for _ in range(s.max_episode_steps):
        t0 = time.perf_counter()
        action = guide.act(obs)
        t1 = time.perf_counter()
        obs, _, terminated, truncated, info = env.step(action)
        t2 = time.perf_counter()
        with_expert.append(t2 - t0)
        alone.append(t2 - t1)
        if terminated or truncated or info.get("is_success"):
            break
    env.close()
    return len(alone), float(np.median(with_expert)), float(np.median(alone))


def measure_rates(config: BenchmarkConfig) -> Rates:
    """Measure this machine's rates for ``config`` (a few seconds, one thread as a worker has)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        jobs = policy_jobs(config)
        suites = demo_suites(jobs)
        expert_step, env_step, length = {}, {}, {}
        for name in suites:
            runs = [_expert_episode(name, t) for t in (0, len(get_suite(name).tasks) - 1)]
            length[name] = float(np.mean([r[0] for r in runs]))
            expert_step[name] = float(np.mean([r[1] for r in runs]))
            env_step[name] = float(np.mean([r[2] for r in runs]))
        frame, v = 0.0, config.videos
        if v and v.count:
            env = gym.make(get_suite(v.suite).env_id, render_mode="rgb_array", render_size=(v.size, v.size))
            env.reset(seed=0)
            frame = _timed(env.render, 3)
            env.close()
        t, batch = config.train, config.eval.batch
        env = gym.make(get_suite(suites[0]).env_id)
        state_dim = env.observation_space["state"].shape[0]
        env.close()
        start = time.perf_counter()
        heads = dict.fromkeys(j.head for j in jobs)
        policies = {head: build_policy(policy_config(config, head, state_dim)) for head in heads}
        build = (time.perf_counter() - start) / len(policies)
        rng = np.random.default_rng(0)
        words = ["put", "the", "red", "cube", "on", "plate", "open", "drawer", "push", "bowl"]
        texts = [" ".join(rng.choice(words, 6)) for _ in range(64)]
        train_step = {}
        torch.set_num_threads(threads)  # training runs on the driver's threads
        for head, policy in policies.items():
            policy.state_encoder.fit(torch.randn(256, state_dim))
            policy.fit_text(texts)
            opt = torch.optim.AdamW([q for q in policy.parameters() if q.requires_grad], lr=1e-4)
            n = max(t.batch_size, t.mcsi_batch_size * max(1, t.mcsi_draws))
            obs = {"state": torch.randn(n, state_dim), "instruction": [texts[i % 64] for i in range(n)]}
            actions = torch.rand(n, policy.config.horizon, 4) * 2 - 1  # (batch, horizon, action)

            def step(policy=policy, opt=opt, obs=obs, actions=actions):
                loss = policy.loss(obs, actions).float().mean()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()

            policy.train()
            train_step[head] = _timed(step, 3)
        torch.set_num_threads(1)
        policy = next(iter(policies.values())).eval()
        obs = {"state": np.random.default_rng(0).normal(size=(batch, state_dim)), "instruction": texts[:batch]}
        plain = _timed(lambda: policy.act(obs), 5)
        steered = ResidualSteering(policy, gamma=config.eval.gamma)
        steered_call = _timed(lambda: policy.act(obs, model=steered), 5)
        return Rates(expert_step, env_step, length, train_step, plain, steered_call, build, frame)
    finally:
        torch.set_num_threads(threads)


def estimate_run(config: BenchmarkConfig, workers: int | None = None, rates: Rates | None = None) -> Estimate:
    """The plan of ``config`` and its estimated time on ``workers`` processes (default: one per core)."""
    rates = rates or measure_rates(config)
    workers = workers or config.workers or os.cpu_count() or 1
    jobs = policy_jobs(config)
    suites = demo_suites(jobs)
    per_suite = {s: len(get_suite(s).tasks) * config.demos.episodes_per_task for s in suites}
    demo_steps = {s: n * rates.demo_length[s] for s, n in per_suite.items()}
    demos_s = sum(demo_steps[s] * rates.expert_step[s] for s in suites) / workers
    train_s = sum(j.steps * rates.train_step[j.head] + rates.policy_build for j in jobs)
    dagger_s, dagger_steps = 0.0, 0
    if (d := config.dagger) is not None:  # rollouts to the step limit at worst, and the rounds' steps
        lockstep = d.to_config().num_envs  # rollouts sharing one policy call
        for j in (j for j in jobs if j.suite == SHARED):
            for s in j.trains_on:
                su = get_suite(s)
                rollouts = d.rounds * d.episodes_per_task * len(su.tasks)
                dagger_s += rollouts * su.max_episode_steps * (rates.expert_step[s] + rates.policy_call / lockstep)
            dagger_s += d.rounds * d.steps * rates.train_step[j.head]
            dagger_steps += d.rounds * d.steps
    units = build_units(config, "policies")
    episodes = Counter()  # (suite, steered) -> episodes
    for u in units:
        episodes[(u.episodes[0].episode.suite, u.gamma != 1.0)] += len(u.episodes)
    low = high = 0.0
    steps_max = 0
    for (s, steered), n in episodes.items():
        su = get_suite(s)
        call = (rates.steered_call if steered else rates.policy_call) / config.eval.batch
        step = rates.env_step.get(s, np.mean(list(rates.env_step.values()))) + call
        short = rates.demo_length.get(s, su.max_episode_steps)
        low += n * short * step
        high += n * su.max_episode_steps * step
        steps_max += n * su.max_episode_steps
    startup = rates.policy_build + 2.0  # a worker imports torch and the library, then loads its policies
    eval_low, eval_high = low / workers + startup, high / workers + startup
    v = config.videos
    videos_s = 0.0
    if v and v.count:
        su = get_suite(v.suite)
        videos_s = v.count * 2 * su.max_episode_steps * (rates.frame + rates.env_step.get(su.name, 0.0))
    return Estimate(
        workers=workers,
        demos=sum(per_suite.values()),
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
