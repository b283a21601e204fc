"""gymnasium-robotics Fetch envs whose goal is a named region, given only by the instruction."""

from __future__ import annotations

import warnings
from functools import cache
from importlib import resources
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from rss_gym.envs.camera_image import CameraImage
from rss_gym.envs.composed import ComposedEnv
from rss_gym.envs.fetch.expert import FetchExpert
from rss_gym.envs.task_choice import task_index
from rss_gym.wrappers.language_conditioned import LanguageConditioned

BASES = ("FetchReach", "FetchPush", "FetchPickAndPlace", "FetchSlide")
OBS_MODES = ("state", "pixels", "state+pixels")


@cache
def fetch_table() -> dict:
    return yaml.safe_load(resources.files(__package__).joinpath("regions.yaml").read_text())


def regions(base: str) -> dict[str, list[float]]:
    t = fetch_table()
    return t[t["envs"][base]["regions"]]


class RegionGoal(gym.Wrapper):
    """Sets a Fetch env's goal, at each reset, to a point of a named region (``task``: its index or name)."""

    def __init__(self, env: gym.Env, base: str, task: int | str | None = None):
        super().__init__(env)
        self.base = base
        self.region_names = list(regions(base))
        self.fixed = None if task is None else self._index(task)
        self.region = self.region_names[0]

    def _index(self, task: int | str) -> int:
        return task_index(task, {n: [self.instruction_for(n)] for n in self.region_names}, self.base)

    @property
    def task_names(self) -> list[str]:
        """The tasks ``reset(options={"task": i})`` chooses from: the regions' names."""
        return self.region_names

    def instruction_for(self, region: str) -> str:
        return fetch_table()["envs"][self.base]["template"].format(region=region)

    @property
    def instruction(self) -> str:
        return self.instruction_for(self.region)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        task = options.pop("task", None)
        obs, info = self.env.reset(seed=seed, options=options or None)
        base = self.env.unwrapped
        rng = base.np_random
        i = self._index(task) if task is not None else self.fixed
        if i is None:
            i = int(rng.integers(len(self.region_names)))
        self.region = self.region_names[i]
        dx, dy = regions(self.base)[self.region]
        jitter = fetch_table()["jitter"]
        start = base.initial_gripper_xpos[:3]
        z_offset = fetch_table()["envs"][self.base]["z"]
        z = (start[2] if self.base == "FetchReach" else base.height_offset) + z_offset
        goal = np.array([start[0] + dx, start[1] + dy, z]) + np.r_[rng.uniform(-jitter, jitter, 2), 0.0]
        base.goal = goal
        obs = base._get_obs()
        info = {**info, "task_index": i, "task_id": f"{self.base}/{self.region}", "region": self.region}
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        i = self.region_names.index(self.region)
        return obs, reward, terminated, truncated, {**info, "task_index": i, "task_id": f"{self.base}/{self.region}"}


class FetchLangEnv(ComposedEnv):
    """``rss_gym/<base>Lang-v0``: the goal is a named region of the table, said only in the instruction.

    The observation is ``{"observation", "achieved_goal", "instruction"}`` (plus ``"desired_goal"``
    with ``keep_goal=True``); ``obs_mode="state+pixels"`` adds ``"image"`` from ``camera`` (one of
    the Fetch model's: ``external_camera_0`` by default, ``gripper_camera_rgb``, ``head_camera_rgb``),
    and ``"pixels"`` keeps only the image and the instruction; ``info["is_success"]`` is the Fetch env's own success, and the
    episode ends there. ``task`` fixes the region (index or name); by default each reset draws one.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}  # gymnasium-robotics Fetch's

    def __init__(
        self,
        base: str,
        task: int | str | None = None,
        keep_goal: bool = False,
        obs_mode: str = "state",
        image_size: int = 128,
        camera: str = "external_camera_0",
        **kwargs,
    ):
        if base not in BASES:
            raise ValueError(f"unknown Fetch env {base!r}; valid: {list(BASES)}")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {obs_mode!r}; valid obs modes: {list(OBS_MODES)}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import gymnasium_robotics

            gym.register_envs(gymnasium_robotics)
        fetch = gym.make(f"{base}-v4", **kwargs).unwrapped
        chain = LanguageConditioned(
            RegionGoal(fetch, base, task),
            instruction=lambda e, rng: e.get_wrapper_attr("instruction"),
            drop_keys=() if keep_goal else ("desired_goal",),
            terminate_on_success=True,
        )
        if "pixels" in obs_mode:
            chain = CameraImage(chain, fetch, image_size, camera, keep_state=obs_mode == "state+pixels")
        super().__init__(chain, fetch)
        self.base = base

    def make_expert(self, noise: float = 0.0, seed: int | None = None) -> FetchExpert:
        """This env's scripted expert (what ``rss_gym.expert(env)`` returns); FetchSlide has none."""
        return FetchExpert(self.core, self.base, noise=noise, seed=seed)
