"""CameraImage: a MuJoCo camera's picture as the ``"image"`` entry of a Dict observation.

The pixel observation modes of the language versions of existing benchmarks (Fetch), as the
Tabletop suites have them: ``"state+pixels"`` adds the image to the observation, ``"pixels"``
keeps only the image and the instruction (``keep_state=False``).
"""

from __future__ import annotations

from typing import Any

import cv2
import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from rss_gym.envs.renderers import open_renderer


class CameraImage(gym.ObservationWrapper):
    """Adds ``"image"`` (uint8, ``image_size`` x ``image_size`` x 3) rendered from ``camera`` of the
    MuJoCo model of ``core`` (the wrapped env's simulator, e.g. a gymnasium-robotics Fetch env)."""

    def __init__(
        self, env: gym.Env, core: Any, image_size: int = 128, camera: str = "external_camera_0", keep_state: bool = True
    ):
        super().__init__(env)
        names = [core.model.camera(i).name for i in range(core.model.ncam)]
        if camera not in names:
            raise ValueError(f"unknown camera {camera!r}; this model's cameras: {names}")
        self.core, self.camera, self.keep_state = core, camera, keep_state
        self.image_size = int(image_size)
        self._renderer: mujoco.Renderer | None = None
        entries = dict(env.observation_space.spaces)
        if not keep_state:
            entries = {"instruction": entries["instruction"]}
        entries["image"] = spaces.Box(0, 255, (self.image_size, self.image_size, 3), np.uint8)
        self.observation_space = spaces.Dict(entries)

    def _render(self) -> np.ndarray:
        if self._renderer is None:
            size = max(self.image_size, 64)  # render at least 64 px, then resize (as the Tabletop envs)
            self._renderer = open_renderer(self.core.model, size, size)
        self._renderer.update_scene(self.core.data, camera=self.camera)
        frame = self._renderer.render()
        if frame.shape[0] != self.image_size:
            frame = cv2.resize(frame, (self.image_size, self.image_size), interpolation=cv2.INTER_AREA)
        return frame

    def observation(self, observation: dict) -> dict:
        kept = dict(observation) if self.keep_state else {"instruction": observation["instruction"]}
        return {**kept, "image": self._render()}

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
