"""The object part of a LIBERO state vector: one layout over every task's objects of one suite
(or of several, for a policy trained on them together).

Each movable object of any task of the suites has its position (3) and quaternion (4, x y z w,
as robosuite's observations); each fixture that is an object (cabinet, stove, microwave, rack,
caddy, shelf; not the table the scene stands on) has its position, quaternion and the positions
of its joints (drawers, door, knob), when it has joints. A policy trained on several tasks
reads them all from one layout; what a task's scene lacks reads as zeros.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from rss_gym.envs.libero.suites import check_suite, suite_tasks


def object_state_suites(suite: str, object_states: bool | str | Sequence[str]) -> tuple[str, ...]:
    """The suites whose objects an env of ``suite`` lays out in its state: none (``False``), its
    own (``True``), or the ones named (its own among them: a policy trained on several suites
    reads every scene in their common layout), sorted."""
    if isinstance(object_states, bool):
        return (suite,) if object_states else ()
    names = (object_states,) if isinstance(object_states, str) else tuple(object_states)
    for name in names:
        check_suite(name)
    if suite not in names:
        raise ValueError(f"object_states={list(names)} leaves out the env's own suite {suite!r}; name it too")
    return tuple(sorted(set(names)))


@dataclass(frozen=True)
class ObjectLayout:
    """Where each object's entries are: ``slices`` by ``"<name>_pos"``, ``"<name>_quat"`` and
    ``"<fixture>_joints"`` (offsets into the object part), and each fixture's joint names."""

    slices: dict[str, slice]
    objects: tuple[str, ...]
    fixtures: tuple[str, ...]
    fixture_joints: dict[str, tuple[str, ...]]

    @property
    def size(self) -> int:
        return max((s.stop for s in self.slices.values()), default=0)

    def slots(self, offset: int) -> list[list[int]]:
        """Each object's and fixture's entries in a state vector where the object part starts at
        ``offset``, padded with -1 to one width: the entities of a policy's pointer
        (:class:`~rss_gym.policies.obs_encoders.SlotPointer`)."""
        names = [*self.objects, *self.fixtures]
        parts = ("pos", "quat", "joints")
        rows = [
            [offset + i for part in parts if (s := self.slices.get(f"{n}_{part}")) for i in range(s.start, s.stop)]
            for n in names
        ]
        width = max((len(r) for r in rows), default=0)
        return [r + [-1] * (width - len(r)) for r in rows]


@cache
def object_layout(suites: str | tuple[str, ...]) -> ObjectLayout:
    """The layout of the object states of ``suites``' tasks (one suite's name, or a tuple of them),
    read from the tasks' BDDL files and LIBERO's object classes (no scene is built). Objects, then
    fixtures, each by name."""
    names = (suites,) if isinstance(suites, str) else tuple(suites)
    tasks = [t for name in names for t in suite_tasks(name)]  # imports hf-libero the offline way first
    from libero.libero.envs.bddl_utils import robosuite_parse_problem
    from libero.libero.envs.objects import get_object_dict, get_object_fn

    object_classes = get_object_dict()
    objects: set[str] = set()
    fixtures: dict[str, str] = {}
    for task in tasks:
        problem = robosuite_parse_problem(str(task.bddl_file))
        objects.update(name for names in problem["objects"].values() for name in names)
        # a fixture category with no object class is the scene's own table or floor
        fixtures.update(
            (name, category)
            for category, names in problem["fixtures"].items()
            if category in object_classes
            for name in names
        )
    # LIBERO builds fixtures with joints=None (no free joint): what remains are their own joints
    joints = {
        name: tuple(get_object_fn(category)(name=name, joints=None).joints) for name, category in fixtures.items()
    }
    slices: dict[str, slice] = {}
    at = 0
    for name, size in [
        *((f"{n}_{part}", k) for n in sorted(objects) for part, k in (("pos", 3), ("quat", 4))),
        *(
            (f"{n}_{part}", k)
            for n in sorted(fixtures)
            for part, k in (("pos", 3), ("quat", 4), ("joints", len(joints[n])))
        ),
    ]:
        if size:
            slices[name] = slice(at, at + size)
            at += size
    return ObjectLayout(slices, tuple(sorted(objects)), tuple(sorted(fixtures)), joints)


def read_object_state(layout: ObjectLayout, raw: dict, problem) -> np.ndarray:
    """The object part of the state: movable objects from robosuite's observation ``raw`` (sampled
    with the robot's proprioception), fixtures from the simulator of LIBERO's env ``problem``."""
    from robosuite.utils.transform_utils import convert_quat

    out = np.zeros(layout.size, dtype=np.float32)
    for name in layout.objects:
        if f"{name}_pos" in raw:
            out[layout.slices[f"{name}_pos"]] = raw[f"{name}_pos"]
            out[layout.slices[f"{name}_quat"]] = raw[f"{name}_quat"]
    sim = problem.sim
    for name in layout.fixtures:
        if name not in problem.fixtures_dict:
            continue
        body = problem.obj_body_id[name]
        out[layout.slices[f"{name}_pos"]] = sim.data.body_xpos[body]
        out[layout.slices[f"{name}_quat"]] = convert_quat(np.array(sim.data.body_xquat[body]), to="xyzw")
        if layout.fixture_joints[name]:
            addresses = [sim.model.get_joint_qpos_addr(j) for j in layout.fixture_joints[name]]
            out[layout.slices[f"{name}_joints"]] = sim.data.qpos[addresses]
    return out
