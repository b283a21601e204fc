"""When a step of a task is done, and how far it is from done (the dense reward)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rss_gym.envs.tabletop.scene import TABLE_TOP, object_spec

if TYPE_CHECKING:
    from rss_gym.envs.tabletop.env import TabletopEnv
    from rss_gym.tasks import Binding

RELEASED_WIDTH = 0.07  # finger opening (m) above which the gripper holds nothing
RELEASED_DISTANCE = 0.06  # grip-to-object distance (m) beyond which the object is not held


def is_released(env: TabletopEnv, obj: str) -> bool:
    return env.finger_width() > RELEASED_WIDTH or np.linalg.norm(env.grip_pos() - env.pos(obj)) > RELEASED_DISTANCE


STACK_TOLERANCE = 0.02  # xy distance (m) from the base's centre within which a stacked object counts


def placement_tolerance(destination: str) -> float:
    """How far (m, in xy; for a basket along each axis) from ``destination``'s centre an object
    set down there still counts as in (bowl, basket), on (plate) or stacked on it (a cube)."""
    spec = object_spec(destination)
    if spec.kind == "plate":
        return spec.dims["radius"] - 0.01
    if spec.kind == "bowl":
        return spec.dims["radius"] - spec.dims["wall_thickness"] - 0.015
    if spec.kind == "basket":
        return spec.dims["half_size"] - spec.dims["wall_thickness"] - 0.015
    if spec.graspable:
        return STACK_TOLERANCE
    raise ValueError(f"{destination!r} is a {spec.kind}: nothing is set down in or on it (plate, bowl, basket, cube)")


def in_container(env: TabletopEnv, obj: str, container: str) -> bool:
    """``obj`` rests in (bowl, basket) or on (plate) ``container``."""
    o, c = env.pos(obj), env.pos(container)
    spec, cspec = object_spec(obj), object_spec(container)
    if cspec.kind not in ("plate", "bowl", "basket"):
        raise ValueError(f"{container!r} is a {cspec.kind}, not a container (plate, bowl or basket)")
    d = o[:2] - c[:2]
    off = np.max(np.abs(d)) if cspec.kind == "basket" else np.linalg.norm(d)
    floor = cspec.top_height if cspec.kind == "plate" else 0.006
    height = o[2] - (TABLE_TOP + floor + spec.rest_height)
    return bool(off < placement_tolerance(container) and -0.01 < height < 0.02 and is_released(env, obj))


def is_stacked(env: TabletopEnv, obj: str, base: str) -> bool:
    """``obj`` rests on top of ``base``, which rests on the table."""
    o, b = env.pos(obj), env.pos(base)
    spec, bspec = object_spec(obj), object_spec(base)
    dz = o[2] - b[2] - (spec.rest_height + bspec.rest_height)
    base_down = b[2] < TABLE_TOP + bspec.rest_height + 0.01
    centred = np.linalg.norm(o[:2] - b[:2]) < placement_tolerance(base)
    return bool(centred and -0.01 < dz < 0.015 and base_down and is_released(env, obj))


ZONE_RADIUS = 0.05  # m: an object on the table this close to a zone's centre is in the zone


def zone_distance(env: TabletopEnv, obj: str, zone: str) -> float:
    """How far (m, in the table's plane) ``obj`` is from the centre of ``zone``."""
    return float(np.linalg.norm(env.pos(obj)[:2] - env.zone_xy(zone)))


def in_zone(env: TabletopEnv, obj: str, zone: str) -> bool:
    on_table = env.pos(obj)[2] < TABLE_TOP + object_spec(obj).rest_height + 0.01
    return bool(zone_distance(env, obj, zone) < ZONE_RADIUS and on_table)


def step_done(env: TabletopEnv, verb: str, b: Binding) -> bool:
    """Whether the step ``verb`` on the objects of binding ``b`` holds in the current state."""
    if verb in ("put", "pick_place"):
        return in_container(env, b.object, b.destination)
    if verb == "stack":
        return is_stacked(env, b.object, b.destination)
    if verb == "push":
        return in_zone(env, b.object, b.destination)
    if verb == "press":
        return env.button_on(b.object)
    raise ValueError(f"unknown verb {verb!r}; valid verbs: put, pick_place, stack, push, press")


def step_distance(env: TabletopEnv, verb: str, b: Binding) -> float:
    """A distance (m) that shrinks to 0 as the step gets done: gripper to object, object to goal."""
    grip, obj = env.grip_pos(), env.pos(b.object)
    if verb == "press":
        return float(np.linalg.norm(grip - (obj + np.array([0.0, 0.0, 0.03]))))
    if verb == "push":
        goal = np.array([*env.zone_xy(b.destination), obj[2]])
    else:
        dest = env.pos(b.destination)
        goal = dest + np.array([0.0, 0.0, object_spec(b.object).rest_height + object_spec(b.destination).top_height])
    return float(np.linalg.norm(grip - obj) + 2.0 * np.linalg.norm(obj - goal))
