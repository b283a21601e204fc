"""Scripted experts for the Fetch language envs: reach, push and pick-and-place (none for slide)."""

from __future__ import annotations

import mujoco
import numpy as np

from rss_gym.envs.scripted_expert import ScriptedExpert
from rss_gym.envs.skills import CLOSE, HOLD, SETTLED, PushSkill, holds, move, reach_and_grasp

EXPERT_BASES = ("FetchReach", "FetchPush", "FetchPickAndPlace")  # FetchSlide: a throw the arm cannot repeat reliably


class FetchExpert(ScriptedExpert):
    """Closed-loop expert over the simulator state of ``fetch``, a gymnasium-robotics ``base`` env
    (one of :data:`EXPERT_BASES`); ``act(obs) -> action``, a function of the current state alone."""

    def __init__(self, fetch, base: str, noise: float = 0.0, seed: int | None = None):
        if base not in EXPERT_BASES:
            raise TypeError(f"no scripted expert for {base}; experts exist for: {list(EXPERT_BASES)}")
        self.base, self.kind = fetch.unwrapped, base
        self.pusher = PushSkill(push_height=0.0, safe_height=0.08, done_distance=0.01)
        m = self.base.model
        self._fingers = tuple(
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"robot0:{s}_gripper_finger_link") for s in "lr"
        )
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"robot0:{s}_gripper_finger_joint") for s in "lr"]
        self._finger_qpos, self._finger_dofs = m.jnt_qposadr[joints], m.jnt_dofadr[joints]
        self._object = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object0") if base != "FetchReach" else -1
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
            obj = self._site("object0")
            touching = holds(self.base.model, self.base.data, self._fingers, self._object)
            lifted = obj[2] > self.base.height_offset + 0.01
            if touching and (lifted or self._finger_speed() < SETTLED):
                action = move(grip, goal + (grip - obj), CLOSE)
            else:
                action = reach_and_grasp(grip, obj, self._finger_width(), touching)
        return self.noisy(action)

    def _finger_width(self) -> float:
        return float(self.base.data.qpos[self._finger_qpos].sum())

    def _finger_speed(self) -> float:
        return float(abs(self.base.data.qvel[self._finger_dofs].sum()))
