"""LIBERO's five suites as hf-libero ships them: each task's name, language, BDDL file and initial states."""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from rss_gym.envs.libero.offline_import import import_libero

SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10", "libero_90")


@dataclass(frozen=True)
class LiberoTask:
    """One task of a suite. ``language`` is LIBERO's instruction for it (what openpi's and LeRobot's
    evaluations prompt with, read from the task's file name); ``bddl_language`` is the BDDL
    file's ``(:language ...)``, which words 29 of the 130 tasks differently ("pick the akita
    black bowl ..." for "pick up the black bowl ...")."""

    suite: str
    index: int
    name: str
    language: str
    bddl_language: str
    bddl_file: Path
    init_states_file: Path


def check_suite(suite: str) -> str:
    if suite not in SUITES:
        raise ValueError(f"unknown LIBERO suite {suite!r}; valid suites: {list(SUITES)}")
    return suite


@cache
def suite_tasks(suite: str) -> tuple[LiberoTask, ...]:
    """The suite's tasks in LIBERO's order (task order 0, the one every evaluation uses)."""
    check_suite(suite)
    libero_root = import_libero()
    from libero.libero.benchmark import task_maps
    from libero.libero.envs.bddl_utils import get_problem_info

    bddl_root = Path(libero_root.get_libero_path("bddl_files"))
    init_root = Path(libero_root.get_libero_path("init_states"))
    tasks = []
    for i, task in enumerate(task_maps[suite].values()):
        bddl = bddl_root / task.problem_folder / task.bddl_file
        tasks.append(
            LiberoTask(
                suite=suite,
                index=i,
                name=task.name,
                language=task.language,
                bddl_language=get_problem_info(str(bddl))["language_instruction"],
                bddl_file=bddl,
                init_states_file=init_root / task.problem_folder / task.init_states_file,
            )
        )
    return tuple(tasks)


@cache
def init_states(path: str | os.PathLike) -> np.ndarray:
    """A task's shipped initial states, (n, state size) flattened MuJoCo states. The files are torch
    zip archives of a pickled numpy array: loaded with ``weights_only=True`` and only numpy's
    array reconstruction allowed, so loading runs no other code."""
    import torch

    multiarray = np._core.multiarray if hasattr(np, "_core") else np.core.multiarray
    allowed = [
        (multiarray._reconstruct, "numpy.core.multiarray._reconstruct"),  # the name the files were pickled under
        np.ndarray,
        np.dtype,
        type(np.dtype(np.float64)),
    ]
    with torch.serialization.safe_globals(allowed):
        states = torch.load(path, weights_only=True)
    return np.asarray(states, dtype=np.float64)
