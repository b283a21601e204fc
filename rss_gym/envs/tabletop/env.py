"""TabletopEnv: the Fetch robot at a table, a suite of language-specified tasks."""

from __future__ import annotations

import zlib
from functools import cache
from typing import Any

import cv2
import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from rss_gym.envs.renderers import open_renderer
from rss_gym.envs.skills import Fingers
from rss_gym.envs.tabletop import conditions
from rss_gym.envs.tabletop.expert import TabletopExpert
from rss_gym.envs.tabletop.layout import Layout, sample_layout
from rss_gym.envs.tabletop.scene import TABLE_TOP, catalogue, object_spec, scene_model
from rss_gym.instruction_space import instruction_space
from rss_gym.tasks import Task, find_task
from rss_gym.tasks import suite as get_suite
from rss_gym.tasks import suites as all_suites
from rss_gym.tasks.catalog import ROLE_OBJECTS

OBS_MODES = ("state", "pixels", "state+pixels")
REWARD_TYPES = ("sparse", "dense")
SPLITS = ("all", "train", "heldout")
# agentview faces the robot from across the table, as LIBERO's; wrist is the eye-in-hand camera
CAMERAS = ("agentview", "sideview", "wrist")

N_SUBSTEPS = 10  # physics steps of 4 ms per env step: 25 Hz control, as gymnasium-robotics Fetch
SUPERSAMPLE = 2  # the observation's cameras render at this multiple of image_size, then average down
MAX_DELTA = 0.05  # metres of end-effector motion per unit of action, as Fetch
DOWN_QUAT = np.array([1.0, 0.0, 1.0, 0.0]) / np.sqrt(2.0)  # gripper pointing down
_ROBOT_INIT_QPOS = {"robot0:slide0": 0.405, "robot0:slide1": 0.48, "robot0:slide2": 0.0}
_GRIPPER_HOME_OFFSET = np.array([-0.498, 0.005, -0.431 + 0.2])
# The state vector's objects, buttons and zones: the whole catalogue and every suite's zones, so
# that all suites share one observation layout.
STATE_OBJECTS = tuple(catalogue()["objects"])
STATE_BUTTONS = tuple(n for n in STATE_OBJECTS if object_spec(n).kind == "button")
STATE_ZONES = tuple(sorted({z for name in all_suites() for z in get_suite(name).zones}))


@cache
def state_layout() -> dict[str, slice]:
    """The state vector's named slices, one layout for every suite: each catalogue object and each
    zone of the family has its place, so that one policy can read every suite (as the paper's
    policies, trained on the four LIBERO suites together). An object or zone absent from the
    episode reads as zeros."""
    sizes = {"grip_pos": 3, "grip_quat": 4, "grip_vel": 3, "finger_width": 1}
    sizes.update({f"{n}_pose": 7 for n in STATE_OBJECTS})
    sizes.update({f"{n}_on": 1 for n in STATE_BUTTONS})
    sizes.update({f"{z}_pos": 3 for z in STATE_ZONES})
    # Where each object and zone is relative to the gripper: what a policy has to aim by.
    sizes.update({f"{n}_rel": 3 for n in [*STATE_OBJECTS, *STATE_ZONES]})
    return _slices(sizes)


#: The robot's own state (``object_states=False``): what a VLA reads besides its cameras. The grip
#: site's position, the hand's quaternion (w x y z) and velocity, the fingers' opening and how
#: fast it changes; no object or zone.
PROPRIO_LAYOUT = {"grip_pos": slice(0, 3), "grip_quat": slice(3, 7), "grip_vel": slice(7, 10),
                  "finger_width": slice(10, 11), "finger_vel": slice(11, 12)}  # fmt: skip


def _slices(sizes: dict[str, int]) -> dict[str, slice]:
    out, i = {}, 0
    for key, size in sizes.items():
        out[key] = slice(i, i + size)
        i += size
    return out


def state_slots() -> list[list[int]]:
    """The state's entities for an object-centric policy (``PolicyConfig(slots=...)``): one row of
    state indices per catalogue object (its pose, then its position relative to the gripper) and
    per zone (position, relative position, then -1: padding that reads as 0)."""
    lay = state_layout()

    def entries(key: str) -> list[int]:
        return list(range(lay[key].start, lay[key].stop))

    rows = [entries(f"{n}_pose") + entries(f"{n}_rel") for n in STATE_OBJECTS]
    for z in STATE_ZONES:
        row = entries(f"{z}_pos") + entries(f"{z}_rel")
        rows.append(row + [-1] * (len(rows[0]) - len(row)))
    return rows


class TabletopEnv(gym.Env):
    """A Tabletop suite: one MuJoCo scene, ten tasks told apart by the instruction.

    Observations are a dict: ``"instruction"`` (the task's canonical instruction), ``"state"``
    (float32, see :attr:`state_layout`) and, with ``obs_mode="pixels"`` or ``"state+pixels"``,
    ``"image"`` (uint8, HxWx3, from ``camera``) and with ``wrist_camera=True`` also
    ``"wrist_image"``, from the eye-in-hand camera (LIBERO-style policies read both), each rendered
    at ``image_size`` (only the cameras the observation holds are rendered). With
    ``object_states=False`` the state is the robot's own (:data:`PROPRIO_LAYOUT`): with
    ``obs_mode="state+pixels"`` and ``wrist_camera=True`` the observation is what a LIBERO VLA
    receives (two cameras, proprioception, the instruction) and holds no object or zone
    coordinates. Actions are ``[dx, dy, dz, gripper]`` in [-1, 1]: end-effector
    motion of up to 5 cm per step and the gripper opening (+1 opens, -1 closes).

    ``task`` fixes the task (index, id or instruction); by default each reset samples one from
    ``split``. ``reset(options={"task": ..., "init_state": k})`` picks the task and its k-th fixed
    initial state, which depends only on (suite, task, k), like LIBERO's init files.

    >>> import gymnasium as gym, rss_gym
    >>> env = gym.make("rss_gym/TabletopGoal-v0", task=0)
    >>> obs, info = env.reset(seed=0)
    >>> obs["instruction"]
    'put the red cube on the plate'
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 25}
    supports_task_split = True  # reset(options={"split": ...}) samples a task of that split

    def __init__(
        self,
        suite: str = "goal",
        task: int | str | None = None,
        split: str = "all",
        obs_mode: str = "state",
        reward_type: str = "sparse",
        image_size: int | tuple[int, int] = 128,
        camera: str = "agentview",
        render_mode: str | None = None,
        render_size: tuple[int, int] = (256, 256),
        wrist_camera: bool = False,
        object_states: bool = True,
    ):
        self.suite = get_suite(suite)
        if obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {obs_mode!r}; valid obs modes: {list(OBS_MODES)}")
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"unknown reward_type {reward_type!r}; valid reward types: {list(REWARD_TYPES)}")
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; valid splits: {list(SPLITS)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: {self.metadata['render_modes']}")
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}; valid cameras: {list(CAMERAS)}")
        self.obs_mode, self.reward_type, self.render_mode, self.camera = obs_mode, reward_type, render_mode, camera
        self.wrist_camera = bool(wrist_camera)
        if not isinstance(object_states, bool):
            raise ValueError(f"object_states must be True or False, got {object_states!r}")
        self.object_states = object_states
        self.image_size = (image_size, image_size) if isinstance(image_size, int) else tuple(image_size)
        self.render_size = tuple(render_size)
        self.fixed_task = find_task(self.suite.name, task) if task is not None else None
        self.task_pool = [t for t in self.suite.tasks if split == "all" or t.split == split]

        self.object_names = list(self.suite.objects)
        self.model = scene_model(self.object_names, self.suite.zones)
        self.data = mujoco.MjData(self.model)
        self._ids(self.model)
        mocap_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "robot0:mocap")
        self.model.geom_rgba[self.model.geom_bodyid == mocap_body, 3] = 0.0  # hide the mocap markers
        self._home = self._settle_robot()

        self.state_layout = dict(
            state_layout() if object_states else PROPRIO_LAYOUT
        )  # a copy: the cached one is shared
        n_state = max(s.stop for s in self.state_layout.values())
        obs_spaces: dict[str, spaces.Space] = {"instruction": instruction_space()}
        if "state" in obs_mode:
            obs_spaces["state"] = spaces.Box(-np.inf, np.inf, (n_state,), np.float32)
        if "pixels" in obs_mode:
            obs_spaces["image"] = spaces.Box(0, 255, (*self.image_size, 3), np.uint8)
            if self.wrist_camera:
                obs_spaces["wrist_image"] = spaces.Box(0, 255, (*self.image_size, 3), np.uint8)
        self.observation_space = spaces.Dict(obs_spaces)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)

        self.task: Task = self.fixed_task or self.task_pool[0]
        self.layout: Layout | None = None
        self._buttons_on: dict[str, bool] = {}
        self._prev_grip = np.zeros(3)
        self._image_renderer: mujoco.Renderer | None = None  # render()'s, at render_size
        self._obs_renderer: mujoco.Renderer | None = None  # the observation's cameras', at image_size
        self._viewer = None

    # ---- scene access -------------------------------------------------------------------

    def _ids(self, m: mujoco.MjModel) -> None:
        name2id = mujoco.mj_name2id
        self._body = {n: name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in self.object_names}
        self._joint_qpos = {}
        for n in self.object_names:
            if object_spec(n).graspable:
                self._joint_qpos[n] = m.jnt_qposadr[name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{n}:joint")]
        self._geoms = {n: np.flatnonzero(m.geom_bodyid == self._body[n]) for n in self.object_names}
        self._cap_body = {
            n: name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{n}:cap")
            for n in self.object_names
            if object_spec(n).kind == "button"
        }
        self._light_geom = {n: name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{n}:light") for n in self._cap_body}
        self._grip_site = name2id(m, mujoco.mjtObj.mjOBJ_SITE, "robot0:grip")
        self._gripper_body = name2id(m, mujoco.mjtObj.mjOBJ_BODY, "robot0:gripper_link")
        self.fingers = Fingers(m)
        # The state's zone rows: the suite's zones in their place, the others zeros.
        self._zone_rows = np.array([i for i, z in enumerate(STATE_ZONES) if z in self.suite.zones], dtype=int)
        self._zones = np.zeros((len(STATE_ZONES), 3))
        for i in self._zone_rows:
            self._zones[i] = [*self.zone_xy(STATE_ZONES[i]), TABLE_TOP]
        self._table_rows = self._table_bodies = np.zeros(0, dtype=int)

    def _settle_robot(self) -> dict[str, np.ndarray]:
        """Move the arm to its home pose above the table once; every reset restores this state."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        for name, value in _ROBOT_INIT_QPOS.items():
            d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
        # Weld the gripper to the mocap body with no offset (as gymnasium-robotics' reset_mocap_welds).
        for i in range(m.neq):
            if m.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
                m.eq_data[i, :7] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        mujoco.mj_forward(m, d)
        d.mocap_pos[0] = _GRIPPER_HOME_OFFSET + d.site_xpos[self._grip_site]
        d.mocap_quat[0] = DOWN_QUAT
        mujoco.mj_step(m, d, nstep=10 * N_SUBSTEPS)
        return {"qpos": d.qpos.copy(), "qvel": d.qvel.copy(), "mocap_pos": d.mocap_pos.copy(), "ctrl": d.ctrl.copy()}

    def pos(self, name: str) -> np.ndarray:
        """World position of a scene object (a button's is its cap's)."""
        body = self._cap_body.get(name, self._body[name])
        return self.data.xpos[body]

    def grip_pos(self) -> np.ndarray:
        return self.data.site_xpos[self._grip_site]

    def finger_width(self) -> float:
        return self.fingers.width(self.data)

    def grip_displacement(self) -> np.ndarray:
        """How far the hand moved in the last step (m; the state's velocity times the step's duration)."""
        return self.grip_pos() - self._prev_grip

    def holds(self, name: str) -> bool:
        """Whether the object ``name`` sits in the hand: both fingers touch it."""
        return self.fingers.touch(self.data, self._body[name])

    def carrying(self, name: str) -> bool:
        """Whether ``name`` sits firmly in the hand (:meth:`Fingers.carrying`): it is off the table top
        or the fingers have closed on it."""
        lifted = self.pos(name)[2] > TABLE_TOP + object_spec(name).rest_height + 0.01
        return self.fingers.carrying(self.data, self._body[name], lifted)

    def clearance(self, radius: float = 0.1, margin: float = 0.03) -> float:
        """The height that clears every object standing within ``radius`` of the hand in xy (the
        highest top there, plus ``margin``); the table's height plus ``margin`` when none does."""
        grip, top = self.grip_pos(), TABLE_TOP
        for name in self.layout.xy if self.layout else ():
            p, spec = self.pos(name), object_spec(name)
            if np.linalg.norm(p[:2] - grip[:2]) < radius + spec.half_extent:
                top = max(
                    top, p[2] - spec.rest_height + spec.top_height if spec.graspable else TABLE_TOP + spec.top_height
                )
        return top + margin

    def zone_xy(self, name: str) -> np.ndarray:
        return np.asarray(self.suite.zones[name])

    def button_on(self, name: str) -> bool:
        return self._buttons_on.get(name, False)

    def distractors(self) -> tuple[str, ...]:
        """Phrases naming the objects on the table that the task does not involve ("the green can").

        A look-alike of the task's object is left out: naming it would name the object itself.
        """
        involved = {n for b in self._bound_steps() for n in (b[1].object, b[1].destination) if n}
        named = set()  # (noun, colour) of every object the instruction names, references included
        for step in self.task.steps:
            stack = [step.object, step.destination]
            while stack:
                ref = stack.pop()
                if ref is not None:
                    named.add((ref.noun, ref.attributes[0] if ref.attributes else None))
                    stack += [ref.reference, ref.reference2]
        out = []
        for name in self.layout.xy if self.layout else ():
            spec = object_spec(name)
            color = spec.color if spec.graspable else None
            if name in involved or name in ROLE_OBJECTS.values() or (spec.kind, color) in named:
                continue
            out.append(f"the {color} {spec.kind}" if color else f"the {spec.kind}")
        return tuple(out)

    def body_name(self, role: str) -> str:
        """The scene object that plays ``role`` (``target`` / ``other``) in this episode."""
        return self.layout.roles.get(role, role) if self.layout else role

    def make_expert(self, noise: float = 0.0, seed: int | None = None) -> TabletopExpert:
        """This env's scripted expert (what ``rss_gym.expert(env)`` returns)."""
        return TabletopExpert(self, noise=noise, seed=seed)

    # ---- observation ----------------------------------------------------------------------

    @property
    def task_description(self) -> str:
        """The current task's canonical instruction, as a string (what LeRobot's env tooling reads)."""
        return self.task.instruction

    def state_slots(self) -> list[list[int]]:
        """The state's entities for an object-centric policy: see :func:`state_slots`."""
        if not self.object_states:
            raise ValueError("a robot-only state (object_states=False) has no entities to point at")
        return state_slots()

    def _state(self) -> np.ndarray:
        d = self.data
        grip = d.site_xpos[self._grip_site]
        vel = (grip - self._prev_grip) / (N_SUBSTEPS * self.model.opt.timestep)
        if not self.object_states:
            parts = [grip, d.xquat[self._gripper_body], vel, [self.finger_width(), d.qvel[self.fingers.dofs].sum()]]
            return np.concatenate([np.asarray(p, dtype=np.float64).ravel() for p in parts]).astype(np.float32)
        rows, bodies = self._table_rows, self._table_bodies  # the objects on the table this episode
        pose = np.zeros((len(STATE_OBJECTS), 7))
        pose[rows, :3], pose[rows, 3:] = d.xpos[bodies], d.xquat[bodies]
        rel = np.zeros((len(STATE_OBJECTS), 3))
        rel[rows] = d.xpos[bodies] - grip
        buttons = [float(self._buttons_on.get(n, False)) for n in STATE_BUTTONS]
        zone_rel = np.zeros((len(STATE_ZONES), 3))
        zone_rel[self._zone_rows] = self._zones[self._zone_rows] - grip
        parts = [
            grip,
            d.xquat[self._gripper_body],
            vel,
            [self.finger_width()],
            pose,
            buttons,
            self._zones,
            rel,
            zone_rel,
        ]
        return np.concatenate([np.asarray(p, dtype=np.float64).ravel() for p in parts]).astype(np.float32)

    def dataset_obs(self) -> dict[str, np.ndarray]:
        """The robot's state under robomimic's (robosuite's) low-dimensional keys, which rss-gym's
        demonstrations record beside the observation: ``robot0_eef_pos`` (3), ``robot0_eef_quat``
        (x y z w, robosuite's order), ``robot0_gripper_qpos`` and ``robot0_gripper_qvel`` (the two
        fingers)."""
        d = self.data
        w, x, y, z = d.xquat[self._gripper_body]
        return {
            "robot0_eef_pos": d.site_xpos[self._grip_site].copy(),
            "robot0_eef_quat": np.array([x, y, z, w]),
            "robot0_gripper_qpos": d.qpos[self.fingers.qpos].copy(),
            "robot0_gripper_qvel": d.qvel[self.fingers.dofs].copy(),
        }

    def _image(self, camera: str | None = None) -> np.ndarray:
        """A camera's image at ``image_size``: rendered at twice the size without multisampling and
        averaged down 2x2 (supersampling). On a software renderer (Mesa's llvmpipe) MuJoCo's
        default 4x multisampling costs a fixed ~8 ms per frame, whatever the size; this costs a
        third of that and smooths edges as much."""
        h, w = self.image_size
        if self._obs_renderer is None:
            factor = (
                SUPERSAMPLE
                if SUPERSAMPLE * max(h, w) <= min(self.model.vis.global_.offwidth, self.model.vis.global_.offheight)
                else 1
            )
            samples = self.model.vis.quality.offsamples
            self.model.vis.quality.offsamples = 0  # read once, when the renderer's context is made
            try:
                self._obs_renderer = open_renderer(self.model, factor * h, factor * w)
            finally:
                self.model.vis.quality.offsamples = samples
        self._obs_renderer.update_scene(self.data, camera=camera or self.camera)
        frame = self._obs_renderer.render()
        if frame.shape[:2] != (h, w):
            frame = cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA)
        return frame

    def _obs(self) -> dict[str, Any]:
        obs: dict[str, Any] = {"instruction": self.task.instruction}
        if "state" in self.obs_mode:
            obs["state"] = self._state()
        if "pixels" in self.obs_mode:
            obs["image"] = self._image()
            if self.wrist_camera:
                obs["wrist_image"] = self._image("wrist")
        return obs

    def _info(self, success: bool) -> dict[str, Any]:
        return {
            "is_success": success,
            "task_id": self.task.id,
            "task_index": self.task.index,
            "intent": self.task.intent,
        }

    # ---- reset / step -----------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        if options.get("task") is not None:
            self.task = find_task(self.suite.name, options["task"])
        elif options.get("split") is not None:
            split = options["split"]
            if split not in SPLITS:
                raise ValueError(f"unknown split {split!r}; valid splits: {list(SPLITS)}")
            pool = [t for t in self.suite.tasks if split == "all" or t.split == split]
            self.task = pool[int(self.np_random.integers(len(pool)))]
        elif self.fixed_task is not None:
            self.task = self.fixed_task
        else:
            self.task = self.task_pool[int(self.np_random.integers(len(self.task_pool)))]
        if options.get("init_state") is not None:
            k = int(options["init_state"])
            if k < 0:
                raise ValueError(f"init_state must be >= 0, got {k}")
            rng = np.random.default_rng([zlib.crc32(self.suite.name.encode()), self.task.index, k])
        else:
            rng = self.np_random
        self.layout = sample_layout(self.task, rng)
        self._table_rows = np.array([i for i, n in enumerate(STATE_OBJECTS) if n in self.layout.xy], dtype=int)
        self._table_bodies = np.array([self._body[STATE_OBJECTS[i]] for i in self._table_rows], dtype=int)
        self._place(self.layout)
        self._prev_grip = self.grip_pos().copy()
        info = self._info(False)
        info["distractors"] = self.distractors()
        info["alternatives"] = tuple(t.instruction for t in self.suite.tasks if t.index != self.task.index)
        return self._obs(), info

    def _place(self, layout: Layout) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self._home["qpos"]
        d.qvel[:] = self._home["qvel"]
        d.mocap_pos[:] = self._home["mocap_pos"]
        d.mocap_quat[0] = DOWN_QUAT
        d.ctrl[:] = self._home["ctrl"]
        for name, xy in layout.xy.items():
            spec = object_spec(name)
            z = TABLE_TOP + spec.rest_height
            if name in layout.stacked_on:
                z += object_spec(layout.stacked_on[name]).top_height
            if name in self._joint_qpos:
                a = self._joint_qpos[name]
                yaw = layout.yaw[name]
                d.qpos[a : a + 7] = [xy[0], xy[1], z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
            else:
                m.body_pos[self._body[name]] = [xy[0], xy[1], TABLE_TOP]
        # Objects not in this layout wait off the table, floating and without contacts, so that
        # they cost the physics nothing.
        park = catalogue()["park"]
        for i, name in enumerate(self.object_names):
            parked = name not in layout.xy
            park_xy = [park["x"], park["y0"] - i * park["dy"]]
            if name in self._joint_qpos:
                m.body_gravcomp[self._body[name]] = 1.0 if parked else 0.0
                m.geom_contype[self._geoms[name]] = 0 if parked else 1
                m.geom_conaffinity[self._geoms[name]] = 0 if parked else 1
            if parked:
                if name in self._joint_qpos:
                    a = self._joint_qpos[name]
                    d.qpos[a : a + 7] = [*park_xy, 0.05, 1.0, 0.0, 0.0, 0.0]
                else:
                    m.body_pos[self._body[name]] = [*park_xy, 0.0]
        self._buttons_on = {n: False for n in self._cap_body}
        for g in self._light_geom.values():
            m.geom_rgba[g] = [0.3, 0.3, 0.3, 1.0]
        mujoco.mj_forward(m, d)
        self._state_before = np.empty(mujoco.mj_stateSize(m, self._STATE_SPEC))
        mujoco.mj_getState(m, d, self._state_before, self._STATE_SPEC)
        self._state_after_step = False

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (4,):
            raise ValueError(f"action must have shape (4,) = [dx, dy, dz, gripper], got shape {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite, got {action}")
        action = np.clip(action, -1.0, 1.0)
        m, d = self.model, self.data
        self._prev_grip = self.grip_pos().copy()
        d.mocap_pos[0] = d.xpos[self._gripper_body] + action[:3] * MAX_DELTA
        d.mocap_quat[0] = DOWN_QUAT
        for i, adr in enumerate(self.fingers.qpos):
            d.ctrl[i] = d.qpos[adr] + action[3]
        # The last substep apart, so that get_state can hand out the state before it: the
        # observation's positions are those MuJoCo computed at the start of that substep.
        mujoco.mj_step(m, d, nstep=N_SUBSTEPS - 1)
        mujoco.mj_getState(m, d, self._state_before, self._STATE_SPEC)
        mujoco.mj_step(m, d)
        self._state_after_step = True
        self._update_buttons()

        done_steps = [conditions.step_done(self, s.verb, b) for s, b in self._bound_steps()]
        success = all(done_steps)
        if self.reward_type == "sparse":
            reward = float(success)
        else:
            reward = float(sum(done_steps))
            if not success:
                i = done_steps.index(False)
                s, b = self._bound_steps()[i]
                reward -= conditions.step_distance(self, s.verb, b)
        if self.render_mode == "human":
            self.render()
        return self._obs(), reward, success, False, self._info(success)

    def _bound_steps(self):
        return [
            (s, type(b)(self.body_name(b.object), b.destination and self.body_name(b.destination)))
            for s, b in zip(self.task.steps, self.task.bindings, strict=True)
        ]

    def bound_steps(self):
        """The task's steps with the scene objects they act on in this episode."""
        return self._bound_steps()

    def _update_buttons(self) -> None:
        for name, cap in self._cap_body.items():
            travel = object_spec(name).dims["travel"]
            depth = self.model.body_pos[cap][2] + self.model.body_pos[self._body[name]][2] - self.data.xpos[cap][2]
            if not self._buttons_on[name] and depth > 0.7 * travel:
                self._buttons_on[name] = True
                self.model.geom_rgba[self._light_geom[name]] = [0.2, 1.0, 0.2, 1.0]

    # ---- state save / restore (robomimic's ``states``) ----------------------------------------

    _STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION

    def get_state(self) -> np.ndarray:
        """The episode's full simulator state as one flat float64 vector, as robomimic's ``states``.

        It holds MuJoCo's integration state (time, qpos, qvel, controls, mocap targets, ...) as it
        was before the last physics substep (the observation's positions are those MuJoCo computed
        at the start of that substep), the buttons' on-flags and the previous gripper position (the
        observation's velocity). :meth:`set_state` restores it, to the same observation bit for
        bit, in an env reset to the same task and initial state, which fix what the state does not
        hold (where the static objects stand, which objects are parked off the table).
        """
        buttons = [float(self._buttons_on[n]) for n in sorted(self._buttons_on)]
        return np.concatenate([[float(self._state_after_step)], self._state_before, buttons, self._prev_grip])

    def set_state(self, state: np.ndarray) -> dict[str, Any]:
        """Restore a :meth:`get_state` vector; returns the observation there."""
        state = np.asarray(state, dtype=np.float64)
        n = mujoco.mj_stateSize(self.model, self._STATE_SPEC)
        expected = 1 + n + len(self._buttons_on) + 3
        if state.shape != (expected,):
            raise ValueError(f"a {self.suite.name} state has {expected} numbers, got shape {state.shape}")
        self._state_before = state[1 : 1 + n].copy()
        mujoco.mj_setState(self.model, self.data, self._state_before, self._STATE_SPEC)
        self._state_after_step = bool(state[0])
        if self._state_after_step:
            mujoco.mj_step(self.model, self.data)  # the last substep, as step() ran it
        else:
            mujoco.mj_forward(self.model, self.data)
        for i, name in enumerate(sorted(self._buttons_on)):
            self._buttons_on[name] = bool(state[1 + n + i] > 0.5)
            lit = [0.2, 1.0, 0.2, 1.0] if self._buttons_on[name] else [0.3, 0.3, 0.3, 1.0]
            self.model.geom_rgba[self._light_geom[name]] = lit
        self._prev_grip = state[-3:].copy()
        return self._obs()

    # ---- rendering ------------------------------------------------------------------------

    def render(self):
        if self.render_mode == "rgb_array":
            if self._image_renderer is None:
                h, w = self.render_size
                self._image_renderer = open_renderer(self.model, h, w)
            self._image_renderer.update_scene(self.data, camera=self.camera)
            return self._image_renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

                self._viewer = MujocoRenderer(self.model, self.data, camera_name=self.camera)
            return self._viewer.render("human")
        return None

    def close(self):
        for name in ("_image_renderer", "_obs_renderer"):
            renderer = getattr(self, name)
            if renderer is not None:
                renderer.close()
                setattr(self, name, None)
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
