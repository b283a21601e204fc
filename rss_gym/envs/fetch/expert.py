"""Scripted experts for the Fetch language envs: reach, push and pick-and-place (none for slide)."""

from __future__ import annotations

import mujoco
import numpy as np

from rss_gym.envs.scripted_expert import ScriptedExpert
from rss_gym.envs.skills import CLOSE, HOLD, Fingers, PushSkill, move, reach_and_grasp

EXPERT_BASES = ("FetchReach", "FetchPush", "FetchPickAndPlace")  # FetchSlide: a throw the arm cannot repeat reliably


class FetchExpert(ScriptedExpert):
    """Closed-loop expert over the simulator state of ``fetch``, a gymnasium-robotics ``base`` env
    (one of :data:`EXPERT_BASES`); ``act(obs) -> action``, a function of the current state alone."""

    def __init__(self, fetch, base: str, noise: float = 0.0, seed: int | None = None):
        if base not in EXPERT_BASES:
            raise TypeError(f"no scripted expert for {base}; experts exist for: {list(EXPERT_BASES)}")
        self.base, self.kind = fetch.unwrapped, base
        self.pusher = PushSkill(push_height=0.0, safe_height=0.08, done_distance=0.01)
        self.fingers = Fingers(self.base.model)
        self._object = mujoco.mj_name2id(self.base.model, mujoco.mjtObj.mjOBJ_BODY, "object0")
        super().__init__(noise, seed)

    def _site(self, name: str) -> np.ndarray:
        b = self.base
        return b._utils.get_site_xpos(b.model, b.data, name).copy()

    def act(self, obs=None) -> np.ndarray:
        grip, goal = self._site("robot0:grip"), self.base.goal.copy()
        if self.kind == "FetchReach":
            action = move(grip, goal, HOLD)
        elif self.kind == "FetchPush":
            action = self.pusher.act(grip, self._site("object0"), goal[:2])
        else:
            obj, data = self._site("object0"), self.base.data
            if self.fingers.carrying(data, self._object, lifted=obj[2] > self.base.height_offset + 0.01):
                action = move(grip, goal + (grip - obj), CLOSE)
            else:
                action = reach_and_grasp(grip, obj, self.fingers.width(data), self.fingers.touch(data, self._object))
        return self.noisy(action)
