"""FrankaKitchenLang: one FrankaKitchen subtask per episode, named only by the instruction."""

from __future__ import annotations

import warnings
from functools import cache
from importlib import resources
from typing import Any

import gymnasium as gym
import yaml

from rss_gym.envs.composed import ComposedEnv
from rss_gym.envs.task_choice import task_index
from rss_gym.wrappers.language_conditioned import LanguageConditioned


@cache
def kitchen_tasks() -> dict[str, list[str]]:
    return yaml.safe_load(resources.files(__package__).joinpath("tasks.yaml").read_text())


class KitchenSubtask(gym.Wrapper):
    """Picks a subtask per reset (``task``: index or name; by default sampled); success is that subtask done."""

    def __init__(self, env: gym.Env, task: int | str | None = None):
        super().__init__(env)
        self.names = list(kitchen_tasks())
        self.fixed = None if task is None else self._index(task)
        self.subtask = self.names[0]
        self.instruction = kitchen_tasks()[self.subtask][0]

    def _index(self, task: int | str) -> int:
        return task_index(task, kitchen_tasks(), "FrankaKitchen")

    @property
    def task_names(self) -> list[str]:
        """The tasks ``reset(options={"task": i})`` chooses from: the subtasks' names."""
        return self.names

    def _info(self, info: dict) -> dict:
        done = self.subtask in info.get("episode_task_completions", [])
        return {
            **info,
            "is_success": done,
            "task_id": f"kitchen/{self.subtask}",
            "task_index": self.names.index(self.subtask),
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        task = options.pop("task", None)
        obs, info = self.env.reset(seed=seed, options=options or None)
        rng = self.env.unwrapped.np_random
        i = self._index(task) if task is not None else self.fixed
        if i is None:
            i = int(rng.integers(len(self.names)))
        self.subtask = self.names[i]
        phrasings = kitchen_tasks()[self.subtask]
        self.instruction = phrasings[int(rng.integers(len(phrasings)))]
        return obs, self._info(info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._info(info)


class KitchenLangEnv(ComposedEnv):
    """``rss_gym/FrankaKitchenLang-v0``: observation ``{"observation", "instruction"}``; success is the
    named subtask done (the others are distractors in the same scene). ``task``: index or name."""

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 12}  # FrankaKitchen-v1's

    def __init__(self, task: int | str | None = None, **kwargs):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import gymnasium_robotics

            gym.register_envs(gymnasium_robotics)
        kitchen = gym.make("FrankaKitchen-v1", terminate_on_tasks_completed=False, **kwargs).unwrapped
        chain = LanguageConditioned(
            KitchenSubtask(kitchen, task),
            instruction=lambda e, rng: e.get_wrapper_attr("instruction"),
            drop_keys=("achieved_goal", "desired_goal"),
            terminate_on_success=True,
        )
        super().__init__(chain, kitchen)
