"""LiberoEnv: a LIBERO suite (hf-libero's robosuite tasks), the instruction in the observation."""

from __future__ import annotations

import contextlib
import os
import threading
import zlib
from collections.abc import Iterator, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rss_gym.envs.libero.expert import LIBERO_EXPERT_REVISION, LiberoExpert
from rss_gym.envs.libero.object_state import ObjectLayout, object_layout, object_state_suites, read_object_state
from rss_gym.envs.libero.offline_import import import_libero
from rss_gym.envs.libero.suites import LiberoTask, check_suite, init_states, suite_tasks
from rss_gym.envs.task_choice import task_index
from rss_gym.instruction_space import instruction_space, sanitize_instruction
from rss_gym.language import parse_instruction

OBS_MODES = ("state", "pixels", "state+pixels")
# The field's wait after an initial state is set (openpi's and LeRobot's LIBERO evaluations):
# objects settle while the arm holds still with the gripper open.
WAIT_STEPS = 10
NO_OP = np.array([0, 0, 0, 0, 0, 0, -1], dtype=np.float64)
#: the 8-D proprioception every LIBERO VLA reads (openpi's LIBERO example, LeRobot's processor)
PROPRIO_LAYOUT = {"eef_pos": slice(0, 3), "eef_axis_angle": slice(3, 6), "gripper_qpos": slice(6, 8)}
AGENTVIEW, WRIST = "agentview", "robot0_eye_in_hand"
_GLOBAL_NUMPY = threading.Lock()


@contextlib.contextmanager
def seeded_global_numpy(seed: int) -> Iterator[None]:
    """numpy's global generator seeded with ``seed``, and put back as it was afterwards. LIBERO
    places its scenes with it (when an env is built and at each reset); one env at a time, as
    the envs of a process may reset in parallel threads."""
    with _GLOBAL_NUMPY:
        state = np.random.get_state()
        try:
            np.random.seed(seed)
            yield
        finally:
            np.random.set_state(state)


class LiberoEnv(gym.Env):
    """A LIBERO suite: ``"libero_spatial"``, ``"libero_object"``, ``"libero_goal"``, ``"libero_10"``
    or ``"libero_90"``, with LIBERO's own tasks, initial states and success predicate.

    Observation: ``"instruction"`` (the task's LIBERO language), and by ``obs_mode``
    (``"state"``, ``"pixels"``, ``"state+pixels"``) ``"state"``: float32, end-effector position
    (3), its orientation as an axis-angle (3) and the two finger joints (2), as openpi's and
    LeRobot's LIBERO evaluations build it (:data:`PROPRIO_LAYOUT`); with ``object_states=True``
    followed by every movable object's position and quaternion and each fixture's pose and joints
    of the suite's tasks (``object_states=["libero_object", "libero_spatial"]``: of these suites'
    tasks, one layout for a policy trained on both; ``state_layout`` names the slices,
    ``state_slots()`` groups them by object, :mod:`rss_gym.envs.libero.object_state`); ``"image"``
    (agentview) and with ``wrist_camera=True`` ``"wrist_image"`` (eye-in-hand), uint8
    ``image_size`` RGB, turned 180 degrees as LeRobot and openpi turn them (``[::-1, ::-1]``).
    Without pixels the scene has no offscreen renderer at all.

    Action: 7-D in [-1, 1], LIBERO's OSC_POSE at 20 Hz (delta position, delta axis-angle, gripper:
    -1 opens, +1 closes). ``reset(options={"task": t, "init_state": k})`` picks the task (index,
    name or language) and the k-th of its shipped initial states; by default ``task`` (else one
    drawn by the seed) and an initial state drawn by the seed. ``reset(options={"task": t,
    "placement": k})`` instead places the scene anew with LIBERO's own placement sampler (as its
    initial states were made), draw k of a seed of (suite, task, k): scenes apart from the
    shipped states, which evaluations use (rss-gym's demonstrations start from these). After the state is set the arm
    waits :data:`WAIT_STEPS` steps with ``[0, 0, 0, 0, 0, 0, -1]`` inside ``reset``, as the field's
    evaluations do. The fixtures' placement, which LIBERO draws from numpy's global generator
    at each reset and the initial states do not hold, is drawn from a seed of (suite, task,
    initial state), so an initial state is the same scene every time (numpy's global state is
    left as it was). ``info["is_success"]`` is LIBERO's own success predicate, and the episode
    ends there. ``assets`` names LIBERO's asset folder (else ``$RSS_GYM_LIBERO_ASSETS``, hf-libero's
    own or the ``libero`` extra's asset packages).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}
    expert_revision = LIBERO_EXPERT_REVISION  # what demonstration caches and benchmark runs check

    def __init__(
        self,
        suite: str = "libero_goal",
        task: int | str | None = None,
        obs_mode: str = "state",
        image_size: int | tuple[int, int] = 128,
        wrist_camera: bool = False,
        object_states: bool | str | Sequence[str] = False,
        assets: str | os.PathLike | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (256, 256),
    ):
        self.suite = check_suite(suite)
        if obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {obs_mode!r}; valid obs modes: {list(OBS_MODES)}")
        if object_states and "state" not in obs_mode:
            raise ValueError(
                f"object_states=True extends 'state', which obs_mode {obs_mode!r} has not; use 'state' or 'state+pixels'"
            )
        layout_suites = object_state_suites(self.suite, object_states)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: {self.metadata['render_modes']}")
        import_libero(assets)
        self.tasks: tuple[LiberoTask, ...] = suite_tasks(suite)
        self.obs_mode, self.render_mode, self.render_size = obs_mode, render_mode, tuple(render_size)
        self.image_size = (image_size, image_size) if isinstance(image_size, int) else tuple(image_size)
        self.cameras = ((AGENTVIEW, WRIST) if wrist_camera else (AGENTVIEW,)) if "pixels" in obs_mode else ()
        self.fixed_task = None if task is None else self._task_index(task)

        self.objects: ObjectLayout | None = object_layout(layout_suites) if layout_suites else None
        self.state_layout = dict(PROPRIO_LAYOUT)
        if self.objects is not None:
            self.state_layout.update({k: slice(8 + s.start, 8 + s.stop) for k, s in self.objects.slices.items()})
        obs_spaces: dict[str, spaces.Space] = {"instruction": instruction_space()}
        if "state" in obs_mode:
            size = 8 + (self.objects.size if self.objects is not None else 0)
            obs_spaces["state"] = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        for key, camera in (("image", AGENTVIEW), ("wrist_image", WRIST)):
            if camera in self.cameras:
                obs_spaces[key] = spaces.Box(0, 255, (*self.image_size, 3), np.uint8)
        self.observation_space = spaces.Dict(obs_spaces)
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float32)

        self.task = self.tasks[self.fixed_task or 0]
        self.instruction = self._instruction(self.task)
        self.init_state: int | None = None
        self.placement: int | None = None  # the placement draw of the episode, when not a shipped state
        self._libero = None  # hf-libero's ControlEnv of self.task, made at the first reset
        self._raw: dict = {}  # robosuite's last observation
        self._libero_task: LiberoTask | None = None
        self._built_from_zero = False  # whether the scene is the one built from seed 0 (see _reset_libero)
        self._renders = bool(self.cameras) or render_mode is not None
        self._render_thread: int | None = None  # the thread whose EGL context renders the scene

    @property
    def task_names(self) -> list[str]:
        """The tasks ``reset(options={"task": i})`` chooses from: LIBERO's task names."""
        return [t.name for t in self.tasks]

    @property
    def task_description(self) -> str:
        """The current task as a string, as LeRobot's env tooling reads it."""
        return self.instruction

    def init_state_count(self, task: int | str | None = None) -> int:
        """How many initial states LIBERO ships for ``task`` (default: the current one)."""
        return len(
            init_states(self.tasks[self._task_index(task) if task is not None else self.task.index].init_states_file)
        )

    def _task_index(self, task: int | str) -> int:
        if isinstance(task, str) and task not in self.task_names:
            # LIBERO-90 says some instructions in several scenes: a language names a task only if it is one
            named = [t.name for t in self.tasks if task in (t.language, t.bddl_language)]
            if len(named) > 1:
                raise ValueError(f"{self.suite} task {task!r} is ambiguous: it is the instruction of {named}; name one")
        return task_index(task, {t.name: [t.language, t.bddl_language] for t in self.tasks}, self.suite)

    def _instruction(self, task: LiberoTask) -> str:
        return sanitize_instruction(task.language, self.observation_space["instruction"])

    def _make_libero(self, task: LiberoTask):
        """hf-libero's env of ``task``: robosuite's, with an offscreen renderer only for cameras or
        rendering, soft resets (see :meth:`_reset_libero`) and no done of its own (the TimeLimit
        of the registration ends episodes)."""
        from libero.libero.envs.env_wrapper import ControlEnv

        height, width = self.image_size
        return ControlEnv(
            bddl_file_name=str(task.bddl_file),
            use_camera_obs=bool(self.cameras),
            has_offscreen_renderer=self._renders,
            camera_names=list(self.cameras) or [AGENTVIEW],
            camera_heights=height,
            camera_widths=width,
            ignore_done=True,
            hard_reset=False,
        )

    def state_slots(self) -> list[list[int]]:
        """Each object's and fixture's entries in the state (-1 pads), for a policy's pointer; an
        env without object states has none."""
        return self.objects.slots(8) if self.objects is not None else []

    def _reset_libero(self, task: LiberoTask, k: int, placement: bool = False) -> dict:
        """Start initial state ``k`` of ``task`` (with ``placement``: LIBERO's placement draw k)
        and wait: robosuite's observation after the wait."""
        camera_obs = [f"{c}_image" for c in self.cameras]
        draw = f"{self.suite}/{task.name}/placement{k}" if placement else f"{self.suite}/{task.name}/{k}"
        # A shipped state sets every object itself, in the scene built from seed 0 (the fixtures,
        # which have no joints, stand where the build put them).
        if (
            self._libero_task != task
            or (not placement and not self._built_from_zero)
            or (self._renders and self._render_thread != threading.get_ident())
        ):
            self.close()
            with seeded_global_numpy(0):
                self._libero, self._libero_task = self._make_libero(task), task
            self._built_from_zero = True
            self._render_thread = threading.get_ident()
        env, robosuite_env = self._libero, self._libero.env
        for name in camera_obs:  # rendered only for the last wait step: the other steps' images are not seen
            robosuite_env.modify_observable(name, "enabled", False)
        with seeded_global_numpy(zlib.crc32(draw.encode())):
            # A placement draw rebuilds the scene (a hard reset): a soft one places objects that
            # stand on a fixture against stale site positions (a bowl "on the stove" lands off
            # the table), where a hard reset places them as LIBERO made its initial states.
            robosuite_env.hard_reset = placement
            try:
                env.reset()
            finally:
                robosuite_env.hard_reset = False
        if placement:
            self._built_from_zero = False
        # A soft reset keeps the gripper's last command, a hard one builds the gripper anew: without
        # this the same initial state settles differently after an episode that closed the gripper.
        for robot in env.robots:
            robot.gripper.current_action = np.zeros(robot.gripper.dof)
        if not placement:
            env.set_init_state(init_states(task.init_states_file)[k])
        for step in range(WAIT_STEPS):
            if step == WAIT_STEPS - 1 and camera_obs:
                clock = robosuite_env._observables["robot0_eef_pos"]
                for name in camera_obs:
                    robosuite_env.modify_observable(name, "enabled", True)
                    # re-enabling restarts an observable's sampling clock: give it the clock the
                    # others kept, so the images are sampled when they would have been all along
                    camera = robosuite_env._observables[name]
                    camera._time_since_last_sample, camera._sampled = clock._time_since_last_sample, clock._sampled
            raw, _, _, _ = env.step(NO_OP)
        return raw

    def dataset_obs(self) -> dict[str, np.ndarray]:
        """The proprioception of the last observation under LIBERO's own dataset keys (its
        ``scripts/create_dataset.py``): ``gripper_states`` (2), ``joint_states`` (7),
        ``ee_states`` (end-effector position and axis-angle, 6), ``ee_pos`` and ``ee_ori``; what
        rss-gym's demonstrations of LIBERO record beside the state, so that LIBERO's loaders and
        its policies' configs find the keys they read."""
        from robosuite.utils.transform_utils import quat2axisangle

        raw = self._raw
        ee = np.concatenate([raw["robot0_eef_pos"], quat2axisangle(np.array(raw["robot0_eef_quat"]))])
        return {
            "gripper_states": np.asarray(raw["robot0_gripper_qpos"], dtype=np.float64),
            "joint_states": np.asarray(raw["robot0_joint_pos"], dtype=np.float64),
            "ee_states": ee,
            "ee_pos": ee[:3],
            "ee_ori": ee[3:],
        }

    def get_state(self) -> np.ndarray:
        """The simulator's flattened MuJoCo state (what LIBERO's datasets and initial states hold)."""
        if self._libero is None:
            raise gym.error.ResetNeeded("call reset() before get_state()")
        return np.asarray(self._libero.env.sim.get_state().flatten(), dtype=np.float64)

    def set_state(self, state: np.ndarray) -> dict[str, Any]:
        """Restore a :meth:`get_state` vector (of the current task's scene); returns the observation there."""
        if self._libero is None:
            raise gym.error.ResetNeeded("call reset() before set_state()")
        self._check_render_thread()
        sim = self._libero.env.sim
        sim.set_state_from_flattened(np.asarray(state, dtype=np.float64))
        sim.forward()
        return self._obs(self._libero.env._get_observations(force_update=True))

    def _obs(self, raw: dict) -> dict[str, Any]:
        from robosuite.utils.transform_utils import quat2axisangle

        self._raw = raw
        obs: dict[str, Any] = {"instruction": self.instruction}
        if "state" in self.obs_mode:
            proprio = [
                raw["robot0_eef_pos"],
                quat2axisangle(np.array(raw["robot0_eef_quat"])),
                raw["robot0_gripper_qpos"],
            ]
            if self.objects is not None:
                proprio.append(read_object_state(self.objects, raw, self._libero.env))
            obs["state"] = np.concatenate(proprio).astype(np.float32)
        for key, camera in (("image", AGENTVIEW), ("wrist_image", WRIST)):
            if camera in self.cameras:
                obs[key] = np.ascontiguousarray(raw[f"{camera}_image"][::-1, ::-1])
        return obs

    def _info(self, success: bool) -> dict[str, Any]:
        return {
            "is_success": success,
            "task_id": f"{self.suite}/{self.task.name}",
            "task_index": self.task.index,
            "init_state": self.init_state,
            "placement": self.placement,
            "bddl_instruction": self.task.bddl_language,
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        if options.get("task") is not None:
            i = self._task_index(options["task"])
        elif self.fixed_task is not None:
            i = self.fixed_task
        else:
            i = int(self.np_random.integers(len(self.tasks)))
        self.task = self.tasks[i]
        n = self.init_state_count()
        k, placement = options.get("init_state"), options.get("placement")
        if placement is not None:
            if k is not None:
                raise ValueError(f"reset options init_state={k!r} and placement={placement!r}: give one of them")
            if isinstance(placement, bool) or not isinstance(placement, (int, np.integer)) or placement < 0:
                raise ValueError(
                    f"placement must be a whole number >= 0 (a draw of the placement sampler), got {placement!r}"
                )
        elif k is None:
            k = int(self.np_random.integers(n))
        elif isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < n:
            raise ValueError(f"unknown init_state {k!r} of {self.suite} task {i}; valid: 0..{n - 1}")
        self.init_state = None if placement is not None else int(k)
        self.placement = None if placement is None else int(placement)
        self.instruction = self._instruction(self.task)
        if placement is not None:
            raw = self._reset_libero(self.task, self.placement, placement=True)
        else:
            raw = self._reset_libero(self.task, self.init_state)
        info = self._info(bool(self._libero.check_success()))
        info["alternatives"] = sorted({self._instruction(t) for t in self.tasks} - {self.instruction})
        info["intent"] = parse_instruction(self.instruction)
        return self._obs(raw), info

    def step(self, action):
        if self._libero is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        self._check_render_thread()
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (7,):
            raise ValueError(f"action must have shape (7,), got shape {action.shape}")
        # LIBERO's done is its success predicate, checked after the step
        raw, reward, success, _ = self._libero.step(np.clip(action, -1.0, 1.0))
        success = bool(success)
        return self._obs(raw), float(reward), success, False, self._info(success)

    def _check_render_thread(self) -> None:
        """robosuite's offscreen renderer draws wrong images in any thread but the one that built
        it (its EGL context is that thread's): a reset in another thread builds the scene anew
        there, a step or a render raises."""
        if self._renders and self._render_thread != threading.get_ident():
            raise RuntimeError(
                f"this LIBERO env renders in thread {self._render_thread}, not in thread {threading.get_ident()}, "
                "which would draw wrong images: step an env with cameras in the thread of its last reset"
            )

    def render(self):
        """The agentview camera at ``render_size``, turned as the images are."""
        if self.render_mode is None or self._libero is None:
            return None
        self._check_render_thread()
        height, width = self.render_size
        frame = self._libero.sim.render(camera_name=AGENTVIEW, width=width, height=height)
        return np.ascontiguousarray(frame[::-1, ::-1])

    def make_expert(self, noise: float = 0.0, seed: int | None = None) -> LiberoExpert:
        """The scripted expert of the current task, read from the simulator (what ``rss_gym.expert(env)`` returns)."""
        return LiberoExpert(self, noise=noise, seed=seed)

    def close(self):
        if self._libero is not None:
            self._libero.close()
        self._libero, self._libero_task = None, None
