"""Rolling a policy out on many episodes at once: envs in lockstep, one batched policy call per step."""

from __future__ import annotations

import hashlib
import os
import time
import traceback
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from rss_gym.evaluation.env_source import env_source
from rss_gym.wrappers import InstructionNoise

#: A batch of observations (``{"instruction": [str], "state": (N, d), ..., "slot": (N,)}``, numpy)
#: -> (N, action_dim) actions, or (N, k, action_dim) chunks executed open loop (the policy is asked
#: again for an env when its chunk is spent), optionally with per-episode measures: ``(actions,
#: {name: (N,) values})``. An ActFn with ``reset(slot)`` is told each episode's start.
ActFn = Callable[[dict[str, Any]], Any]


@dataclass(frozen=True)
class Episode:
    """One evaluation episode: a task's fixed initial state under a perturbation (spec string).

    Make it with :func:`episode`, which seeds it from what it is.
    """

    suite: str  # the env's name (see env_source): a Tabletop suite, a Gymnasium id, module:factory
    task: int
    init_state: int
    perturbation: str = "origin"  # a perturbation or composition, e.g. "mask:p=0.2"
    seed: int = 0  # seeds the perturbation's draws (and a Tabletop env's reset)


@dataclass(frozen=True)
class EpisodeResult:
    suite: str
    task: int
    task_id: str
    init_state: int
    perturbation: str
    instruction: str
    instruction_original: str
    success: bool
    steps: int
    seconds: float  # from the episode's reset to its end, while it shared the lockstep batch
    seed: int = 0
    error: str | None = None
    actions_digest: str = ""  # SHA-256 (first 16 hex digits) of the float32 actions the env received
    measures: dict[str, float] = field(default_factory=dict)  # means over the episode's policy calls


def episode(suite: str, task: int, init_state: int, perturbation: str = "origin", seed: int = 0) -> Episode:
    """The episode of ``task``'s initial state ``init_state`` of the env ``suite`` (any name
    :func:`~rss_gym.evaluation.env_source.env_source` takes) under ``perturbation`` (its full spec,
    parameters included) in the run seeded ``seed``. Its own seed is a function of all of these,
    not of when or where it runs: ``evaluate()``, ``rss-gym eval`` and the benchmark all make their
    episodes here, so the same episode is the same in each."""
    name = env_source(suite).name
    key = f"{name}/{task}/{init_state}/{perturbation}/{seed}"
    return Episode(name, task, init_state, perturbation, zlib.crc32(key.encode()))


class EnvPool:
    """Envs of each env name, made once and reused across batches (making one costs ~35 ms)."""

    def __init__(
        self, obs_mode: str = "state", image_size: int | tuple[int, int] = 128, wrist_camera: bool = False,
        env_kwargs: Mapping[str, Any] | Iterable[tuple[str, Any]] = (),
    ):  # fmt: skip
        self.obs_mode, self.image_size, self.wrist_camera = obs_mode, image_size, wrist_camera
        self.env_kwargs = dict(env_kwargs)  # what else every env is made with (a policy's env_kwargs)
        self._free, self._all = {}, []

    def take(self, suite: str, perturbation: str, rewrites: dict | None = None, seed: int | None = None) -> gym.Env:
        """An env of ``suite`` under ``perturbation`` (its ``InstructionNoise`` seeded ``seed``)."""
        free = self._free.setdefault(suite, [])
        if free:
            base = free.pop()
        else:
            base = env_source(suite).make(self.obs_mode, self.image_size, self.wrist_camera, self.env_kwargs)
            self._all.append(base)
        return InstructionNoise(base, perturbation, seed=seed, rewrites=rewrites)

    def give_back(self, suite: str, env: gym.Env) -> None:
        self._free.setdefault(suite, []).append(env.env)

    def close(self) -> None:
        for e in self._all:
            e.close()
        self._all, self._free = [], {}


def env_threads(requested: int | None, pool: EnvPool, suites: Sequence[str]) -> int:
    """How many threads step ``pool``'s envs of ``suites``: ``requested``, or by default (None)
    one per core for rss-gym's own envs without cameras (MuJoCo releases the GIL while it steps,
    so their steps run in parallel) and 1 for anything else (a user's env is not assumed to be
    thread-safe; pass a number to say it is)."""
    cameras = pool.obs_mode != "state" or pool.wrist_camera
    if requested is None:
        own = all(env_source(s).own for s in suites)
        return len(os.sched_getaffinity(0)) if own and not cameras else 1
    if not isinstance(requested, int) or requested < 1:
        raise ValueError(f"env_threads={requested!r}: give a number of threads >= 1, or None for the default")
    if requested > 1 and cameras:
        raise ValueError(
            f"env_threads={requested} with obs_mode {pool.obs_mode!r}: envs that render step in one thread (a "
            "renderer's GL context belongs to the thread that made it); use env_threads=1"
        )
    return requested


def _error(e: BaseException) -> str:
    """The exception and where it was raised (its innermost frame), on one line."""
    frames = traceback.extract_tb(e.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno} in {frames[-1].name})" if frames else ""
    return f"{type(e).__name__}: {e}{where}"


def run_episodes(
    act: ActFn,
    specs: Sequence[Episode],
    num_envs: int = 8,
    pool: EnvPool | None = None,
    on_result: Callable[[Episode, EpisodeResult], None] | None = None,
    progress: bool = False,
    rewrites: dict | None = None,
    env_threads: int = 1,
) -> list[EpisodeResult]:
    """Run ``act`` (a batch of observations -> (N, action_dim) actions) on ``specs``, in order.

    ``num_envs`` episodes run in lockstep, one policy call per step for all of them; the batch's
    ``"slot"`` names each row's env slot, and an ``act`` with ``reset(slot)`` is told when a slot
    starts an episode (after the env's reset; an error there ends that episode). An ``act``
    that answers (N, k, action_dim) chunks is asked, each step, only for the envs whose chunk is
    spent; one that answers ``(actions, measures)`` (measures: name -> (N,) values, e.g. the
    steering's instruction share) gets each measure's mean over an episode's calls recorded in
    its result. The results
    depend only on the specs and their order (and on the policy being deterministic given its
    batch), so the same list gives the same results. An exception in an episode's env, or in
    the policy call, ends the episodes it touches with ``error`` set and ``success=False``.
    ``rewrites`` are rewrite tables by source name, for specs of the ``rewrite`` perturbation.
    ``env_threads`` > 1 steps the envs of a step in that many threads (see :func:`env_threads`);
    each env's episode is what it would be in one thread, since each env only sees its own
    actions and the batch, episode starts and results are made in slot order as before.
    Returns one result per spec, in the order of ``specs``.
    """
    own_pool = pool is None
    pool = pool or EnvPool()
    reset = getattr(act, "reset", None)
    queue = list(enumerate(specs))
    slots: list[dict | None] = [None] * min(num_envs, len(queue))
    results: list[EpisodeResult | None] = [None] * len(specs)
    bar = tqdm(total=len(specs), disable=not progress, desc="eval", unit="ep")

    def finish(i: int, success: bool, instruction: str, error: str | None = None) -> None:
        s = slots[i]
        spec = s["spec"]
        r = EpisodeResult(
            suite=spec.suite,
            task=spec.task,
            task_id=s["info"].get("task_id", ""),
            init_state=spec.init_state,
            perturbation=spec.perturbation,
            instruction=instruction,
            instruction_original=s["info"].get("instruction_original", ""),
            success=success,
            steps=s["steps"],
            seconds=time.perf_counter() - s["t0"],
            seed=spec.seed,
            error=error,
            actions_digest=s["digest"].hexdigest()[:16],
            measures={k: round(total / n, 6) for k, (total, n) in s["measures"].items()},
        )
        results[s["index"]] = r
        if on_result is not None:
            on_result(spec, r)
        pool.give_back(spec.suite, s["env"])
        slots[i] = None
        bar.update(1)

    def start(i: int) -> None:
        while queue:
            index, spec = queue.pop(0)
            seed, options, noise_seed = env_source(spec.suite).reset_args(spec.task, spec.init_state, spec.seed)
            env = pool.take(spec.suite, spec.perturbation, rewrites, noise_seed)
            slots[i] = {"index": index, "spec": spec, "env": env, "steps": 0, "t0": time.perf_counter(), "info": {}}
            slots[i].update(digest=hashlib.sha256(), queue=[], measures={})
            try:
                obs, info = env.reset(seed=seed, options=options)
                if reset is not None:
                    reset(i)
            except Exception as e:  # noqa: BLE001 - recorded in the episode's row
                finish(i, False, "", _error(e))
                continue
            slots[i].update(obs=obs, info=info)
            return

    def step_envs(share: list[int]) -> list[Any]:
        """Each env of ``share`` stepped with its next action: what it returned, or what it raised."""
        out: list[Any] = []
        for i in share:
            s = slots[i]
            action = s["queue"].pop(0)
            s["digest"].update(np.asarray(action, dtype=np.float32).tobytes())
            try:
                out.append(s["env"].step(action))
            except Exception as e:  # noqa: BLE001 - recorded in the episode's row
                out.append(e)
        return out

    # threads start only when a step is first shared out (never with env_threads=1)
    with ThreadPoolExecutor(env_threads, thread_name_prefix="env") as threads:
        for i in range(len(slots)):
            start(i)
        while any(s is not None for s in slots):
            asking = [i for i, s in enumerate(slots) if s is not None and not s["queue"]]
            if asking:
                first = slots[asking[0]]["obs"]
                batch = {"instruction": [slots[i]["obs"]["instruction"] for i in asking]}
                for key in first:
                    if key != "instruction":
                        batch[key] = np.stack([slots[i]["obs"][key] for i in asking])
                batch["slot"] = np.array(asking)
                try:
                    out = act(batch)
                    measures = {}
                    if isinstance(out, tuple):
                        out, measures = out
                    actions = np.asarray(out)
                except Exception as e:  # noqa: BLE001 - the policy failed on this batch: end its episodes
                    message = _error(e)
                    for i in asking:
                        finish(i, False, slots[i]["obs"]["instruction"], message)
                        start(i)
                    continue
                for j, i in enumerate(asking):
                    slots[i]["queue"] = list(actions[j]) if actions.ndim == 3 else [actions[j]]
                    for name, values in measures.items():
                        total, n = slots[i]["measures"].get(name, (0.0, 0))
                        slots[i]["measures"][name] = (total + float(values[j]), n + 1)
            active = [i for i, s in enumerate(slots) if s is not None]
            if env_threads == 1 or len(active) < 2:
                outcomes = step_envs(active)
            else:  # the slots in contiguous shares, one per thread
                parts = min(env_threads, len(active))
                bounds = [len(active) * k // parts for k in range(parts + 1)]
                shares = [active[a:b] for a, b in zip(bounds, bounds[1:], strict=False)]
                outcomes = [o for part in threads.map(step_envs, shares) for o in part]
            for i, out in zip(active, outcomes, strict=True):
                s = slots[i]
                if isinstance(out, BaseException):
                    finish(i, False, s["obs"]["instruction"], _error(out))
                    start(i)
                    continue
                obs, _, terminated, truncated, info = out
                s["steps"] += 1
                s["obs"], s["info"] = obs, info
                if terminated or truncated:
                    finish(i, bool(info["is_success"]), obs["instruction"])
                    start(i)
    bar.close()
    if own_pool:
        pool.close()
    return results  # type: ignore[return-value]
