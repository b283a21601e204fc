"""The task catalogue: suites and their tasks, read from ``suites.yaml``."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any

import yaml

from rss_gym.tasks.intent import Intent
from rss_gym.tasks.render import render_intent

ROLE_OBJECTS = {"target": "black_cube_a", "other": "black_cube_b"}


@dataclass(frozen=True)
class Binding:
    """The scene objects one step of a task acts on: ``object`` and, if any, ``destination``."""

    object: str
    destination: str | None = None


@dataclass(frozen=True)
class Task:
    """One task of a suite: its id, canonical instruction, structured intent and split."""

    id: str
    suite: str
    index: int
    instruction: str
    intent: Intent
    split: str
    bindings: tuple[Binding, ...]
    layout: tuple[dict, ...] = field(repr=False)
    zones: dict[str, tuple[float, float]] = field(default_factory=dict, repr=False)

    @property
    def steps(self) -> tuple[Intent, ...]:
        """The intents of the task's steps (a single-step task has one)."""
        return self.intent.steps or (self.intent,)


@dataclass(frozen=True)
class Suite:
    name: str
    env_id: str
    description: str
    max_episode_steps: int
    tasks: tuple[Task, ...]

    @property
    def objects(self) -> tuple[str, ...]:
        """Every scene object any task of the suite places, in a fixed order."""
        seen: dict[str, None] = {}
        for task in self.tasks:
            for placement in task.layout:
                for name in placement["objects"]:
                    seen.setdefault(ROLE_OBJECTS.get(name, name), None)
        return tuple(seen)

    @property
    def zones(self) -> dict[str, tuple[float, float]]:
        out: dict[str, tuple[float, float]] = {}
        for task in self.tasks:
            out.update(task.zones)
        return out


def _load_suite(name: str, raw: dict[str, Any], layouts: dict[str, Any]) -> Suite:
    heldout = set(raw.get("split", {}).get("heldout", []))
    tasks = []
    for i, t in enumerate(raw["tasks"]):
        intent = Intent.from_dict(t["intent"])
        layout = t["layout"]
        zones: dict = {}
        if isinstance(layout, str):
            if layout not in layouts:
                raise ValueError(f"task {name}/{i}: unknown layout {layout!r}; valid: {sorted(layouts)}")
            zones = {k: tuple(v) for k, v in layouts[layout].get("zones", {}).items()}
            layout = layouts[layout]["place"]
        bindings = tuple(Binding(b["object"], b.get("destination")) for b in t["bind"])
        if len(bindings) != len(intent.steps or (intent,)):
            raise ValueError(f"task {name}/{i}: {len(bindings)} bindings for its steps")
        tasks.append(
            Task(
                id=f"{name}_{i:02d}",
                suite=name,
                index=i,
                instruction=render_intent(intent),
                intent=intent,
                split="heldout" if i in heldout else "train",
                bindings=bindings,
                layout=tuple(layout),
                zones=zones,
            )
        )
    return Suite(name, raw["env_id"], raw["description"], int(raw["max_episode_steps"]), tuple(tasks))


@cache
def _catalog() -> dict[str, Suite]:
    raw = yaml.safe_load(resources.files(__package__).joinpath("suites.yaml").read_text())
    return {name: _load_suite(name, s, raw.get("layouts", {})) for name, s in raw["suites"].items()}


def suites() -> list[str]:
    """The names of the Tabletop suites: ``["spatial", "object", "goal", "long"]``."""
    return list(_catalog())


def suite(name: str) -> Suite:
    """A suite by name (case-insensitive; ``"TabletopGoal"`` works too)."""
    key = name.lower().removeprefix("tabletop")
    cat = _catalog()
    if key not in cat:
        raise ValueError(f"unknown suite {name!r}; valid suites: {list(cat)}")
    return cat[key]


def tasks(suite_name: str, split: str = "all") -> list[Task]:
    """The tasks of a suite; ``split`` is ``"all"``, ``"train"`` or ``"heldout"``."""
    if split not in ("all", "train", "heldout"):
        raise ValueError(f"unknown split {split!r}; valid splits: ['all', 'train', 'heldout']")
    return [t for t in suite(suite_name).tasks if split == "all" or t.split == split]


def find_task(suite_name: str, task: int | str) -> Task:
    """A task of a suite by index, id or canonical instruction."""
    all_tasks = suite(suite_name).tasks
    if isinstance(task, (int,)) and not isinstance(task, bool):
        if not 0 <= task < len(all_tasks):
            raise ValueError(f"task index {task} out of range; valid: 0..{len(all_tasks) - 1}")
        return all_tasks[task]
    if isinstance(task, str):
        wanted = task.strip().lower().rstrip(".")
        for t in all_tasks:
            if wanted in (t.instruction, t.id):
                return t
        raise ValueError(
            f"unknown task {task!r} in suite {suite_name!r}; valid: an index 0..{len(all_tasks) - 1}, "
            f"an id or one of {[t.instruction for t in all_tasks]}"
        )
    raise TypeError(f"task must be an int or a str, not {type(task).__name__}")
