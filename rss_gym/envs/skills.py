"""Motion primitives shared by the scripted experts of the env families (Tabletop, Fetch)."""

from __future__ import annotations

import numpy as np

OPEN, CLOSE, HOLD = 1.0, -1.0, 0.0
MAX_DELTA = 0.05  # metres of end-effector motion per unit of action (Fetch's mocap control)


def move(grip: np.ndarray, target: np.ndarray, gripper: float, gain: float = 1.0) -> np.ndarray:
    """The action moving the hand from ``grip`` toward ``target`` (saturating), with a gripper command."""
    delta = np.clip((target - grip) / MAX_DELTA * gain, -1.0, 1.0)
    return np.array([*delta, gripper])


class PushSkill:
    """Push an object along the table to a goal with the closed gripper, re-aligning as needed.

    Heights are relative to the object's centre: the hand pushes at ``push_height`` and moves
    over the scene at ``safe_height``.
    """

    STANDOFF = 0.05

    def __init__(self, push_height: float, safe_height: float, done_distance: float = 0.012):
        self.push_height, self.safe_height, self.done_distance = push_height, safe_height, done_distance
        self.phase = "up"

    def act(self, grip: np.ndarray, obj: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
        push_z, safe_z = obj[2] + self.push_height, obj[2] + self.safe_height
        to_goal = goal_xy - obj[:2]
        dist = np.linalg.norm(to_goal)
        if dist < self.done_distance:
            return move(grip, np.array([grip[0], grip[1], safe_z]), CLOSE)
        u = to_goal / dist
        behind = np.array([*(obj[:2] - u * self.STANDOFF), push_z])
        if self.phase == "up":
            if grip[2] > safe_z - 0.015:
                self.phase = "over"
            return move(grip, np.array([grip[0], grip[1], safe_z]), CLOSE)
        if self.phase == "over":
            target = np.array([behind[0], behind[1], safe_z])
            if np.linalg.norm((target - grip)[:2]) < 0.008:
                self.phase = "down"
            return move(grip, target, CLOSE)
        if self.phase == "down":
            if np.linalg.norm((behind - grip)[:2]) > 0.02:
                self.phase = "up"
            elif abs(grip[2] - push_z) < 0.008:
                self.phase = "push"
            return move(grip, behind, CLOSE)
        # push: stay on the line through the object towards the goal, behind the object
        rel = grip[:2] - obj[:2]
        if abs(rel[0] * u[1] - rel[1] * u[0]) > 0.015 or -(rel @ u) < 0.02:
            self.phase = "up"
            return move(grip, np.array([grip[0], grip[1], safe_z]), CLOSE)
        target = np.array([*(obj[:2] - u * (self.STANDOFF - 0.025) + u * min(dist, 0.03)), push_z])
        return move(grip, target, CLOSE, gain=0.7)
