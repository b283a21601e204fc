"""Motion primitives shared by the scripted experts of the env families (Tabletop, Fetch).

Every primitive is a pure function of the current state (as Meta-World's scripted policies are):
the phase of a skill is read from positions, the gripper's opening and whether the fingers hold
the object, never remembered. So an expert can label any state, one a learner reached included
(DAgger), and a state restored with ``set_state`` gets the action it got in its own episode.
Where a phase must not flicker at its boundary, the tolerance depends on where the hand is (a
wider one once the hand has gone down), which does for hysteresis what a remembered phase did.
"""

from __future__ import annotations

import mujoco
import numpy as np

OPEN, CLOSE, HOLD = 1.0, -1.0, 0.0
MAX_DELTA = 0.05  # metres of end-effector motion per unit of action (Fetch's mocap control)
OPENED = 0.08  # finger opening (m) above which the hand is open enough to go down over an object
EMPTY = 0.01  # finger opening (m) below which the closed hand holds nothing
HOVER = 0.08  # height (m) above an object's centre from which the hand goes down onto it
LOW = 0.06  # below this height above the target (m), the hand rises before it moves sideways
SETTLED = 0.25  # finger closing speed (m/s) below which a grasp has closed: the hand may lift


def move(grip: np.ndarray, target: np.ndarray, gripper: float, gain: float = 1.0) -> np.ndarray:
    """The action moving the hand from ``grip`` toward ``target`` (saturating), with a gripper command."""
    delta = np.clip((target - grip) / MAX_DELTA * gain, -1.0, 1.0)
    return np.array([*delta, gripper])


def holds(model: mujoco.MjModel, data: mujoco.MjData, fingers: tuple[int, int], body: int) -> bool:
    """Whether both finger bodies ``fingers`` touch ``body`` in the current contacts: the object sits in the hand."""
    n = data.ncon
    if n == 0:
        return False
    bodies = model.geom_bodyid[data.contact.geom[:n]]  # (n, 2): the two bodies of each contact
    touching = set(bodies[bodies[:, 1] == body, 0]) | set(bodies[bodies[:, 0] == body, 1])
    return fingers[0] in touching and fingers[1] in touching


class Fingers:
    """The two fingers of the Fetch gripper in ``model`` (gymnasium-robotics' names, which the
    Tabletop scene keeps): their opening, closing speed and whether they hold a body."""

    def __init__(self, model: mujoco.MjModel):
        def body(side: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"robot0:{side}_gripper_finger_link")

        joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"robot0:{s}_gripper_finger_joint") for s in "lr"]
        self.model, self.bodies = model, (body("l"), body("r"))
        self.qpos, self.dofs = model.jnt_qposadr[joints], model.jnt_dofadr[joints]

    def width(self, data: mujoco.MjData) -> float:
        """The opening (m, the sum of both fingers' positions)."""
        return float(data.qpos[self.qpos[0]] + data.qpos[self.qpos[1]])

    def speed(self, data: mujoco.MjData) -> float:
        """How fast the fingers close or open (m/s, the sum over both)."""
        return float(abs(data.qvel[self.dofs].sum()))

    def touch(self, data: mujoco.MjData, body: int) -> bool:
        """Whether both fingers touch ``body`` (:func:`holds`)."""
        return holds(self.model, data, self.bodies, body)

    def carrying(self, data: mujoco.MjData, body: int, lifted: bool) -> bool:
        """Whether ``body`` sits firmly in the hand: both fingers touch it and they have stopped
        closing, or it is off its resting place already (``lifted``). Lifting at the first touch,
        while the fingers still close, squeezes a can out."""
        return self.touch(data, body) and (lifted or self.speed(data) < SETTLED)


def travel(grip: np.ndarray, target: np.ndarray, gripper: float, clear_z: float = -np.inf) -> np.ndarray:
    """The action taking the hand to ``target``: while it is away from ``target`` in xy it keeps at
    least ``clear_z`` (the height that clears what stands near the hand), rising straight up first
    when it is low, so that it never sweeps through what it left behind."""
    if np.linalg.norm((target - grip)[:2]) < 0.02:
        return move(grip, target, gripper)
    z = max(target[2], clear_z)
    if grip[2] < z - (HOVER - LOW):
        return move(grip, np.array([grip[0], grip[1], z]), gripper)
    return move(grip, np.array([target[0], target[1], z]), gripper)


def reach_and_grasp(
    grip: np.ndarray, obj: np.ndarray, width: float, touching: bool, clear_z: float = -np.inf, stalled: bool = False
) -> np.ndarray:
    """Get hold of the object at ``obj`` with a hand at ``grip`` opened ``width``: hover over it
    (rising first to ``clear_z`` if it is low elsewhere), open, go down, close; ``touching``: both
    fingers touch the object (:func:`holds`); ``stalled``: the hand stopped going down (something
    under the fingers holds it up). The caller switches
    to carrying once the object sits firmly in the hand (:func:`holds`, and the fingers have
    stopped closing); until then this keeps closing."""
    xy = np.linalg.norm((obj - grip)[:2])
    above = grip[2] - obj[2]
    # At the object (centred on it before closing, or as low as the hand goes; once the fingers
    # close, a little off is fine): close on it, or, closed on nothing, go up.
    centred = abs(above) < 0.003 or (abs(above) < 0.008 and stalled)
    if xy < 0.02 and (centred or (width < OPENED and abs(above) < 0.008)):
        if width < EMPTY and not touching:
            return move(grip, grip + [0.0, 0.0, 0.05], OPEN)
        return move(grip, obj, CLOSE)
    # Go down once over it; the tolerance widens once the hand is on its way down.
    if width > OPENED and (xy < 0.008 or (xy < 0.02 and above < LOW)) and above > -0.008:
        return move(grip, obj, OPEN)
    hover = obj + [0.0, 0.0, HOVER]
    # The hand opens only once it is close: far away its state says nothing of the task, and a
    # task-independent gripper command there keeps demonstrations unambiguous.
    gripper = OPEN if xy < 0.05 else HOLD
    return travel(grip, hover, gripper, clear_z)


class PushSkill:
    """Push an object along the table to a goal with the closed gripper, re-aligning as needed.

    Heights are relative to the object's centre: the hand pushes at ``push_height`` and moves
    over the scene at ``safe_height``. Which phase it is in (rise, go over, go down behind the
    object, push) is read from where the hand is relative to the object and the goal.
    """

    STANDOFF = 0.05
    APPROACH = 0.06  # within this distance (m) of the goal the hand pushes slower

    def __init__(self, push_height: float, safe_height: float, done_distance: float = 0.012):
        self.push_height, self.safe_height, self.done_distance = push_height, safe_height, done_distance

    def act(self, grip: np.ndarray, obj: np.ndarray, goal_xy: np.ndarray, clear_z: float = -np.inf) -> np.ndarray:
        push_z, safe_z = obj[2] + self.push_height, max(obj[2] + self.safe_height, clear_z)
        to_goal = goal_xy - obj[:2]
        dist = np.linalg.norm(to_goal)
        if dist < self.done_distance:
            return move(grip, np.array([grip[0], grip[1], safe_z]), CLOSE)
        u = to_goal / dist
        behind = np.array([*(obj[:2] - u * self.STANDOFF), push_z])
        rel = grip[:2] - obj[:2]
        on_line = abs(rel[0] * u[1] - rel[1] * u[0]) <= 0.015 and -(rel @ u) >= 0.02
        low = grip[2] < safe_z - 0.015
        if on_line and abs(grip[2] - push_z) < 0.008:  # behind the object at push height: push
            target = np.array([*(obj[:2] - u * (self.STANDOFF - 0.025) + u * min(dist, 0.03)), push_z])
            # slower over the last APPROACH: pushed on at full speed past where a zone begins,
            # an object slid on (or was flung off the table) once the hand stopped
            return move(grip, target, CLOSE, gain=0.7 if dist > self.APPROACH else 0.4)
        off = np.linalg.norm((behind - grip)[:2])
        if off < 0.008 or (low and off < 0.02):  # over the spot behind it (or on the way down): go down
            return move(grip, behind, CLOSE)
        if low:  # anywhere else low: rise before moving over the scene
            return move(grip, np.array([grip[0], grip[1], safe_z]), CLOSE)
        return move(grip, np.array([behind[0], behind[1], safe_z]), CLOSE)
