"""Scripted experts for the Tabletop suites: closed-loop skills over privileged simulator state."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rss_gym.envs.scripted_expert import ScriptedExpert
from rss_gym.envs.skills import CLOSE, HOLD, OPEN, PushSkill, move
from rss_gym.envs.tabletop import conditions
from rss_gym.envs.tabletop.scene import TABLE_TOP, object_spec

if TYPE_CHECKING:
    from rss_gym.envs.tabletop.env import TabletopEnv

LIFT_Z = TABLE_TOP + 0.2
SAFE_Z = TABLE_TOP + 0.09


class _PickPlace:
    """Grasp ``obj`` from above, carry it at lift height, lower it onto ``dest`` and let go."""

    def __init__(self, env: TabletopEnv, obj: str, dest: str):
        self.env, self.obj, self.dest = env, obj, dest
        self.phase, self.count = "approach", 0
        spec, dspec = object_spec(obj), object_spec(dest)
        self.release_above = spec.rest_height + (dspec.top_height if dspec.graspable else 0.006) + 0.012
        if dspec.kind == "plate":
            self.release_above = spec.rest_height + dspec.top_height + 0.012

    def act(self) -> np.ndarray:
        e = self.env
        grip, obj, dest = e.grip_pos(), e.pos(self.obj), e.pos(self.dest)
        if self.phase == "approach":
            # The hand opens only once it is close: far away its state says nothing of the task,
            # and a task-independent gripper command there keeps demonstrations unambiguous.
            target = obj + [0.0, 0.0, 0.08]
            near = np.linalg.norm((target - grip)[:2])
            if near < 0.008 and abs(target[2] - grip[2]) < 0.02 and e.finger_width() > 0.08:
                self.phase = "descend"
            return move(grip, target, OPEN if near < 0.05 else HOLD)
        if self.phase == "descend":
            if np.linalg.norm((obj - grip)[:2]) > 0.02:
                self.phase = "approach"
            elif abs(obj[2] - grip[2]) < 0.008:
                self.phase, self.count = "grasp", 0
            return move(grip, obj, OPEN)
        if self.phase == "grasp":
            self.count += 1
            if self.count >= 4:
                self.phase = "lift"
            return move(grip, obj, CLOSE)
        if np.linalg.norm(obj - grip) > 0.04 and self.phase in ("lift", "carry", "lower"):
            self.phase = "approach"  # dropped it: start over
            return move(grip, grip + [0.0, 0.0, 0.05], OPEN)
        if self.phase == "lift":
            target = np.array([grip[0], grip[1], LIFT_Z])
            if grip[2] > LIFT_Z - 0.02:
                self.phase = "carry"
            return move(grip, target, CLOSE)
        held = grip - obj  # where the object sits in the hand; aim the object, not the hand
        if self.phase == "carry":
            target = np.array([dest[0] + held[0], dest[1] + held[1], LIFT_Z])
            if np.linalg.norm((target - grip)[:2]) < 0.006:
                self.phase, self.count = "lower", 0
            return move(grip, target, CLOSE)
        if self.phase == "lower":
            # Aim a little below the release height, so that the switch to letting go comes in one
            # decisive step rather than at the end of a slow approach (clearer for cloning).
            self.count += 1
            goal_z = dest[2] + self.release_above
            target = np.array([dest[0] + held[0], dest[1] + held[1], goal_z - 0.012 + held[2]])
            if obj[2] - goal_z < 0.006 or self.count > 25:
                self.phase, self.count = "release", 0
            return move(grip, target, CLOSE)
        if self.phase == "release":
            self.count += 1
            if self.count >= 3:
                self.phase = "retreat"
            return move(grip, grip, OPEN)
        return move(grip, np.array([grip[0], grip[1], LIFT_Z]), OPEN)  # retreat


class _Press:
    """Press a button from above with the closed gripper."""

    def __init__(self, env: TabletopEnv, button: str):
        self.env, self.button, self.phase = env, button, "approach"

    def act(self) -> np.ndarray:
        e = self.env
        grip, cap = e.grip_pos(), e.pos(self.button)
        if e.button_on(self.button):
            return move(grip, np.array([grip[0], grip[1], LIFT_Z]), CLOSE)
        if self.phase == "approach":
            target = cap + [0.0, 0.0, 0.08]
            if np.linalg.norm((target - grip)[:2]) < 0.008 and abs(target[2] - grip[2]) < 0.02:
                self.phase = "press"
            return move(grip, target, CLOSE)
        return move(grip, cap + [0.0, 0.0, -0.03], CLOSE, gain=0.6)


class _Push:
    """Push ``obj`` along the table into ``zone`` (the shared push skill, at the Tabletop heights)."""

    def __init__(self, env: TabletopEnv, obj: str, zone: str):
        self.env, self.obj, self.zone = env, obj, zone
        rest = object_spec(obj).rest_height
        self.skill = PushSkill(push_height=0.02 - rest, safe_height=SAFE_Z - TABLE_TOP - rest)

    def act(self) -> np.ndarray:
        e = self.env
        return self.skill.act(e.grip_pos(), e.pos(self.obj), e.zone_xy(self.zone))


class TabletopExpert(ScriptedExpert):
    """A scripted expert for a Tabletop env: ``reset()``, then ``act(obs) -> action`` each step.

    It reads the simulator state of the env it was made for (as LIBERO's and Meta-World's
    scripted policies do), works through the task's steps in order, and adds Gaussian action
    noise of scale ``noise`` to the motion for diverse demonstrations.
    """

    def __init__(self, env: TabletopEnv, noise: float = 0.0, seed: int | None = None):
        self.env = env
        super().__init__(noise, seed)

    def restart(self) -> None:
        self._step_index, self._skill, self._retreating = -1, None, False

    def _make_skill(self, verb: str, b):
        if verb in ("put", "pick_place", "stack"):
            return _PickPlace(self.env, b.object, b.destination)
        if verb == "push":
            return _Push(self.env, b.object, b.destination)
        if verb == "press":
            return _Press(self.env, b.object)
        raise ValueError(f"no expert skill for verb {verb!r}")

    def act(self, obs=None) -> np.ndarray:
        steps = self.env.bound_steps()
        todo = [i for i, (s, b) in enumerate(steps) if not conditions.step_done(self.env, s.verb, b)]
        if not todo:
            self.clean_action = np.array([0.0, 0.0, 0.0, OPEN], dtype=np.float32)
            return self.clean_action.copy()
        i = todo[0]
        if i != self._step_index:
            # Between steps, first lift the hand (as it is: opening it could knock things) clear of what the last step left behind.
            self._retreating = self._step_index >= 0
            self._step_index, self._skill = i, self._make_skill(steps[i][0].verb, steps[i][1])
        grip = self.env.grip_pos()
        if self._retreating and grip[2] < LIFT_Z - 0.02:
            action = move(grip, np.array([grip[0], grip[1], LIFT_Z]), HOLD)
        else:
            self._retreating = False
            action = self._skill.act()
        return self.noisy(action)
