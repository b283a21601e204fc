"""LanguageConditioned: give any Gymnasium env an instruction observation and a success signal."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rss_gym.instruction_space import instruction_space, sanitize_instruction

InstructionSource = str | Sequence[str] | Callable[[gym.Env, np.random.Generator], str]


class LanguageConditioned(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Adds ``"instruction"`` (the Tabletop suites' Text space) to an env's observation.

    A Box observation becomes ``{state_key: box, "instruction": text}``; a Dict observation
    keeps its entries (but ``drop_keys``) and gains ``"instruction"``. ``instruction`` is a
    fixed string, a list to draw from at each reset, or a callable ``(env, rng) -> str``
    evaluated at reset (e.g. from the sampled goal). ``info["is_success"]`` comes from
    ``success_fn(env, obs, info)`` when given, else from the env's own ``info["is_success"]``;
    with ``terminate_on_success`` the episode ends there. It composes with InstructionNoise
    and ResidualSteering like the Tabletop envs.

    >>> import gymnasium as gym
    >>> env = LanguageConditioned(gym.make("CartPole-v1"), instruction="keep the pole upright")
    >>> obs, info = env.reset(seed=0)
    >>> sorted(obs), obs["instruction"]
    (['instruction', 'state'], 'keep the pole upright')
    """

    def __init__(
        self,
        env: gym.Env,
        instruction: InstructionSource,
        success_fn: Callable[[gym.Env, Any, dict], bool] | None = None,
        *,
        state_key: str = "state",
        drop_keys: Sequence[str] = (),
        terminate_on_success: bool = False,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self,
            instruction=instruction,
            success_fn=success_fn,
            state_key=state_key,
            drop_keys=drop_keys,
            terminate_on_success=terminate_on_success,
        )
        gym.Wrapper.__init__(self, env)
        if isinstance(instruction, str) or callable(instruction):
            pass
        elif isinstance(instruction, Sequence) and instruction and all(isinstance(s, str) for s in instruction):
            instruction = list(instruction)
        else:
            raise TypeError(f"instruction must be a str, a non-empty list of str or a callable, got {instruction!r}")
        self.instruction_source, self.success_fn = instruction, success_fn
        self.state_key, self.drop_keys, self.terminate_on_success = state_key, tuple(drop_keys), terminate_on_success
        text = instruction_space()
        space = env.observation_space
        if isinstance(space, spaces.Dict):
            unknown = set(drop_keys) - set(space.spaces)
            if unknown:
                raise ValueError(
                    f"drop_keys {sorted(unknown)} are not in the observation; it has {sorted(space.spaces)}"
                )
            entries = {k: v for k, v in space.spaces.items() if k not in self.drop_keys}
        else:
            entries = {state_key: space}
        self.observation_space = spaces.Dict({**entries, "instruction": text})
        self.instruction = ""
        self._rng = np.random.default_rng()

    @property
    def task_description(self) -> str:
        """The current episode's instruction, as a string (what LeRobot's env tooling reads)."""
        return self.instruction

    def _draw(self) -> str:
        src = self.instruction_source
        if isinstance(src, str):
            text = src
        elif callable(src):
            text = src(self.env, self._rng)
        else:
            text = src[int(self._rng.integers(len(src)))]
        return sanitize_instruction(text, self.observation_space["instruction"])

    def _obs(self, obs: Any) -> dict:
        if isinstance(obs, dict):
            out = {k: v for k, v in obs.items() if k not in self.drop_keys}
        else:
            out = {self.state_key: obs}
        out["instruction"] = self.instruction
        return out

    def _success(self, obs: Any, info: dict) -> bool:
        if self.success_fn is not None:
            return bool(self.success_fn(self.env, obs, info))
        return bool(info.get("is_success", False))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self.instruction = self._draw()
        return self._obs(obs), {**info, "is_success": self._success(obs, info)}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        success = self._success(obs, info)
        if self.terminate_on_success and success:
            terminated = True
        return self._obs(obs), reward, terminated, truncated, {**info, "is_success": success}
