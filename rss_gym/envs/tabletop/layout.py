"""Sampling a task's initial layout: where each object starts on the table."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rss_gym.envs.tabletop.scene import TABLE_CENTER, TABLE_HALF, object_spec
from rss_gym.tasks.catalog import ROLE_OBJECTS, Task

_MARGIN = 0.015  # free space kept between the footprints of two objects
_EDGE = 0.01  # free space kept to the table's edge
_MAX_TRIES = 200


@dataclass(frozen=True)
class Layout:
    """Initial xy, yaw and stacking of each placed object, and which body plays each role."""

    xy: dict[str, np.ndarray]
    yaw: dict[str, float]
    stacked_on: dict[str, str]
    roles: dict[str, str]


def _sample_once(task: Task, rng: np.random.Generator) -> Layout | str:
    roles = dict(ROLE_OBJECTS)
    if rng.random() < 0.5:
        roles = {"target": roles["other"], "other": roles["target"]}
    xy: dict[str, np.ndarray] = {}
    stacked_on: dict[str, str] = {}
    for placement in task.layout:
        names = [roles.get(n, n) for n in placement["objects"]]
        jitter = float(placement.get("jitter", 0.0))
        if "slots" in placement:
            slots = np.asarray(placement["slots"], dtype=float)
            order = rng.permutation(len(slots))[: len(names)]
            points = slots[order]
        elif "region" in placement:
            (x0, x1), (y0, y1) = placement["region"]
            points = np.stack([rng.uniform(x0, x1, len(names)), rng.uniform(y0, y1, len(names))], axis=1)
        elif "near" in placement:
            anchor = roles.get(placement["near"], placement["near"])
            points = np.repeat((xy[anchor] + np.asarray(placement["offset"], float))[None], len(names), 0)
            if placement.get("stacked"):
                for n in names:
                    stacked_on[n] = anchor
        else:
            raise ValueError(f"task {task.id}: placement {placement} has none of slots, region, near")
        points = points + rng.uniform(-jitter, jitter, points.shape)
        for n, p in zip(names, points, strict=True):
            xy[n] = p
    # Reject layouts where footprints overlap (a stacked object sits on its anchor by design).
    names = list(xy)
    for i, a in enumerate(names):
        sa = object_spec(a)
        lo = np.asarray(TABLE_CENTER) - np.asarray(TABLE_HALF) + sa.half_extent + _EDGE
        hi = np.asarray(TABLE_CENTER) + np.asarray(TABLE_HALF) - sa.half_extent - _EDGE
        if np.any(xy[a] < lo) or np.any(xy[a] > hi):
            return f"{a} off the table"

        for b in names[i + 1 :]:
            if stacked_on.get(a) == b or stacked_on.get(b) == a:
                continue
            if np.all(np.abs(xy[a] - xy[b]) < sa.half_extent + object_spec(b).half_extent + _MARGIN):
                return f"{a} overlaps {b}"

    yaw = {n: float(rng.uniform(-0.25, 0.25)) if object_spec(n).graspable else 0.0 for n in xy}
    return Layout(xy=xy, yaw=yaw, stacked_on=stacked_on, roles=roles)


def sample_layout(task: Task, rng: np.random.Generator) -> Layout:
    """A random initial layout of ``task`` from its layout distribution."""
    for _ in range(_MAX_TRIES):
        layout = _sample_once(task, rng)
        if isinstance(layout, Layout):
            return layout
    raise RuntimeError(f"task {task.id}: no valid layout in {_MAX_TRIES} tries (last: {layout}); check suites.yaml")
