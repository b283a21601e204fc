"""MetaWorldMT10Lang: the ten MT10 tasks, each named by its instruction, with Meta-World's success."""

from __future__ import annotations

from functools import cache
from importlib import resources
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from gymnasium import spaces

from rss_gym.envs.metaworld.expert import MetaWorldExpert
from rss_gym.envs.task_choice import task_index
from rss_gym.instruction_space import instruction_space


@cache
def mt10_tasks() -> dict[str, list[str]]:
    return yaml.safe_load(resources.files(__package__).joinpath("tasks.yaml").read_text())


def _metaworld():
    try:
        import metaworld
    except ImportError as e:
        raise ImportError("MetaWorldMT10Lang needs Meta-World: pip install 'rss-gym[metaworld]'") from e
    return metaworld


@cache
def _mt10(seed: int):
    """Meta-World's MT10 benchmark of a seed, built once per process (it takes about 20 s: it
    makes every task's 50 variations); envs only read its classes and tasks."""
    return _metaworld().MT10(seed=seed)


class MetaWorldMT10LangEnv(gym.Env):
    """``rss_gym/MetaWorldMT10Lang-v0``: observation ``{"state": 39-d, "instruction"}``.

    ``task`` fixes one of the ten tasks (index or name such as ``"drawer-open-v3"``); by default
    each reset draws one, and one of Meta-World's 50 goal / object variations of it. As in MT10,
    the goal position is in the state; the one-hot task id MT10 methods usually add is not: the
    instruction is what says which of the ten tasks it is.
    ``info["is_success"]`` is Meta-World's success flag, and the episode ends there.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 80}

    def __init__(self, task: int | str | None = None, seed: int = 0, render_mode: str | None = None):
        self.names = list(mt10_tasks())
        self.benchmark = _mt10(int(seed))
        self.variations = {n: [t for t in self.benchmark.train_tasks if t.env_name == n] for n in self.names}
        self.fixed = None if task is None else self._index(task)
        self.render_mode = render_mode
        self._envs: dict[str, Any] = {}
        self.observation_space = spaces.Dict(
            {"state": spaces.Box(-np.inf, np.inf, (39,), np.float64), "instruction": instruction_space()}
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.task_name, self.instruction = self.names[0], mt10_tasks()[self.names[0]][0]

    def _index(self, task: int | str) -> int:
        return task_index(task, mt10_tasks(), "MT10")

    @property
    def task_names(self) -> list[str]:
        """The tasks ``reset(options={"task": i})`` chooses from: MT10's env names."""
        return self.names

    def sawyer(self, name: str | None = None):
        """The Meta-World env of a task (made on first use)."""
        name = name or self.task_name
        if name not in self._envs:
            cls = self.benchmark.train_classes[name]
            self._envs[name] = cls(render_mode=self.render_mode)
        return self._envs[name]

    def _obs(self, raw) -> dict:
        return {"state": np.asarray(raw, dtype=np.float64), "instruction": self.instruction}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        i = self._index(options["task"]) if options.get("task") is not None else self.fixed
        if i is None:
            i = int(self.np_random.integers(len(self.names)))
        self.task_name = self.names[i]
        variations = self.variations[self.task_name]
        env = self.sawyer()
        env.set_task(variations[int(self.np_random.integers(len(variations)))])
        phrasings = mt10_tasks()[self.task_name]
        self.instruction = phrasings[int(self.np_random.integers(len(phrasings)))]
        raw, info = env.reset(seed=int(self.np_random.integers(2**31)))
        self._steps = 0
        return self._obs(raw), {**info, "is_success": False, "task_id": f"mt10/{self.task_name}", "task_index": i}

    def step(self, action):
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (4,):
            raise ValueError(f"action must have shape (4,), got shape {action.shape}")
        raw, reward, terminated, truncated, info = self.sawyer().step(np.clip(action, -1, 1))
        success = bool(info.get("success", 0.0))
        info = {
            **info,
            "is_success": success,
            "task_id": f"mt10/{self.task_name}",
            "task_index": self.names.index(self.task_name),
        }
        return self._obs(raw), float(reward), bool(terminated or success), bool(truncated), info

    def render(self):
        return self.sawyer().render()

    def close(self):
        for env in self._envs.values():
            env.close()

    def make_expert(self, noise: float = 0.0, seed: int | None = None) -> MetaWorldExpert:
        """Meta-World's scripted policy for the current task (what ``rss_gym.expert(env)`` returns)."""
        return MetaWorldExpert(self, noise=noise, seed=seed)
