"""Scripted experts for the Tabletop suites: closed-loop skills over privileged simulator state.

Each skill's action is a function of the current simulator state alone (see
:mod:`rss_gym.envs.skills`): which step of the task is next comes from the task's conditions, and
the phase of the step from where the hand, the gripper and the objects are. The expert can
therefore label any state, including those a learning policy reaches (DAgger).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rss_gym.envs.scripted_expert import ScriptedExpert
from rss_gym.envs.skills import CLOSE, HOVER, OPEN, PushSkill, move, reach_and_grasp, travel
from rss_gym.envs.tabletop import conditions
from rss_gym.envs.tabletop.scene import TABLE_TOP, object_spec

if TYPE_CHECKING:
    from rss_gym.envs.tabletop.env import TabletopEnv

LIFT_Z = TABLE_TOP + 0.2
SAFE_Z = TABLE_TOP + 0.09
CARRY_TOLERANCE = 0.01  # the least xy distance (m) from above the destination within which the hand lowers
FUNNEL = 0.3  # how much farther off (m per m of height above the release) the hand may be and still lower
# The expert counts a push as done only once the object is this close (m) to the zone's centre,
# half the zone's radius: a push that stopped where the zone begins would leave the
# demonstrations' states just inside and just outside it alike, "go on" beside "push more", and
# a policy imitating them stops on the boundary, in or out.
PUSH_SETTLED = conditions.ZONE_RADIUS / 2


class _PickPlace:
    """Grasp ``obj`` from above, carry it at lift height, lower it onto ``dest`` and let go."""

    def __init__(self, env: TabletopEnv, obj: str, dest: str):
        self.env, self.obj, self.dest = env, obj, dest
        spec, dspec = object_spec(obj), object_spec(dest)
        self.release_above = spec.rest_height + (dspec.top_height if dspec.graspable else 0.006) + 0.012
        if dspec.kind == "plate":
            self.release_above = spec.rest_height + dspec.top_height + 0.012
        # The funnel's narrow end: within half of what counts as placed, the hand goes on down.
        self.tolerance = max(CARRY_TOLERANCE, 0.5 * conditions.placement_tolerance(dest))

    def act(self) -> np.ndarray:
        e = self.env
        grip, obj, dest = e.grip_pos(), e.pos(self.obj), e.pos(self.dest)
        goal_z = dest[2] + self.release_above
        # In the hand: the fingers touch it and have closed (or it is off its resting place already).
        if e.carrying(self.obj):
            held = grip - obj  # where the object sits in the hand; aim the object, not the hand
            target_xy = dest[:2] + held[:2]
            lower_z = goal_z - 0.012 + held[2]
            off = np.linalg.norm(target_xy - grip[:2])
            # Over the destination within a funnel that widens with height: go down, correcting
            # sideways on the way. So a hand that comes down a little off (a learner's, say) is told
            # to correct where it is, not to go back up to lift height and start the descent again.
            allowed = self.tolerance + FUNNEL * max(grip[2] - lower_z, 0.0)
            if off > allowed:  # lift, then carry over the destination at lift height
                if grip[2] < LIFT_Z - 0.02 and off > 2 * allowed:
                    return move(grip, np.array([grip[0], grip[1], LIFT_Z]), CLOSE)
                return move(grip, np.array([*target_xy, LIFT_Z]), CLOSE)
            # Lower to a little below the release height, so that letting go comes in one decisive
            # step rather than at the end of a slow approach (clearer for cloning); let go there, or
            # where the object stops going down (it rests on something).
            stalled = e.grip_displacement()[2] > -0.001 and obj[2] - goal_z < 0.03
            if obj[2] - goal_z < 0.006 or stalled:
                return move(grip, grip, OPEN)
            return move(grip, np.array([*target_xy, lower_z]), CLOSE)
        # Not in the hand. Set down at the destination with the hand still closed round it: open.
        at_dest = np.linalg.norm(obj[:2] - dest[:2]) < 0.03 and obj[2] - goal_z < 0.006
        if at_dest and not conditions.is_released(e, self.obj):
            return move(grip, grip, OPEN)
        stalled = e.grip_displacement()[2] > -0.001
        return reach_and_grasp(grip, obj, e.finger_width(), e.holds(self.obj), e.clearance(), stalled)


class _Press:
    """Press a button from above with the closed gripper."""

    def __init__(self, env: TabletopEnv, button: str):
        self.env, self.button = env, button

    def act(self) -> np.ndarray:
        e = self.env
        grip, cap = e.grip_pos(), e.pos(self.button)
        if e.button_on(self.button):
            return move(grip, np.array([grip[0], grip[1], LIFT_Z]), CLOSE)
        xy = np.linalg.norm((cap - grip)[:2])
        hover = cap + [0.0, 0.0, HOVER]
        if (xy < 0.008 and abs(hover[2] - grip[2]) < 0.02) or (xy < 0.02 and grip[2] < hover[2] - 0.02):
            return move(grip, cap + [0.0, 0.0, -0.03], CLOSE, gain=0.6)
        return travel(grip, hover, CLOSE, e.clearance())


class _Push:
    """Push ``obj`` along the table into ``zone`` (the shared push skill, at the Tabletop heights)."""

    def __init__(self, env: TabletopEnv, obj: str, zone: str):
        self.env, self.obj, self.zone = env, obj, zone
        rest = object_spec(obj).rest_height
        self.skill = PushSkill(push_height=0.02 - rest, safe_height=SAFE_Z - TABLE_TOP - rest)

    def act(self) -> np.ndarray:
        e = self.env
        return self.skill.act(e.grip_pos(), e.pos(self.obj), e.zone_xy(self.zone), e.clearance())


class TabletopExpert(ScriptedExpert):
    """A scripted expert for a Tabletop env: ``act(obs) -> action`` each step.

    It reads the simulator state of the env it was made for (as LIBERO's and Meta-World's
    scripted policies do) and keeps no memory of its own: the next step of the task is the first
    whose condition does not hold (a push's, not until the object is well inside its zone), and
    the skill's phase is read from the state, so any state
    (a restored one, or one a learner reached) gets the same action. ``noise`` adds Gaussian
    action noise of that scale to the motion, for diverse demonstrations.
    """

    def __init__(self, env: TabletopEnv, noise: float = 0.0, seed: int | None = None):
        self.env = env
        super().__init__(noise, seed)

    def _skill(self, verb: str, b):
        if verb in ("put", "pick_place", "stack"):
            return _PickPlace(self.env, b.object, b.destination)
        if verb == "push":
            return _Push(self.env, b.object, b.destination)
        if verb == "press":
            return _Press(self.env, b.object)
        raise ValueError(f"no expert skill for verb {verb!r}")

    def _settled(self, verb: str, b) -> bool:
        """Whether the expert is done with a step: its condition holds, and a pushed object is
        within ``PUSH_SETTLED`` of the zone's centre."""
        if not conditions.step_done(self.env, verb, b):
            return False
        if verb != "push":
            return True
        return conditions.zone_distance(self.env, b.object, b.destination) < PUSH_SETTLED

    def act(self, obs=None) -> np.ndarray:
        steps = self.env.bound_steps()
        todo = [(s, b) for s, b in steps if not self._settled(s.verb, b)]
        if not todo:  # all done: keep still (no noise)
            self.clean_action = np.array([0.0, 0.0, 0.0, OPEN], dtype=np.float32)
            return self.clean_action.copy()
        step, binding = todo[0]
        return self.noisy(self._skill(step.verb, binding).act())
