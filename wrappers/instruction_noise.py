"""InstructionNoise: apply an instruction perturbation to ``obs["instruction"]``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rss_gym.language import perturb
from rss_gym.language.registry import resolve


class InstructionNoise(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Perturbs the instruction the agent sees, once per episode or anew at every step.

    ``name`` is a perturbation of :data:`rss_gym.language.PERTURBATIONS` or a composition such
    as ``"r1+mask:p=0.2"``; ``params`` go to a single perturbation. ``per`` is ``"episode"`` or
    ``"step"`` (default: what the perturbation declares). The output stays inside the
    observation space's charset and max length. ``info`` gets ``"instruction_original"`` and
    ``"perturbation"``. The task's intent, the scene's distractors and the other tasks'
    instructions (``alternatives``, for ``swap``), when the env reports them in ``info`` at reset,
    inform the rewrites; ``rewrites`` are the tables of rewrite sources by name, for the
    ``rewrite`` perturbation (``"rewrite:source=mine,variant=r2"``; see
    :mod:`rss_gym.language.rewrite_sources`). An out-of-distribution entry (``"heldout"``) makes the env
    sample its held-out tasks.

    >>> import gymnasium as gym, rss_gym
    >>> from rss_gym.wrappers import InstructionNoise
    >>> env = InstructionNoise(gym.make("rss_gym/TabletopGoal-v0", task=0), "mask", p=0.5, seed=0)
    >>> obs, info = env.reset(seed=0)
    >>> obs["instruction"], info["instruction_original"]
    ('put <MASK> <MASK> <MASK> on the plate', 'put the red cube on the plate')
    """

    def __init__(
        self,
        env: gym.Env,
        name: str,
        seed: int | None = None,
        *,
        per: str | None = None,
        key: str = "instruction",
        rewrites: Mapping[str, Mapping[str, Mapping[str, Sequence[str]]]] | None = None,
        **params: Any,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self, name=name, seed=seed, per=per, key=key, rewrites=rewrites, **params
        )
        gym.Wrapper.__init__(self, env)
        self.steps = resolve(name, params)  # validates the name and the parameters
        self.name, self.params, self.key = name, params, key
        self.rewrites = dict(rewrites or {})
        declared = "step" if any(e.draw == "step" for e, _ in self.steps) else "episode"
        if per not in (None, "episode", "step"):
            raise ValueError(f"unknown per {per!r}; valid: 'episode', 'step'")
        self.per = per or declared
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or not isinstance(space.spaces.get(key), spaces.Text):
            raise ValueError(f"InstructionNoise needs a Dict observation with a Text {key!r} entry, got {space}")
        self.text_space: spaces.Text = space[key]
        self.task_split = next((e.task_split for e, _ in self.steps if e.task_split), None)
        if self.task_split and not getattr(env.unwrapped, "supports_task_split", False):
            raise ValueError(f"{name!r} needs an env with task splits (the Tabletop suites); got {env.unwrapped}")
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self._context: dict[str, Any] = {}
        self._original = self._perturbed = ""

    def _draw(self, original: str) -> str:
        return perturb(
            self.name,
            original,
            seed=self._rng,
            charset=self.text_space.characters,
            max_length=self.text_space.max_length,
            rewrites=self.rewrites,
            **self._context,
            **self.params,
        )

    def _apply(self, obs: dict, info: dict, new_episode: bool) -> tuple[dict, dict]:
        original = obs[self.key]
        if new_episode or self.per == "step" or original != self._original:
            self._original, self._perturbed = original, self._draw(original)
        obs = {**obs, self.key: self._perturbed}
        info = {**info, "instruction_original": original, "perturbation": self.name}
        return obs, info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, self._seed] if self._seed is not None else seed)
        if self.task_split:
            options = {"split": self.task_split, **(options or {})}
        obs, info = self.env.reset(seed=seed, options=options)
        self._context = {
            "intent": info.get("intent"),
            "distractors": tuple(info.get("distractors", ())),
            "alternatives": tuple(info.get("alternatives", ())),
        }
        return self._apply(obs, info, new_episode=True)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        obs, info = self._apply(obs, info, new_episode=False)
        return obs, reward, terminated, truncated, info
