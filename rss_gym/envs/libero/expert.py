"""LIBERO's scripted expert: each goal of a task's BDDL done by a skill read from the simulator.

The expert keeps no memory, as rss-gym's other experts (:mod:`rss_gym.envs.skills`): which goal is
next is read from which of the task's goal predicates LIBERO says do not hold yet (things are put
in or on before anything is closed), and the phase of its skill from where the hand, the fingers
and the objects are, what touches what and what moves. So it labels any state a learner reaches
(DAgger), and a restored state gets the action it got in its episode.

Skills: pick-and-place for ``(in obj region)`` and ``(on obj target)``, a knob turned for
``(turnon ...)`` / ``(turnoff ...)``, a drawer pulled for ``(open ...)`` (and before putting
something in a closed drawer) and pushed for ``(close ...)``. Grasps are yaw-aware: the fingers close across an object's
narrowest horizontal extent, its footprint turned by the object's quaternion, the hand turned to
it with OSC_POSE's axis-angle dimensions. An object wider than the open gripper is grasped by a
handle that sticks out (a moka pot's), else by its rim (LIBERO's bowls, and its plates, which it
carries where a task says to push one), the fingers straddling the wall on the side nearest the
robot where there is room.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from rss_gym.envs.scripted_expert import ScriptedExpert
from rss_gym.envs.skills import MAX_DELTA, move

if TYPE_CHECKING:
    from rss_gym.envs.libero.env import LiberoEnv

OPEN, CLOSE = -1.0, 1.0  # LIBERO's gripper command (Fetch's is the other way round)
# skills.move scales by MAX_DELTA (0.05 m per unit of action), which is OSC_POSE's own position
# output_max: a position action there sets the controller's goal at the target itself.
assert MAX_DELTA == 0.05
ROTATION_SCALE = 0.5  # rad of orientation change per unit of action (OSC_POSE's output_max)
OPENED = 0.07  # finger opening (m) above which the hand is open enough to go down over an object
GRIPPER_GAP = 0.076  # the pads' gap (m) with the gripper fully open
# Panda's hand below and above the grip site (m, along the approach axis): the palm starts 2.6 cm
# above it, the pads span 1.2 cm above to 0.4 cm below it
PALM, PAD_TOP, PAD_BOTTOM = 0.026, 0.012, 0.004
EMPTY = 0.008  # finger opening (m) below which a closed hand that touches nothing holds nothing
HOVER = 0.07  # height (m) above the grasp point from which the hand goes down onto it
CLEARANCE = 0.04  # how far (m) a carried object's bottom, or the hand, keeps above what it passes over
SETTLED_FINGERS = 0.02  # finger speed (m/s) below which a grasp has closed: the hand may lift
SETTLED_OBJECT = 0.05  # object speed (m/s) above which the hand waits for it to come to rest
YAW_TOLERANCE = 0.12  # rad of the hand's yaw off the grasp's within which it goes down
KNOB_STEP = 0.3  # rad a knob is turned toward its goal per step at most
DRAWER_STANDOFF = 0.08  # how far (m) in front of a drawer's handle the hand lines up to it
DRAWER_PULL = 0.05  # how far ahead (m) of the hand the pull on a drawer's handle aims
PUSH_PITCH = 0.45  # rad the hand, pointing down, leans into a drawer it pushes shut
FUNNEL = 0.25  # how much farther off (m per m of height above the target) the hand may be and still lower
# The hand's orientation at yaw 0: pointing down (its z axis to the world's -z) with the fingers
# closing along the world's x axis (its x axis). Yaw theta turns it about the world's z.
DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
ROBOT_PREFIXES = ("robot0_", "gripper0_", "mount0_")
# Bumped whenever this expert's actions change (2: a rim grasp's hand clears what stands above the
# rim, a drawer's walls and the cabinet over it; 3: an object hanging in the closed hand is carried
# on while the pads' contacts on it come and go; 4: drawers are pushed shut, what goes into a
# drawer is put clear of the cabinet over it, a plate is lifted by its rim, an object goes where a
# region has room beside what stands there, and what the last goal held is let go of first), so
# that cached LIBERO demonstrations and benchmark runs of an older expert are not reused.
LIBERO_EXPERT_REVISION = 4
# Which of the unmet goals comes first: things go in before what holds them is closed.
GOAL_ORDER = {"in": 0, "on": 0, "close": 2}


def _rz(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _wrap(angle: float) -> float:
    """``angle`` in [-pi, pi)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _half_turn(angle: float) -> float:
    """``angle`` in [-pi/2, pi/2): a parallel gripper closes the same way turned by pi."""
    return (angle + np.pi / 2) % np.pi - np.pi / 2


def rotation_action(current: np.ndarray, yaw: float) -> np.ndarray:
    """OSC_POSE's three axis-angle dimensions turning the hand from rotation matrix ``current``
    to pointing down at ``yaw``."""
    return turn_toward(current, _rz(yaw) @ DOWN)


def turn_toward(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """OSC_POSE's three axis-angle dimensions turning the hand from rotation matrix ``current`` to
    ``target`` (OSC_POSE turns its goal by the world-frame axis-angle)."""
    error = target @ current.T
    quat, vel = np.zeros(4), np.zeros(3)
    mujoco.mju_mat2Quat(quat, error.ravel())
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return np.clip(vel / ROTATION_SCALE, -1.0, 1.0)


def _rotations(quats: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of MuJoCo quaternions (n, 4), w x y z."""
    w, x, y, z = quats.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _box_corners(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """The corners of a geom's bounding box in its own frame (8, 3)."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        start = model.mesh_vertadr[mesh]
        verts = model.mesh_vert[start : start + model.mesh_vertnum[mesh]]
        low, high = verts.min(0), verts.max(0)
    else:
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            half = size
        elif kind in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
            half = np.array([size[0], size[0], size[1] + (size[0] if kind == mujoco.mjtGeom.mjGEOM_CAPSULE else 0)])
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            half = size
        else:  # sphere
            half = np.full(3, size[0])
        low, high = -half, half
    signs = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
    return low + signs * (high - low)


class Scene:
    """What the expert reads off one LIBERO scene: each object's and fixture's collision geometry as
    points in its body's frame, which geoms belong to whom, the fingers, the hand. Built once
    per scene (LIBERO builds one per task); every reading is of the current simulator state."""

    def __init__(self, problem):
        self.problem = problem
        sim = problem.sim
        self.model, self.data = sim.model._model, sim.data._data
        m, d = self.model, self.data
        robot = problem.robots[0]
        self.site = robot.eef_site_id
        self.base = m.body(robot.robot_model.root_body).id
        self.finger_qpos = np.array(robot._ref_gripper_joint_pos_indexes)
        self.finger_qvel = np.array(robot._ref_gripper_joint_vel_indexes)
        fingers = robot.gripper.important_geoms
        self.left = np.zeros(m.ngeom, bool)
        self.right = np.zeros(m.ngeom, bool)
        self.left[[m.geom(n).id for n in fingers["left_finger"]]] = True
        self.right[[m.geom(n).id for n in fingers["right_finger"]]] = True
        body_names = [m.body(b).name for b in range(m.nbody)]
        robot_body = np.array([n.startswith(ROBOT_PREFIXES) for n in body_names])
        self.robot = robot_body[m.geom_bodyid]
        self.names = [*problem.objects_dict, *problem.fixtures_dict]
        self.body = {name: problem.obj_body_id[name] for name in self.names}
        self.owner = np.full(m.ngeom, -1)  # which of self.names a geom belongs to
        # each object's collision geoms, their bodies (a fixture's drawer or knob is a body of its
        # own) and their box corners in those bodies' frames (geoms, 8, 3)
        self.geoms: dict[str, np.ndarray] = {}
        self.geom_bodies: dict[str, np.ndarray] = {}
        self.corners: dict[str, np.ndarray] = {}
        root = np.array([self._root(b, set(self.body.values())) for b in range(m.nbody)])
        for i, name in enumerate(self.names):
            geoms = np.array(
                [
                    g
                    for g in range(m.ngeom)
                    if root[m.geom_bodyid[g]] == self.body[name] and (m.geom_contype[g] or m.geom_conaffinity[g])
                ],
                dtype=int,
            )
            self.owner[geoms] = i
            if len(geoms):
                bodies = m.geom_bodyid[geoms]
                corners = np.stack(
                    [
                        (d.geom_xpos[g] + _box_corners(m, g) @ d.geom_xmat[g].reshape(3, 3).T - d.xpos[b])
                        @ d.xmat[b].reshape(3, 3)
                        for g, b in zip(geoms, bodies, strict=True)
                    ]
                )
            else:  # nothing to collide with: a point at its origin
                bodies, corners = np.array([self.body[name]]), np.zeros((1, 8, 3))
            self.geoms[name], self.geom_bodies[name], self.corners[name] = geoms, bodies, corners
        self.index = {name: i for i, name in enumerate(self.names)}

    def _root(self, body: int, roots: set[int]) -> int:
        """The object body that ``body`` belongs to (itself or an ancestor), else -1."""
        while body > 0:
            if body in roots:
                return body
            body = self.model.body_parentid[body]
        return -1

    # the hand

    def grip(self) -> np.ndarray:
        return self.data.site_xpos[self.site].copy()

    def hand_rotation(self) -> np.ndarray:
        return self.data.site_xmat[self.site].reshape(3, 3).copy()

    def hand_yaw(self) -> float:
        """The angle of the fingers' closing axis (the hand's x axis) in the world's xy plane."""
        r = self.data.site_xmat[self.site]
        return float(np.arctan2(r[3], r[0]))

    def width(self) -> float:
        """The fingers' opening (m)."""
        q = self.data.qpos[self.finger_qpos]
        return float(q[0] - q[1])

    def closing_speed(self) -> float:
        """How fast the fingers close (m/s; negative: they open)."""
        v = self.data.qvel[self.finger_qvel]
        return float(v[1] - v[0])

    def robot_base(self) -> np.ndarray:
        return self.data.xpos[self.base].copy()

    def hand_velocity(self) -> np.ndarray:
        out = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self.site, out, 0)
        return out[3:]

    # the objects

    def world_corners(self, name: str, body: int | None = None) -> np.ndarray:
        """The object's geoms' box corners in the world (geoms, 8, 3), each turned by its body's
        current quaternion; only those of ``body`` (a fixture's part) if given."""
        bodies, corners = self.geom_bodies[name], self.corners[name]
        if body is not None:
            keep = bodies == body
            bodies, corners = bodies[keep], corners[keep]
        return self.data.xpos[bodies][:, None] + np.einsum("gij,gkj->gki", _rotations(self.data.xquat[bodies]), corners)

    def world_points(self, name: str) -> np.ndarray:
        """The object's geoms' box corners in the world as one (n, 3) array."""
        return self.world_corners(name).reshape(-1, 3)

    def boxes(self, exclude: set[str]) -> tuple[np.ndarray, np.ndarray]:
        """The world-axis-aligned bounds (low, high), (geoms, 3) each, of every geom of the
        objects and fixtures but ``exclude``."""
        corners = [self.world_corners(n) for n in self.names if n not in exclude]
        if not corners:
            return np.zeros((0, 3)), np.zeros((0, 3))
        every = np.concatenate(corners)
        return every.min(1), every.max(1)

    def speed(self, name: str) -> float:
        out = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self.body[name], out, 0)
        return float(np.linalg.norm(out[3:]))

    def contacts(self, name: str, body: int | None = None) -> tuple[bool, bool, bool]:
        """Whether the left finger, the right finger and anything but the robot touch ``name``
        (only its part ``body``, if given)."""
        n = self.data.ncon
        if n == 0:
            return False, False, False
        geoms = self.data.contact.geom[:n]
        mine = self.owner[geoms] == self.index[name]  # (n, 2)
        if body is not None:
            mine &= self.model.geom_bodyid[geoms] == body
        other = geoms[:, ::-1][mine]  # the geom on the other side of each of its contacts
        return bool(self.left[other].any()), bool(self.right[other].any()), bool((~self.robot[other]).any())

    def finger_contacts(self) -> tuple[set[str], set[str]]:
        """The objects and fixtures the left and the right finger touch."""
        n = self.data.ncon
        geoms = self.data.contact.geom[:n]
        touched = []
        for finger in (self.left, self.right):
            other = geoms[:, ::-1][finger[geoms]]  # the geom on the other side of each of its contacts
            touched.append({self.names[i] for i in self.owner[other] if i >= 0})
        return touched[0], touched[1]

    def site_box(self, site: str) -> tuple[np.ndarray, np.ndarray]:
        """A box site's world-axis-aligned bounds, as LIBERO's ``in_box`` tests containment."""
        s = self.model.site(site).id
        half = np.abs(self.data.site_xmat[s].reshape(3, 3) @ self.model.site_size[s])
        centre = self.data.site_xpos[s]
        return centre - half, centre + half

    def obstacle_top(self, start: np.ndarray, end: np.ndarray, exclude: set[str], margin: float) -> float:
        """The highest top of what stands within ``margin`` (xy) of the segment ``start``-``end``."""
        low, high = self.boxes(exclude)
        steps = max(2, int(np.linalg.norm((end - start)[:2]) / 0.01) + 1)
        path = start[:2] + np.linspace(0.0, 1.0, steps)[:, None] * (end - start)[:2]
        near = _distance_to_boxes(path, low, high).min(0) < margin
        return float(high[near, 2].max()) if near.any() else -np.inf


def _distance_to_boxes(xy: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The xy distance (points, boxes) from each point of ``xy`` to each box's footprint."""
    gap = np.maximum(np.maximum(low[None, :, :2] - xy[:, None], xy[:, None] - high[None, :, :2]), 0.0)
    return np.linalg.norm(gap, axis=2)


def _distance_to_corners(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """The distance (points, boxes) from each of ``points`` (n, 3) to each box given by its
    corners (boxes, 8, 3), in :func:`_box_corners`' order, however the box is turned."""
    origin = corners[:, 0]
    edges = corners[:, [4, 2, 1]] - origin[:, None]  # (boxes, 3, 3): the x, y and z edges
    lengths = np.linalg.norm(edges, axis=2)
    axes = edges / np.maximum(lengths, 1e-9)[..., None]
    rel = points[None] - origin[:, None]  # (boxes, points, 3)
    along = np.clip(rel @ axes.transpose(0, 2, 1), 0.0, lengths[:, None])  # coordinates along each edge
    return np.linalg.norm(rel - along @ axes, axis=2).T


@dataclass(frozen=True)
class Grasp:
    """Where the hand closes on an object: the grip point, the closing axis' yaw, and how far off
    in xy (m) the hand may be there and still close on it."""

    point: np.ndarray
    yaw: float
    tolerance: float


def _widths(xy: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The extent of points ``xy`` along each direction ``angles`` and their midpoints."""
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    proj = xy @ directions.T
    return proj.max(0) - proj.min(0), (proj.max(0) + proj.min(0)) / 2


ANGLES = np.linspace(0.0, np.pi, 90, endpoint=False)
RIM_ANGLES = np.linspace(-np.pi, np.pi, 16, endpoint=False)
HANDLE_OUT = 0.02  # how much farther out (m) than most of an object's geoms a handle's geoms stand
RIM_ROOM = 0.03  # room (m) around the outer finger that is enough: a rim grasp needs no more
RIM_HOLD = 0.01  # how much (m) of a rim's height the pads hold at least
HAND_HEIGHT = 0.06  # the Panda hand's height (m) above its palm that must clear what is above a rim
# points of the palm's footprint about the grip (m, along and across the closing axis): the Panda
# hand is 20 cm wide along it
PALM_SPAN = np.array([(a, c) for a in np.linspace(-0.1, 0.1, 9) for c in (-0.03, 0.03)])
REACH = 0.5  # the distance (m) from the robot's base at which the arm reaches down best
REACH_COST = 0.2  # how much room (m) a rim point 1 m nearer that reach is worth
# The hand's yaw, less its azimuth from the robot's base, at which the Panda's last joint is
# mid-range (the hand starts at pi/2 with the joint at 0.79, and pointing down the hand turns
# against it): of a grasp's two yaws, which close the same way, the hand takes the one within
# pi/2 of it, so that the joint stays within about 1.6 of mid-range (its limits are +-2.9).
NEUTRAL_YAW = 3 * np.pi / 4


def grasp(scene: Scene, name: str, body: int | None = None) -> Grasp | None:
    """How to grasp ``name`` (its part ``body``, if given: a knob): as low as the palm clears its
    top (at mid-height for a short one), across its narrowest horizontal extent there if that fits
    between the open fingers (the yaw nearest the hand's among the near-narrowest), else by the
    rim, straddling the wall where the most room is around it; None for one too wide and too
    flat for the pads to hold its rim."""
    corners = scene.world_corners(name, body)
    g = _across(scene, corners)
    if g is not None:
        return g
    # too wide: by a part that sticks out (a moka pot's handle), else by the rim (a bowl's)
    centres = corners.mean(1)[:, :2]
    distance = np.linalg.norm(centres - scene.data.xpos[scene.body[name]][:2], axis=1)
    out = distance > np.median(distance) + HANDLE_OUT
    # the handle: the geoms sticking out near the one sticking out farthest (not the spout opposite)
    handle = out & (np.linalg.norm(centres - centres[np.argmax(distance)], axis=1) < 0.04)
    if handle.any():
        g = _across(scene, corners[handle])
        if g is not None:
            return g
    bottom, top = float(corners[..., 2].min()), float(corners[..., 2].max())
    if top - bottom < RIM_HOLD + PAD_BOTTOM + 0.003:  # too flat for the pads to hold its rim
        return None
    return _rim_grasp(scene, name, corners.reshape(-1, 3), bottom, top)


def _across(scene: Scene, corners: np.ndarray) -> Grasp | None:
    """The grasp across the narrowest horizontal extent of the geoms ``corners`` (geoms, 8, 3), as
    low as the palm clears their top, if they fit between the open fingers there."""
    bottom, top = float(corners[..., 2].min()), float(corners[..., 2].max())
    z = max((bottom + top) / 2, top - PALM + 0.004, bottom + 0.007)
    # the footprint where the pads close: the geoms reaching into the pads' height
    band = (corners[..., 2].max(1) > z - PAD_TOP) & (corners[..., 2].min(1) < z + PAD_BOTTOM)
    pts = corners[band].reshape(-1, 3) if band.any() else corners.reshape(-1, 3)
    widths, mids = _widths(pts[:, :2], ANGLES)
    if widths.min() <= GRIPPER_GAP - 0.012:
        hand = scene.hand_yaw()
        near = np.flatnonzero(widths <= widths.min() + 0.004)
        k = near[np.argmin([abs(_half_turn(ANGLES[i] - hand)) for i in near])]
        across = ANGLES[k] + np.pi / 2
        _, mid_across = _widths(pts[:, :2], np.array([across]))
        centre = mids[k] * np.array([np.cos(ANGLES[k]), np.sin(ANGLES[k])]) + mid_across[0] * np.array(
            [np.cos(across), np.sin(across)]
        )
        slack = (GRIPPER_GAP - widths[k]) / 2 - 0.008  # room left on each side between the open fingers
        return Grasp(np.array([*centre, z]), float(ANGLES[k]), float(np.clip(slack, 0.005, 0.015)))
    return None


def _rim_grasp(scene: Scene, name: str, pts: np.ndarray, bottom: float, top: float) -> Grasp:
    centre = (pts[:, :2].max(0) + pts[:, :2].min(0)) / 2
    radius = float(np.linalg.norm(pts[:, :2] - centre, axis=1).max())
    # as deep as the palm clears the rim, the pads kept off what it stands on (a plate's rim is
    # lower than the palm's height above the pads)
    z = max(top - PALM + 0.005, bottom + PAD_BOTTOM + 0.003)
    others = np.concatenate([scene.world_corners(n) for n in scene.names if n != name])
    near = _distance_to_boxes(centre[None], others.min(1), others.max(1))[0] < radius + 0.15
    others = others[near]
    u = np.stack([np.cos(RIM_ANGLES), np.sin(RIM_ANGLES)], axis=1)  # (angles, 2)
    grips = centre + u * (radius - 0.008)
    across = np.stack([-u[:, 1], u[:, 0]], axis=1)
    palm_xy = grips[:, None] + PALM_SPAN[None, :, :1] * u[:, None] + PALM_SPAN[None, :, 1:] * across[:, None]
    if len(others):
        # The palm, wide along the closing axis, stays above what stands about the rim's height
        # under it (a drawer's walls): the grip rises by as much, as far as the pads still hold
        # RIM_HOLD of the rim.
        low, high = others.min(1), others.max(1)
        under = _distance_to_boxes(palm_xy.reshape(-1, 2), low, high).reshape(len(u), -1, len(low)).min(1) < 0.005
        level = (high[:, 2] > z + PALM - 0.02) & (high[:, 2] < top + 0.02)
        tops = np.where(under & level[None], high[None, :, 2], -np.inf).max(1)
        zs = np.maximum(z, tops - PALM + 0.003)
    else:
        zs = np.full(len(u), z)
    reachable = zs - PAD_BOTTOM <= top - RIM_HOLD
    # the outer finger going down beside the rim, and the hand above the palm (it is as tall as
    # HAND_HEIGHT): each angle at its own grip height
    finger = np.concatenate(
        [
            np.repeat(centre + u * (radius + 0.02), 3, axis=0),
            (np.array([-0.012, 0.0, PALM])[None] + zs[:, None]).reshape(-1, 1),
        ],
        axis=1,
    )
    hand = np.concatenate(
        [
            np.repeat(palm_xy, 2, axis=1).reshape(-1, 2),
            (zs[:, None, None] + PALM + np.array([0.005, HAND_HEIGHT])[None, None])
            .repeat(palm_xy.shape[1], 1)
            .reshape(-1, 1),
        ],
        axis=1,
    )
    if len(others):
        room = _distance_to_corners(finger, others).min(1).reshape(len(u), 3).min(1)
        blocked = _distance_to_corners(hand, others).min(1).reshape(len(u), -1).min(1) < 0.005
    else:
        room, blocked = np.ones(len(u)), np.zeros(len(u), bool)
    # room enough for the finger and the hand, then the side the arm reaches best (neither folded
    # up near its base nor stretched out); of the scene alone, so that the choice holds still
    # while the hand comes
    reach = np.abs(np.linalg.norm(centre + u * radius - scene.robot_base()[:2], axis=1) - REACH)
    value = np.minimum(room, RIM_ROOM) - REACH_COST * reach - blocked - ~reachable
    k = int(np.argmax(value))
    best = float(RIM_ANGLES[k])
    u = np.array([np.cos(best), np.sin(best)])
    return Grasp(np.array([*(centre + u * (radius - 0.008)), zs[k]]), best, 0.015)


class LiberoExpert(ScriptedExpert):
    """The scripted expert of a :class:`~rss_gym.envs.libero.env.LiberoEnv`, for the goals of the
    current task (see the module's docstring); a goal it has no skill for raises
    ``NotImplementedError`` naming it."""

    def __init__(self, env: LiberoEnv, noise: float = 0.0, seed: int | None = None):
        self.env = env
        self._scene: Scene | None = None
        super().__init__(noise, seed)

    def scene(self) -> Scene:
        problem = self.env._libero.env if self.env._libero is not None else None
        if problem is None:
            raise RuntimeError("the LIBERO expert acts on a reset env: call env.reset() first")
        if self._scene is None or self._scene.problem is not problem:
            self._scene = Scene(problem)
        return self._scene

    def act(self, obs) -> np.ndarray:
        scene = self.scene()
        problem = scene.problem
        unmet = [g for g in problem.parsed_problem["goal_state"] if not problem._eval_predicate(g)]
        if not unmet:  # every goal holds: keep still (the episode ends on success)
            return self.noisy(np.array([0, 0, 0, 0, 0, 0, OPEN], dtype=np.float64))
        goal = min(unmet, key=lambda g: GOAL_ORDER.get(g[0].lower(), 1))
        predicate = goal[0].lower()
        if (
            predicate == "in"
            and _drawer(scene, goal[2]) is not None
            and not problem.object_states_dict[goal[2]].is_open()
        ):
            predicate, goal = "open", ["open", goal[2]]  # into a drawer: open it first
        drawer = _drawer(scene, goal[1])
        left, right = scene.finger_contacts()
        if (left & right) - {goal[1], drawer and drawer[0]}:  # holding what the last goal needed: let go first
            grip = scene.grip()
            return self.noisy(_action(move(grip, grip, OPEN)[:3], np.zeros(3), OPEN))
        if predicate in ("in", "on") and goal[1] in scene.body:
            return self.noisy(pick_and_place(scene, goal[1], goal[2], predicate))
        if predicate in ("turnon", "turnoff") and goal[1] in scene.body:
            return self.noisy(turn_knob(scene, goal[1], on=predicate == "turnon"))
        if predicate == "open" and drawer is not None:
            return self.noisy(open_drawer(scene, goal[1]))
        if predicate == "close" and drawer is not None:
            return self.noisy(close_drawer(scene, goal[1]))
        raise NotImplementedError(
            f"the LIBERO expert has no skill for the goal {tuple(goal)} of {self.env.suite} task "
            f"{self.env.task.index}; it does (in obj region), (on obj target), (turnon knob), (turnoff knob) "
            "and (open drawer) / (close drawer)"
        )


def _drawer(scene: Scene, region: str) -> tuple[str, int] | None:
    """The fixture and the slide joint of the drawer whose region ``region`` is, if it is one."""
    site = scene.problem.object_sites_dict.get(region)
    if site is None or not site.joints or site.parent_name not in scene.body:
        return None
    joint = scene.model.joint(site.joints[0]).id
    if scene.model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_SLIDE:
        return None
    return site.parent_name, joint


@dataclass(frozen=True)
class DrawerFront:
    """A drawer as its skills read it: its fixture and body, the way it comes out (a unit vector),
    its handle's bar's centre, and how far (m) it is from closed."""

    fixture: str
    body: int
    out: np.ndarray
    handle: np.ndarray
    to_close: float


def drawer_front(scene: Scene, region: str) -> DrawerFront:
    m, d = scene.model, scene.data
    fixture, joint = _drawer(scene, region)
    drawer = int(m.jnt_bodyid[joint])
    articulation = scene.problem.get_object(fixture).object_properties["articulation"]
    opened = float(np.mean(articulation["default_open_ranges"]))
    closed = float(np.mean(articulation["default_close_ranges"]))
    q = float(d.qpos[m.jnt_qposadr[joint]])
    slide = d.xmat[drawer].reshape(3, 3) @ m.jnt_axis[joint]
    out = slide * np.sign(opened - closed)
    out = out / np.linalg.norm(out)
    corners = scene.world_corners(fixture, drawer)
    reach = corners.mean(1) @ out
    bar = corners[reach > reach.max() - 0.01].reshape(-1, 3)  # the handle's bar: what sticks out farthest
    return DrawerFront(fixture, drawer, out, (bar.max(0) + bar.min(0)) / 2, abs(q - closed))


def _facing(current: np.ndarray, approach: np.ndarray, closing: np.ndarray) -> np.ndarray:
    """The hand's rotation with its z axis along ``approach`` and its fingers closing along
    ``closing`` (a unit vector across it) either way: the nearer of the two to ``current``."""
    facing = np.stack([closing, np.cross(approach, closing), approach], axis=1)
    if np.trace(facing.T @ current) < np.trace((facing * [-1, -1, 1]).T @ current):
        facing = facing * [-1, -1, 1]
    return facing


def open_drawer(scene: Scene, region: str) -> np.ndarray:
    """The action opening the drawer of ``region``: the hand turned to face the cabinet, the
    fingers closing from above and below on the handle's bar, then pulled out along the slide."""
    front = drawer_front(scene, region)
    fixture, drawer, out, handle = front.fixture, front.body, front.out, front.handle
    current = scene.hand_rotation()
    facing = _facing(current, -out, np.array([0.0, 0.0, 1.0]))  # into the cabinet
    turn = turn_toward(current, facing)
    grip, width = scene.grip(), scene.width()
    left, right, _ = scene.contacts(fixture, drawer)
    if left and right:  # holding the handle: pull it out along the slide, turning no more
        return _action(move(grip, grip + out * DRAWER_PULL, CLOSE)[:3], np.zeros(3), CLOSE)
    offset = grip - handle
    along = float(offset @ out)  # how far in front of the handle
    across = float(np.linalg.norm(offset - along * out))
    aligned = np.linalg.norm(turn) * ROTATION_SCALE < YAW_TOLERANCE
    if across < 0.01 and abs(along) < 0.01:  # at the handle: close on it
        return _action(move(grip, handle - out * 0.005, CLOSE)[:3], turn, CLOSE)
    if aligned and width > OPENED and across < 0.01 + FUNNEL * max(along, 0.0) and along > -0.01:
        return _action(move(grip, handle - out * 0.005, OPEN)[:3], turn, OPEN)
    return _action(move(grip, handle + out * DRAWER_STANDOFF, OPEN)[:3], turn, OPEN)


def close_drawer(scene: Scene, region: str) -> np.ndarray:
    """The action closing the drawer of ``region``: the hand, fingers closed and closing across the
    slide (the palm is thinnest that way), pointing down and :data:`PUSH_PITCH` into the cabinet
    (so that the forearm keeps off it), comes out of the drawer above its walls, down in front
    of the handle, and pushes it in along the slide until it is shut. (Facing the cabinet, as to
    open it, the wrist swings into what stands beside a low drawer.)"""
    front = drawer_front(scene, region)
    out, handle = front.out, front.handle
    grip = scene.grip()
    closing = np.cross([0.0, 0.0, 1.0], out)
    approach = np.cos(PUSH_PITCH) * np.array([0.0, 0.0, -1.0]) - np.sin(PUSH_PITCH) * out
    current = scene.hand_rotation()
    turn = turn_toward(current, _facing(current, approach, closing / np.linalg.norm(closing)))
    offset = grip - handle
    along = float(offset @ out)  # how far in front of the handle
    across = float(np.linalg.norm((offset - along * out)[:2]))
    aligned = np.linalg.norm(turn) * ROTATION_SCALE < YAW_TOLERANCE
    low = abs(grip[2] - handle[2]) < 0.015
    if aligned and low and across < 0.015 and along > -0.02:  # in front of the handle: push it shut
        return _action(move(grip, handle - out * (front.to_close + 0.03), CLOSE)[:3], turn, CLOSE)
    standoff = handle + out * DRAWER_STANDOFF
    if along < DRAWER_STANDOFF - 0.02:
        # over the drawer (having put something in): let go, up above its walls and what is in
        # it, then out
        walls = float(scene.world_corners(front.fixture, front.body)[..., 2].max())
        clear = max(walls, scene.obstacle_top(grip, standoff, {front.fixture}, 0.02)) + CLEARANCE
        if grip[2] < clear - 0.02:
            return _action(move(grip, np.array([grip[0], grip[1], clear]), OPEN)[:3], turn, OPEN)
        return _action(move(grip, np.array([*standoff[:2], grip[2]]), OPEN)[:3], turn, OPEN)
    return _action(move(grip, standoff, CLOSE)[:3], turn, CLOSE)


def _destination(scene: Scene, dest: str, predicate: str, obj: str) -> tuple[np.ndarray, float, float]:
    """Where the carried ``obj`` goes: the xy its centre goes to, the height its bottom is let go
    at, and how far off in xy (m) the hand still goes down."""
    if dest in scene.body:  # an object or fixture: on top of it
        pts = scene.world_points(dest)
        centre = scene.data.xpos[scene.body[dest]][:2].copy()
        return centre, float(pts[:, 2].max()) + 0.01, 0.01
    low, high = scene.site_box(dest)
    centre = _free_spot(scene, dest, obj, low, high, inside=predicate == "in")
    if predicate == "in" and _drawer(scene, dest) is not None:  # clear of the cabinet over the drawer
        out, least, most = _drawer_room(scene, dest, obj)
        along = float(centre @ out)
        centre = centre + (min(max(along, least), most) - along) * out
        return centre, float(low[2]) + 0.03, float(np.clip((most - least) / 2, 0.005, 0.02))
    if predicate == "in":  # a region inside an object (a basket's): its floor
        return centre, float(low[2]) + 0.03, 0.2 * float(np.min(high[:2] - low[:2]))
    return centre, float(high[2]) + 0.01, 0.2 * float(np.min(high[:2] - low[:2]))


def _free_spot(scene: Scene, region: str, obj: str, low: np.ndarray, high: np.ndarray, inside: bool) -> np.ndarray:
    """Where in ``region`` (its box ``low``-``high``) ``obj``'s centre goes: the region's centre,
    else, where another object stands there already (the first moka pot on the stove), the
    point nearest it with room for ``obj``'s footprint beside the others (and ``inside`` the
    region: a basket's walls stand about it), the roomiest of those if none has room."""
    centre = (low[:2] + high[:2]) / 2
    parent = scene.problem.object_sites_dict[region].parent_name
    others = [scene.world_corners(n) for n in scene.problem.objects_dict if n not in (obj, parent)]
    if not others:
        return centre
    boxes = np.concatenate(others)
    lo, hi = boxes.min(1), boxes.max(1)
    radius = float(np.linalg.norm(scene.world_points(obj)[:, :2] - scene.data.xpos[scene.body[obj]][:2], axis=1).max())
    need = radius + 0.01
    if _distance_to_boxes(centre[None], lo, hi).min() >= need:
        return centre
    margin = radius if inside else 0.0
    inner_low, inner_high = np.minimum(low[:2] + margin, centre), np.maximum(high[:2] - margin, centre)
    axes = [np.linspace(inner_low[i], inner_high[i], 9) for i in (0, 1)]
    grid = np.stack(np.meshgrid(*axes), -1).reshape(-1, 2)
    room = _distance_to_boxes(grid, lo, hi).min(1)
    if (room >= need).any():
        free = grid[room >= need]
        return free[np.argmin(np.linalg.norm(free - centre, axis=1))]
    return grid[np.argmax(room)]


def _drawer_room(scene: Scene, region: str, obj: str) -> tuple[np.ndarray, float, float]:
    """How an open drawer of ``region`` takes ``obj``: the slide's direction out (xy) and, along
    it, the least and the most its centre may be at for ``obj``'s footprint to keep clear of the
    cabinet's front over the drawer (a drawer opened less than the region's depth keeps part of it
    under the cabinet) and of the drawer's front wall."""
    front = drawer_front(scene, region)
    out = front.out[:2]
    low, high = scene.site_box(region)
    fixture = scene.world_corners(front.fixture)[scene.geom_bodies[front.fixture] != front.body]
    pts = scene.world_points(obj)
    along = pts[:, :2] @ out
    centre = float(scene.data.xpos[scene.body[obj]][:2] @ out)
    region_front = float(max(x * out[0] + y * out[1] for x in (low[0], high[0]) for y in (low[1], high[1])))
    # the fixture's geoms at the height the object will stand in the drawer
    height = float(np.ptp(pts[:, 2]))
    level = (fixture[..., 2].min(1) < low[2] + height + 0.03) & (fixture[..., 2].max(1) > low[2] + 0.02)
    face = float((fixture[level][..., :2] @ out).max()) if level.any() else -np.inf
    return out, face + centre - float(along.min()) + 0.01, region_front - float(along.max()) + centre - 0.005


def _action(position: np.ndarray, rotation: np.ndarray, gripper: float) -> np.ndarray:
    return np.array([*position, *rotation, gripper])


def pick_and_place(scene: Scene, obj: str, dest: str, predicate: str) -> np.ndarray:
    """The action putting ``obj`` in / on ``dest``: grasp it (yaw-aware, or by the rim), lift it
    clear of what stands between, carry it over ``dest``, lower it and let go."""
    grip, width = scene.grip(), scene.width()
    left, right, supported = scene.contacts(obj)
    rotation = scene.hand_rotation()
    pts = scene.world_points(obj)
    if left and right and width > 0.002:
        return _carry(scene, obj, dest, predicate, grip, pts, supported, rotation)
    if not (left or right or supported) and 0.002 < width < OPENED and _holds(scene, obj, grip):
        # touching nothing, at the closed fingers: it hangs in the hand (the pads' contacts on a thin
        # rim come and go as it is lifted; opening there would drop it)
        return _carry(scene, obj, dest, predicate, grip, pts, supported, rotation)
    if scene.speed(obj) > SETTLED_OBJECT and not (left or right) and width > OPENED:  # let it come to rest
        return _action(move(grip, grip, OPEN)[:3], rotation_action(rotation, scene.hand_yaw()), OPEN)
    g = grasp(scene, obj)
    if g is None:
        raise NotImplementedError(
            f"{obj} is too wide for the open fingers and too flat for a rim grasp: the LIBERO expert cannot lift it"
        )
    return reach_and_grasp(scene, g, left, right)


def _holds(scene: Scene, obj: str, grip: np.ndarray) -> bool:
    """Whether the grip point is within a centimetre of one of ``obj``'s geoms."""
    return bool(_distance_to_corners(grip[None], scene.world_corners(obj)).min() < 0.01)


def reach_and_grasp(scene: Scene, g: Grasp, left: bool, right: bool) -> np.ndarray:
    """The action getting hold of what ``g`` grasps (``left``, ``right``: the fingers touch it):
    turned to its yaw, over it, open, down, close; closed on nothing, up again."""
    grip, width, rotation = scene.grip(), scene.width(), scene.hand_rotation()
    yaw = _hand_yaw(scene, g.yaw, g.point)
    turn = rotation_action(rotation, yaw)
    hold = rotation_action(rotation, scene.hand_yaw())  # closing, the hand turns no more
    off = float(np.linalg.norm(g.point[:2] - grip[:2]))
    above = grip[2] - g.point[2]
    yaw_off = abs(_wrap(yaw - scene.hand_yaw()))
    stalled = scene.hand_velocity()[2] > -0.01
    # Closing at the grasp point, or with a finger on it already (the object may shift): go on
    # closing (while the fingers do not open: closed on nothing, they open as the hand goes up).
    closing = EMPTY < width < OPENED and scene.closing_speed() > -SETTLED_FINGERS
    if closing and ((above < 0.02 and off < 0.02) or ((left or right) and above < 0.03 and off < 0.04)):
        return _action(move(grip, grip, CLOSE)[:3], hold, CLOSE)
    # At the grasp point (or as low as the hand goes near it): close; closed on nothing, go up.
    if off < 0.02 and (above < 0.006 or (above < 0.02 and stalled)):
        if width < EMPTY and not (left or right):
            return _action(move(grip, grip + [0.0, 0.0, 0.05], OPEN)[:3], turn, OPEN)
        return _action(move(grip, g.point - [0.0, 0.0, 0.005], CLOSE)[:3], hold, CLOSE)
    # Over it, turned to it and open: go down (the tolerance widens with height above it).
    if width > OPENED and yaw_off < YAW_TOLERANCE and off < g.tolerance + FUNNEL * max(above, 0.0) and above > -0.01:
        return _action(move(grip, g.point - [0.0, 0.0, 0.005], OPEN)[:3], turn, OPEN)
    hover = g.point + [0.0, 0.0, HOVER]
    # what hangs on a finger (a moka pot's handle let go of) rises with the hand: no obstacle
    clear = scene.obstacle_top(grip, hover, set.union(*scene.finger_contacts()), 0.05) + CLEARANCE
    return _action(_travel(grip, hover, clear), turn, OPEN)


def turn_knob(scene: Scene, fixture: str, on: bool) -> np.ndarray:
    """The action turning ``fixture``'s knob (a stove's) on or off: grasp its lever from above,
    then turn the hand about the vertical, and the knob with it, to the middle of LIBERO's range."""
    m, d = scene.model, scene.data
    properties = scene.problem.get_object(fixture).object_properties["articulation"]
    low, high = properties["default_turnon_ranges" if on else "default_turnoff_ranges"]
    joint = m.joint(scene.problem.get_object(fixture).joints[0]).id
    knob = int(m.jnt_bodyid[joint])
    q = float(d.qpos[m.jnt_qposadr[joint]])
    left, right, _ = scene.contacts(fixture, knob)
    if not (left and right):
        g = grasp(scene, fixture, knob)
        if g is None:
            raise ValueError(f"the knob of {fixture} is too wide for the gripper")
        return reach_and_grasp(scene, g, left, right)
    # the hand turns with the knob: the knob's angle to go, about the world's vertical
    axis = d.xmat[knob].reshape(3, 3) @ m.jnt_axis[joint]
    turn = np.sign(axis[2]) * float(np.clip((low + high) / 2 - q, -KNOB_STEP, KNOB_STEP))
    grip = scene.grip()
    return _action(move(grip, grip, CLOSE)[:3], rotation_action(scene.hand_rotation(), scene.hand_yaw() + turn), CLOSE)


def _hand_yaw(scene: Scene, closing: float, at: np.ndarray) -> float:
    """The yaw to turn the hand to for fingers closing along ``closing`` at ``at``: of the two
    that close the same way, the one within pi/2 of :data:`NEUTRAL_YAW` there (of the scene
    alone, so that the choice holds still while the hand turns), as near the hand's as it goes."""
    azimuth = np.arctan2(*(at[:2] - scene.robot_base()[:2])[::-1])
    target = azimuth + NEUTRAL_YAW + _half_turn(closing - azimuth - NEUTRAL_YAW)
    hand = scene.hand_yaw()
    return hand + _wrap(target - hand)


def _travel(grip: np.ndarray, target: np.ndarray, clear_z: float) -> np.ndarray:
    """The motion part of the action taking the hand to ``target`` at least at ``clear_z`` while
    away from it in xy, rising straight up first when it is low."""
    if np.linalg.norm((target - grip)[:2]) < 0.015:
        return move(grip, target, 0.0)[:3]
    z = max(target[2], clear_z)
    if grip[2] < z - 0.02:
        return move(grip, np.array([grip[0], grip[1], z + 0.01]), 0.0)[:3]
    return move(grip, np.array([target[0], target[1], z]), 0.0)[:3]


def _carry(
    scene: Scene,
    obj: str,
    dest: str,
    predicate: str,
    grip: np.ndarray,
    pts: np.ndarray,
    supported: bool,
    rotation: np.ndarray,
) -> np.ndarray:
    """``obj`` is between the fingers: once they have closed, carry it over ``dest`` and let go there."""
    turn = rotation_action(rotation, scene.hand_yaw())
    if supported and scene.closing_speed() > SETTLED_FINGERS:  # still closing: squeeze before lifting
        return _action(move(grip, grip, CLOSE)[:3], turn, CLOSE)
    centre_xy, release_z, tolerance = _destination(scene, dest, predicate, obj)
    obj_xy = scene.data.xpos[scene.body[obj]][:2]
    bottom = float(pts[:, 2].min())
    hang = grip[2] - bottom  # how far the object reaches below the hand
    target_xy = centre_xy + (grip[:2] - obj_xy)
    off = float(np.linalg.norm(target_xy - grip[:2]))
    allowed = tolerance + FUNNEL * max(bottom - release_z, 0.0)
    if off > allowed:
        clear = scene.obstacle_top(grip, np.array([*target_xy, 0.0]), {obj}, 0.06) + CLEARANCE + hang
        z = max(clear, release_z + hang)
        if grip[2] < z - 0.02 and off > 2 * allowed:
            # straight up, gently while it still touches where it stood (a jerk pulls it out of the fingers)
            lift = move(grip, np.array([grip[0], grip[1], z + 0.01]), CLOSE)[:3]
            return _action(np.clip(lift, -0.4, 0.4) if supported else lift, turn, CLOSE)
        return _action(move(grip, np.array([*target_xy, z]), CLOSE)[:3], turn, CLOSE)
    # Lower to a little below the release height, and let go there, or once it rests on something
    # near it, still pressing down (holding still instead, the hand bobs up as it stops, the object
    # lifts off and the next step would close again).
    lower = move(grip, np.array([*target_xy, release_z + hang - 0.01]), CLOSE)[:3]
    if bottom - release_z < 0.005 or (supported and bottom - release_z < 0.03):
        return _action(lower, turn, OPEN)
    return _action(lower, turn, CLOSE)
