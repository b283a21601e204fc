"""Scripted experts for the Fetch language envs: reach, push and pick-and-place (none for slide)."""

from __future__ import annotations

import numpy as np

from rss_gym.envs.scripted_expert import ScriptedExpert
from rss_gym.envs.skills import CLOSE, HOLD, OPEN, PushSkill, move

EXPERT_BASES = ("FetchReach", "FetchPush", "FetchPickAndPlace")  # FetchSlide: a throw the arm cannot repeat reliably


class FetchExpert(ScriptedExpert):
    """Closed-loop expert over the simulator state of ``fetch``, a gymnasium-robotics ``base`` env
    (one of :data:`EXPERT_BASES`); ``act(obs) -> action``."""

    def __init__(self, fetch, base: str, noise: float = 0.0, seed: int | None = None):
        if base not in EXPERT_BASES:
            raise TypeError(f"no scripted expert for {base}; experts exist for: {list(EXPERT_BASES)}")
        self.base, self.kind = fetch.unwrapped, base
        super().__init__(noise, seed)

    def restart(self) -> None:
        self.phase, self.count = "approach", 0
        self.pusher = PushSkill(push_height=0.0, safe_height=0.08, done_distance=0.01)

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
            action = self._pick_place(grip, self._site("object0"), goal)
        return self.noisy(action)

    def _pick_place(self, grip, obj, goal) -> np.ndarray:
        if self.phase == "approach":
            target = obj + [0.0, 0.0, 0.08]
            if np.linalg.norm((target - grip)[:2]) < 0.008 and abs(target[2] - grip[2]) < 0.02:
                self.phase = "descend"
            return move(grip, target, OPEN)
        if self.phase == "descend":
            if np.linalg.norm((obj - grip)[:2]) > 0.02:
                self.phase = "approach"
            elif abs(obj[2] - grip[2]) < 0.006:
                self.phase, self.count = "grasp", 0
            return move(grip, obj, OPEN)
        if self.phase == "grasp":
            self.count += 1
            if self.count >= 4:
                self.phase = "carry"
            return move(grip, obj, CLOSE)
        if np.linalg.norm(obj - grip) > 0.04:
            self.phase = "approach"
            return move(grip, grip + [0.0, 0.0, 0.05], OPEN)
        return move(grip, goal + (grip - obj), CLOSE)
