"""Scripted experts for the Fetch language envs: reach, push and pick-and-place (none for slide)."""

from __future__ import annotations

import numpy as np

OPEN, CLOSE, HOLD = 1.0, -1.0, 0.0
MAX_DELTA = 0.05


def _move(grip, target, gripper, gain=1.0) -> np.ndarray:
    return np.array([*np.clip((target - grip) / MAX_DELTA * gain, -1, 1), gripper])


class FetchExpert:
    """Closed-loop expert over the Fetch env's simulator state; ``act(obs) -> action``."""

    def __init__(self, fetch, noise: float = 0.0, seed: int | None = None):
        self.noise = float(noise)
        self.base = fetch.unwrapped
        self.kind = type(self.base).__name__
        if "Slide" in self.kind:
            raise TypeError("no scripted expert for FetchSlide (a throw the arm cannot repeat reliably)")
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.phase, self.count = "approach", 0

    def _site(self, name: str) -> np.ndarray:
        b = self.base
        return b._utils.get_site_xpos(b.model, b.data, name).copy()

    def act(self, obs=None) -> np.ndarray:
        grip, goal = self._site("robot0:grip"), self.base.goal.copy()
        if "Reach" in self.kind:
            action = _move(grip, goal, HOLD)
        elif "Push" in self.kind:
            action = self._push(grip, self._site("object0"), goal)
        else:
            action = self._pick_place(grip, self._site("object0"), goal)
        self.clean_action = np.clip(action, -1.0, 1.0).astype(np.float32)
        if self.noise > 0:
            action[:3] += self.rng.normal(0.0, self.noise, 3)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def _push(self, grip, obj, goal) -> np.ndarray:
        to_goal = goal[:2] - obj[:2]
        dist = np.linalg.norm(to_goal)
        if dist < 0.01:
            return _move(grip, grip, CLOSE)
        u = to_goal / dist
        push_z, safe_z = obj[2], obj[2] + 0.08
        behind = np.array([*(obj[:2] - u * 0.05), push_z])
        if self.phase in ("approach", "up"):
            self.phase = "over" if grip[2] > safe_z - 0.015 else "up"
            return _move(grip, np.array([grip[0], grip[1], safe_z]), CLOSE)
        if self.phase == "over":
            target = np.array([behind[0], behind[1], safe_z])
            if np.linalg.norm((target - grip)[:2]) < 0.008:
                self.phase = "down"
            return _move(grip, target, CLOSE)
        if self.phase == "down":
            if np.linalg.norm((behind - grip)[:2]) > 0.02:
                self.phase = "up"
            elif abs(grip[2] - push_z) < 0.008:
                self.phase = "push"
            return _move(grip, behind, CLOSE)
        rel = grip[:2] - obj[:2]
        if abs(rel[0] * u[1] - rel[1] * u[0]) > 0.015 or -(rel @ u) < 0.02:
            self.phase = "up"
            return _move(grip, np.array([grip[0], grip[1], safe_z]), CLOSE)
        target = np.array([*(obj[:2] - u * 0.025 + u * min(dist, 0.03)), push_z])
        return _move(grip, target, CLOSE, gain=0.7)

    def _pick_place(self, grip, obj, goal) -> np.ndarray:
        if self.phase == "approach":
            target = obj + [0.0, 0.0, 0.08]
            if np.linalg.norm((target - grip)[:2]) < 0.008 and abs(target[2] - grip[2]) < 0.02:
                self.phase = "descend"
            return _move(grip, target, OPEN)
        if self.phase == "descend":
            if np.linalg.norm((obj - grip)[:2]) > 0.02:
                self.phase = "approach"
            elif abs(obj[2] - grip[2]) < 0.006:
                self.phase, self.count = "grasp", 0
            return _move(grip, obj, OPEN)
        if self.phase == "grasp":
            self.count += 1
            if self.count >= 4:
                self.phase = "carry"
            return _move(grip, obj, CLOSE)
        if np.linalg.norm(obj - grip) > 0.04:
            self.phase = "approach"
            return _move(grip, grip + [0.0, 0.0, 0.05], OPEN)
        return _move(grip, goal + (grip - obj), CLOSE)
