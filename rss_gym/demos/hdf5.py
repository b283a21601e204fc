"""Demonstrations in the robomimic / LIBERO HDF5 layout.

``data/demo_i/obs/<key>``, ``data/demo_i/actions``, ``rewards``, ``dones`` (and
``executed_actions``: the actions with the expert's exploration noise, which the env received;
``actions`` are the expert's noise-free commands, the labels to clone); each demo's attributes
hold its instruction, task id and length; ``data`` holds ``env_args`` (JSON) and ``total``;
``mask/train`` and ``mask/heldout`` list the demos of each task split (robomimic filter keys).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from rss_gym.demos.rollout import Episode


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


def write_demos(path: str | Path, episodes: Iterable[Episode], env_args: dict) -> int:
    """Write ``episodes`` to ``path`` atomically (temp file, then rename); returns how many."""
    from rss_gym.tasks import find_task

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".hdf5.tmp")
    os.close(fd)
    masks: dict[str, list[str]] = {"train": [], "heldout": []}
    n = total = 0
    try:
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            for ep in episodes:
                name = f"demo_{n}"
                g = data.create_group(name)
                for key, arr in ep.obs.items():
                    g.create_dataset(f"obs/{key}", data=arr, compression="gzip" if key == "image" else None)
                g.create_dataset("actions", data=ep.actions)
                if ep.executed_actions is not None:
                    g.create_dataset("executed_actions", data=ep.executed_actions)
                g.create_dataset("rewards", data=ep.rewards)
                g.create_dataset("dones", data=ep.dones)
                split = "train" if ep.job.env_id else find_task(ep.job.suite, ep.job.task).split
                g.attrs.update(
                    num_samples=len(ep.actions),
                    instruction=ep.instruction,
                    task_id=ep.task_id,
                    task_index=ep.job.task,
                    init_state=ep.job.init_state,
                    suite=ep.job.suite,
                )
                masks[split].append(name)
                total += len(ep.actions)
                n += 1
            data.attrs["env_args"] = json.dumps(env_args)
            data.attrs["total"] = total
            for split, names in masks.items():
                f.create_dataset(f"mask/{split}", data=np.array(names, dtype="S"))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return n


def read_demos(path: str | Path, split: str | None = None, obs_keys: tuple[str, ...] | None = None) -> list[Demo]:
    """The demos in ``path`` (those of ``split``, ``"train"`` or ``"heldout"``, if given)."""
    if split not in (None, "train", "heldout"):
        raise ValueError(f"unknown split {split!r}; valid splits: None, 'train', 'heldout'")
    demos = []
    with h5py.File(path, "r") as f:
        names = list(f["data"].keys())
        if split is not None:
            keep = {n.decode() for n in f[f"mask/{split}"][()]}
            names = [n for n in names if n in keep]
        names.sort(key=lambda n: int(n.split("_")[1]))
        for name in names:
            g = f["data"][name]
            keys = obs_keys or tuple(g["obs"].keys())
            demos.append(
                Demo(
                    name=name,
                    instruction=str(g.attrs["instruction"]),
                    task_id=str(g.attrs["task_id"]),
                    task_index=int(g.attrs["task_index"]),
                    obs={k: g["obs"][k][()] for k in keys},
                    actions=g["actions"][()],
                    rewards=g["rewards"][()],
                    dones=g["dones"][()],
                )
            )
    return demos


def env_args(path: str | Path) -> dict:
    """The env arguments a demo file was collected with."""
    with h5py.File(path, "r") as f:
        return json.loads(f["data"].attrs["env_args"])
