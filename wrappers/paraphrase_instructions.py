"""ParaphraseInstructions: an instruction drawn from a teacher's paraphrase neighbourhood per episode."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from rss_gym.language.registry import sanitize
from rss_gym.language.teachers import Teacher


class ParaphraseInstructions(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """At each reset, replaces the instruction by one of ``k`` teacher paraphrases (MCSI for online RL).

    The neighbourhood of each instruction is asked of the teacher once (with ``neighbourhood_seed``)
    and kept; each episode samples one member with the wrapper's seeded generator. ``info`` gets
    ``"instruction_original"`` and ``"paraphrase_index"``.

    >>> import gymnasium as gym, rss_gym
    >>> from rss_gym.language import GrammarTeacher
    >>> from rss_gym.wrappers import ParaphraseInstructions
    >>> env = ParaphraseInstructions(gym.make("rss_gym/TabletopGoal-v0", task=7), GrammarTeacher("train"), k=4, seed=0)
    >>> obs, info = env.reset(seed=0)
    >>> info["instruction_original"]
    'press the button'
    """

    def __init__(
        self,
        env: gym.Env,
        teacher: Teacher,
        k: int = 16,
        seed: int | None = None,
        *,
        neighbourhood_seed: int = 0,
        include_original: bool = False,
        key: str = "instruction",
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self,
            teacher=teacher,
            k=k,
            seed=seed,
            neighbourhood_seed=neighbourhood_seed,
            include_original=include_original,
            key=key,
        )
        gym.Wrapper.__init__(self, env)
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        self.teacher, self.k, self.key = teacher, k, key
        self.neighbourhood_seed, self.include_original = neighbourhood_seed, include_original
        self.text_space = env.observation_space[key]
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self._neighbourhoods: dict[str, list[str]] = {}
        self._current: tuple[str, str, int] = ("", "", 0)

    def neighbourhood(self, instruction: str, intent=None) -> list[str]:
        """The (cached) paraphrase neighbourhood of ``instruction``."""
        if instruction not in self._neighbourhoods:
            rewrites = self.teacher.paraphrases(instruction, self.k, seed=self.neighbourhood_seed, intent=intent)
            rewrites = [sanitize(r, self.text_space.characters, self.text_space.max_length) for r in rewrites]
            self._neighbourhoods[instruction] = ([instruction] if self.include_original else []) + rewrites
        return self._neighbourhoods[instruction]

    def _apply(self, obs: dict, info: dict) -> tuple[dict, dict]:
        original, text, index = self._current
        return {**obs, self.key: text}, {**info, "instruction_original": original, "paraphrase_index": index}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, self._seed] if self._seed is not None else seed)
        obs, info = self.env.reset(seed=seed, options=options)
        original = obs[self.key]
        pool = self.neighbourhood(original, info.get("intent"))
        index = int(self._rng.integers(len(pool)))
        self._current = (original, pool[index], index)
        return self._apply(obs, info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        obs, info = self._apply(obs, info)
        return obs, reward, terminated, truncated, info
