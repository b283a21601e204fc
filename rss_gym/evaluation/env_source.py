"""Envs to evaluate on, named by a Tabletop suite, a Gymnasium id or a ``module:factory``.

Any env whose observation is a Dict with a Text ``"instruction"`` entry can be evaluated: every
env rss-gym registers, and a user's own env wrapped in ``LanguageConditioned``. An
:class:`EnvSource` says how to make the env and how its episodes are fixed:

- the Tabletop suites (``"goal"``, or ``"rss_gym/TabletopGoal-v0"``) have fixed initial states,
  chosen by ``reset(options={"task": t, "init_state": k})``; the episode's seed draws only the
  perturbation, so an initial state is the same under every perturbation;
- any other env's initial state ``k`` of task ``t`` is ``reset(seed=...)`` with a seed made from
  the env's name, ``t`` and ``k`` alone (the perturbation is drawn from the episode's own seed),
  and so is the same under every perturbation too. An env with several tasks lists them as
  ``task_names`` (an attribute of the env or one of its wrappers) and takes
  ``reset(options={"task": t})``, as rss-gym's Fetch, Kitchen and MT10 envs do; any other env
  is one task, 0. An env that ships fixed initial states (it has ``init_state_count``, as
  rss-gym's LIBERO envs do) starts state ``k`` as ``reset(options={"task": t, "init_state": k})``,
  as openpi's and LeRobot's LIBERO evaluations start theirs;
- LIBERO's suites go by their own names too (``"libero_goal"``: ``rss_gym/LiberoGoal-v0``).

>>> env_source("goal").name, env_source("rss_gym/TabletopGoal-v0").name
('goal', 'goal')
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

import gymnasium as gym
from gymnasium import spaces

from rss_gym.evaluation.module_attr import import_attr
from rss_gym.registration import LIBERO_SUITES
from rss_gym.tasks import suite as get_suite
from rss_gym.tasks import suites
from rss_gym.tasks import tasks as get_tasks

EnvFactory = Callable[[], gym.Env]

_factories: dict[str, EnvFactory] = {}  # envs made by a callable of this process, by name


@dataclass(frozen=True)
class EnvSource:
    """An env to evaluate on: ``name`` (what rows and the report call it), how to make it, its tasks."""

    name: str
    tasks: tuple[str, ...]  # one name (or instruction) per task index
    suite: str | None = None  # the Tabletop suite, whose initial states are fixed by reset options
    env_id: str | None = None  # a Gymnasium id, made with gym.make
    init_states: bool = False  # the env ships fixed initial states, chosen by reset(options={"init_state": k})

    @property
    def multi_task(self) -> bool:
        return self.suite is not None or len(self.tasks) > 1

    @property
    def own(self) -> bool:
        """Whether it is one of rss-gym's own envs (a Tabletop suite or an ``rss_gym/`` id): each
        instance holds its own MuJoCo model and data, so instances step safely in parallel threads
        (MuJoCo releases the GIL while it steps). A user's env is not assumed to."""
        return self.suite is not None or (self.env_id or "").startswith("rss_gym/")

    def make(
        self, obs_mode: str = "state", image_size: int | tuple[int, int] = 128, wrist_camera: bool = False,
        env_kwargs: Mapping[str, Any] | None = None,
    ) -> gym.Env:  # fmt: skip
        """A new env. ``obs_mode`` / ``image_size`` go to the Tabletop suites always (and
        ``wrist_camera`` when asked), to other envs only when they ask for more than the state;
        ``env_kwargs`` (a policy's, e.g. LIBERO's ``object_states``) go to every env. An env that
        does not take one says so."""
        wrist = {"wrist_camera": True} if wrist_camera else {}
        kwargs = dict(env_kwargs or {})
        try:
            if self.suite is not None:
                return gym.make(
                    get_suite(self.suite).env_id, obs_mode=obs_mode, image_size=image_size, **wrist, **kwargs
                )
            extra = {} if obs_mode == "state" else {"obs_mode": obs_mode, "image_size": image_size, **wrist}
            extra.update(kwargs)
            return gym.make(self.env_id, **extra) if self.env_id is not None else _factory(self.name)(**extra)
        except TypeError as e:
            if not kwargs:
                raise
            raise TypeError(f"env {self.name!r} made with the policy's env_kwargs {kwargs}: {e}") from e

    def reset_args(self, task: int, init_state: int, episode_seed: int) -> tuple[int, dict | None, int | None]:
        """``(seed, options, noise_seed)``: the reset that starts initial state ``init_state`` of
        ``task`` in the episode seeded ``episode_seed``, and the seed of its ``InstructionNoise``
        (None: the reset's seed draws the perturbation too)."""
        if self.suite is not None:
            return episode_seed, {"task": task, "init_state": init_state}, None
        seed = zlib.crc32(f"{self.name}/{task}/{init_state}".encode())
        if self.init_states:
            return seed, {"task": task, "init_state": init_state}, episode_seed
        return seed, ({"task": task} if self.multi_task else None), episode_seed

    def instructions(self, starts: list[tuple[int, int]]) -> list[str]:
        """The instruction the env says at each ``(task, init_state)`` start, before any
        perturbation (what a rewrite table must hold): a Tabletop task's canonical instruction,
        another env's read off a reset to that start."""
        if self.suite is not None:
            return [get_tasks(self.suite)[task].instruction for task, _ in starts]
        env = self.make()
        try:
            return [env.reset(seed=seed, options=options)[0]["instruction"] for seed, options, _ in
                    (self.reset_args(task, k, 0) for task, k in starts)]  # fmt: skip
        finally:
            env.close()


def register_env_factory(factory: EnvFactory, name: str | None = None) -> str:
    """Make ``factory`` (a callable of no arguments returning an env) evaluable in this process
    under ``name`` (default: its qualified name); returns the name."""
    if not callable(factory):
        raise TypeError(f"an env factory is a callable returning a gymnasium env, got {type(factory).__name__}")
    name = name or f"{getattr(factory, '__module__', '')}.{getattr(factory, '__qualname__', type(factory).__name__)}"
    _factories[name] = factory
    env_source.cache_clear()
    return name


def _factory(name: str) -> EnvFactory:
    if name in _factories:
        return _factories[name]
    factory = import_attr(name, "env factory")
    if not callable(factory):
        raise TypeError(f"{name} is a {type(factory).__name__}, not an env factory (a callable returning an env)")
    return factory


def _step_limit(env: gym.Env) -> int | None:
    spec = getattr(env, "spec", None)
    return getattr(spec, "max_episode_steps", None)


def _registered_ids() -> list[str]:
    return sorted(i for i in gym.registry if i.startswith("rss_gym/"))


@cache
def env_source(env: str) -> EnvSource:
    """The env ``env`` names: a Tabletop suite (``"goal"``, ``"TabletopGoal"`` or its id), a
    Gymnasium id, a factory registered with :func:`register_env_factory`, or ``module:factory``.
    The env is made once here to check that its observation carries the instruction and to read
    its tasks."""
    if not isinstance(env, str):
        raise TypeError(f"an env is named by a string (or given as a factory to evaluate()), got {type(env).__name__}")
    tabletop = {get_suite(s).env_id: s for s in suites()}
    if env in tabletop or env.lower().removeprefix("tabletop") in suites():
        name = tabletop.get(env, env.lower().removeprefix("tabletop"))
        return EnvSource(name, tuple(t.instruction for t in get_tasks(name)), suite=name)
    if env in LIBERO_SUITES:
        source = EnvSource(env, (), env_id=LIBERO_SUITES[env][0])
    elif env in _factories:
        source = EnvSource(env, ())
    elif env in gym.registry:
        source = EnvSource(env, (), env_id=env)
    elif ":" in env and "/" not in env.partition(":")[0]:
        source = EnvSource(env, ())
    else:
        raise ValueError(
            f"unknown env {env!r}; give a Tabletop suite {suites()}, a LIBERO suite {list(LIBERO_SUITES)}, a registered Gymnasium id "
            f"(rss-gym's: {_registered_ids()}) or module:factory for your own env"
        )
    probe = source.make()
    try:
        check_language_env(probe, env)
        try:
            names = tuple(probe.get_wrapper_attr("task_names"))
        except AttributeError:
            names = ("",)
        try:
            fixed = callable(probe.get_wrapper_attr("init_state_count"))
        except AttributeError:
            fixed = False
    finally:
        probe.close()
    return EnvSource(source.name, names, env_id=source.env_id, init_states=fixed)


def check_language_env(env: gym.Env, name: str) -> None:
    """Raise a one-line ``ValueError`` unless ``env``'s observation is a Dict with a Text
    ``"instruction"`` and its episodes have a step limit (an evaluation must end)."""
    space = env.observation_space
    if not isinstance(space, spaces.Dict) or not isinstance(space.spaces.get("instruction"), spaces.Text):
        got = sorted(space.spaces) if isinstance(space, spaces.Dict) else type(space).__name__
        raise ValueError(
            f"env {name!r} has no 'instruction' in its observation (it has {got}): a language env's observation is "
            "a Dict with a Text 'instruction' entry; wrap yours with rss_gym.wrappers.LanguageConditioned"
        )
    if _step_limit(env) is None and not _has_time_limit(env):
        raise ValueError(
            f"env {name!r} has no step limit, so an episode the policy never finishes would not end: register it "
            "with max_episode_steps, or wrap it in gymnasium.wrappers.TimeLimit"
        )


def _has_time_limit(env: gym.Env) -> bool:
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            return True
        env = env.env
    return False
