"""Demonstrations in the robomimic / LIBERO HDF5 layout.

Per demo, ``data/demo_i/``: ``obs/<key>`` and ``next_obs/<key>`` (the observation before and
after each step; a camera image is ``<camera>_image``, e.g. ``agentview_image``, as robomimic
names it), ``actions`` (the expert's noise-free commands, the labels to clone),
``executed_actions`` (with the expert's exploration noise: what the env received), ``rewards``,
``dones`` and ``states`` (the flattened simulator state before each step, which
``env.unwrapped.set_state`` restores); its attributes: ``num_samples``, the instruction, task id
and index, initial state, suite, ``success`` and ``relabelled``: true for a policy's rollout
labelled by the expert (DAgger; ``executed_actions`` are then the policy's, ``actions`` the
expert's, and ``relabelled_by`` holds JSON of how it was run: beta, round). ``data`` holds ``total``, ``env_args`` (JSON, robomimic's
``env_name`` / ``type`` / ``env_kwargs`` plus ours), LIBERO's ``problem_info`` (JSON with
``language_instruction``) and, for the Tabletop suites, ``state_layout`` (JSON: each state
field's [start, stop)). ``mask/train`` and ``mask/heldout`` list the demos of each task split
(robomimic filter keys). Files written before ``next_obs``, ``states`` and the camera key names
read the same.

Demonstrations of LIBERO (``rss_gym/Libero*`` envs) follow LIBERO's own datasets too: the images
are ``obs/agentview_rgb`` and ``obs/eye_in_hand_rgb``, ``obs`` also holds its proprioception keys
(``gripper_states``, ``joint_states``, ``ee_states``, ``ee_pos``, ``ee_ori``) beside ``state``,
``states`` are MuJoCo's flattened states as in LIBERO's files, and ``data`` has LIBERO's
``env_name``, ``num_demos`` and ``bddl_file_name`` (the suite's tasks' BDDL files, by task index,
as JSON). A file holds a suite (LIBERO's hold one task each), told apart by ``task_index``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from rss_gym.atomic_files import atomic_path
from rss_gym.demos.rollout import DemoRun
from rss_gym.tasks import find_task


@dataclass
class Demo:
    """One demonstration read back from a file."""

    name: str
    instruction: str
    task_id: str
    task_index: int
    obs: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    dones: np.ndarray
    relabelled: bool = False  # a policy's rollout labelled by the expert (DAgger)
    success: bool = True  # whether the episode succeeded (every expert demonstration does)


ROBOMIMIC_GYM_TYPE = 2  # robomimic.envs.env_base.EnvType.GYM_TYPE


WRIST_KEY = "robot0_eye_in_hand_image"  # robomimic's (and LIBERO's) name of the eye-in-hand image


#: LIBERO's own names of the two cameras' images in its datasets
LIBERO_IMAGE_KEYS = {"image": "agentview_rgb", "wrist_image": "eye_in_hand_rgb"}


def camera_key(key: str, camera: str, libero: bool = False) -> str:
    """The file's name of an observation key: robomimic's ``<camera>_image`` for the image, and
    ``robot0_eye_in_hand_image`` for the wrist camera's; in a file of LIBERO demonstrations,
    LIBERO's ``agentview_rgb`` and ``eye_in_hand_rgb``."""
    if libero and key in LIBERO_IMAGE_KEYS:
        return LIBERO_IMAGE_KEYS[key]
    return f"{camera}_image" if key == "image" else WRIST_KEY if key == "wrist_image" else key


def robomimic_env_args(env_args: dict) -> dict:
    """Our env arguments in robomimic's shape (``env_name``, ``type``, ``env_kwargs``), ours kept."""
    kwargs = {k: env_args[k] for k in ("obs_mode", "image_size", "camera", "wrist_camera") if k in env_args}
    return {"env_name": env_args["env_id"], "type": ROBOMIMIC_GYM_TYPE, "env_kwargs": kwargs, **env_args}


def write_demos(
    path: str | Path, runs: Iterable[DemoRun], env_args: dict, state_layout: dict[str, slice] | None = None
) -> int:
    """Write the recorded expert ``runs`` to ``path`` atomically (temp file, then rename); returns how many."""
    masks: dict[str, list[str]] = {"train": [], "heldout": []}
    camera = env_args.get("camera", "agentview")
    libero = str(env_args.get("env_id", "")).startswith("rss_gym/Libero")
    instructions: dict[str, None] = {}
    bddl_files: dict[str, str] = {}
    n = total = 0
    with atomic_path(path, suffix=".hdf5.tmp") as tmp, h5py.File(tmp, "w") as f:
        data = f.create_group("data")
        for run in runs:
            name = f"demo_{n}"
            g = data.create_group(name)
            for group, obs in (("obs", run.obs), ("next_obs", run.next_obs)):
                for key, arr in obs.items():
                    compression = "gzip" if key.endswith("image") else None
                    name_in_file = camera_key(key, camera, libero)
                    g.create_dataset(f"{group}/{name_in_file}", data=arr, compression=compression)
            if run.states is not None:
                g.create_dataset("states", data=run.states)
            g.create_dataset("actions", data=run.actions)
            if run.executed_actions is not None:
                g.create_dataset("executed_actions", data=run.executed_actions)
            g.create_dataset("rewards", data=run.rewards)
            g.create_dataset("dones", data=run.dones)
            split = "train" if run.job.env_id else find_task(run.job.suite, run.job.task).split
            g.attrs.update(
                num_samples=len(run.actions),
                instruction=run.instruction,
                task_id=run.task_id,
                task_index=run.job.task,
                init_state=run.job.init_state,
                suite=run.job.suite,
                success=run.success,
                relabelled=run.relabelled is not None,
            )
            if run.relabelled is not None:  # a DAgger rollout: the labels are the expert's, the actions the policy's
                g.attrs["relabelled_by"] = json.dumps({"source": "dagger", **run.relabelled})
            masks[split].append(name)
            if libero and run.bddl_file:
                bddl_files[str(run.job.task)] = run.bddl_file
            instructions.setdefault(run.instruction, None)
            total += len(run.actions)
            n += 1
        data.attrs["env_args"] = json.dumps(robomimic_env_args(env_args))
        data.attrs["total"] = total
        data.attrs["num_demos"] = n
        if libero:
            data.attrs["env_name"] = str(env_args["env_id"])
            data.attrs["bddl_file_name"] = json.dumps(bddl_files)
        texts = list(instructions)
        data.attrs["problem_info"] = json.dumps(
            {
                "problem_name": str(env_args.get("suite") or env_args["env_id"]),
                "domain_name": "rss_gym",
                "language_instruction": texts[0] if len(texts) == 1 else texts,
            }
        )
        if state_layout is not None:
            data.attrs["state_layout"] = json.dumps({k: [v.start, v.stop] for k, v in state_layout.items()})
        for split, names in masks.items():
            f.create_dataset(f"mask/{split}", data=np.array(names, dtype="S"))
    return n


def read_demos(path: str | Path, split: str | None = None, obs_keys: tuple[str, ...] | None = None) -> list[Demo]:
    """The demos in ``path`` (those of ``split``, ``"train"`` or ``"heldout"``, if given)."""
    if split not in (None, "train", "heldout"):
        raise ValueError(f"unknown split {split!r}; valid splits: None, 'train', 'heldout'")
    demos = []
    with h5py.File(path, "r") as f:
        camera = json.loads(f["data"].attrs["env_args"]).get("camera", "agentview")
        names = list(f["data"].keys())
        if split is not None:
            keep = {n.decode() for n in f[f"mask/{split}"][()]}
            names = [n for n in names if n in keep]
        names.sort(key=lambda n: int(n.split("_")[1]))
        for name in names:
            g = f["data"][name]
            names = {f"{camera}_image": "image", WRIST_KEY: "wrist_image"}  # older files: "image"
            names.update({v: k for k, v in LIBERO_IMAGE_KEYS.items()})
            stored = {names.get(k, k): k for k in g["obs"]}
            keys = obs_keys or tuple(stored)
            demos.append(
                Demo(
                    name=name,
                    instruction=str(g.attrs["instruction"]),
                    task_id=str(g.attrs["task_id"]),
                    task_index=int(g.attrs["task_index"]),
                    obs={k: g["obs"][stored[k]][()] for k in keys},
                    actions=g["actions"][()],
                    rewards=g["rewards"][()],
                    dones=g["dones"][()],
                    relabelled=bool(g.attrs.get("relabelled", False)),
                    success=bool(g.attrs.get("success", True)),
                )
            )
    return demos


def recorded_state_layout(path: str | Path) -> dict[str, slice] | None:
    """The state layout a demo file records (Tabletop suites), or None if it records none."""
    with h5py.File(path, "r") as f:
        raw = f["data"].attrs.get("state_layout")
    return None if raw is None else {k: slice(a, b) for k, (a, b) in json.loads(raw).items()}


def env_args(path: str | Path) -> dict:
    """The env arguments a demo file was collected with."""
    with h5py.File(path, "r") as f:
        return json.loads(f["data"].attrs["env_args"])
