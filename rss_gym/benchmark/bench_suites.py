"""The suites a benchmark runs: rss-gym's Tabletop suites, or LIBERO's (with the ``libero`` extra).

A run's suites are all of one kind: its shared policies read one state layout. On LIBERO that
layout is the proprioception followed by the objects of every LIBERO suite the run trains on
(``object_states``, :mod:`rss_gym.envs.libero.object_state`), and the policies record it in
their ``env_kwargs``, so an evaluation makes its envs the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rss_gym.envs.libero.expert import LIBERO_EXPERT_REVISION
from rss_gym.envs.libero.object_state import object_layout  # hf-libero is imported only when used
from rss_gym.envs.libero.suites import suite_tasks
from rss_gym.envs.scripted_expert import EXPERT_REVISION
from rss_gym.registration import LIBERO_SUITES
from rss_gym.tasks import Suite, suites
from rss_gym.tasks import suite as tabletop_suite

#: the state's proprioception before a LIBERO state's objects (rss_gym.envs.libero.env.PROPRIO_LAYOUT)
LIBERO_PROPRIO = 8


@dataclass(frozen=True)
class LiberoSuite:
    """A LIBERO suite as the benchmark plans it: its env, step limit and tasks (LIBERO's)."""

    name: str
    env_id: str
    max_episode_steps: int
    tasks: tuple[Any, ...]  # rss_gym.envs.libero.suites.LiberoTask


def is_libero(name: str) -> bool:
    return name in LIBERO_SUITES


def bench_suite(name: str) -> Suite | LiberoSuite:
    """The suite ``name``: a Tabletop suite (``"goal"``) or a LIBERO one (``"libero_goal"``, which
    needs the ``libero`` extra)."""
    if is_libero(name):
        env_id, limit = LIBERO_SUITES[name]
        return LiberoSuite(name, env_id, limit, suite_tasks(name))
    try:
        return tabletop_suite(name)
    except ValueError:
        raise ValueError(
            f"unknown suite {name!r}; valid suites: Tabletop {suites()} or LIBERO {list(LIBERO_SUITES)}"
        ) from None


def expert_revision(names: list[str] | tuple[str, ...]) -> int:
    """The revision of the scripted experts that make these suites' demonstrations (all of one
    kind): LIBERO's expert has its own."""
    if any(is_libero(n) for n in names):
        return LIBERO_EXPERT_REVISION
    return EXPERT_REVISION


def check_one_kind(names: list[str]) -> None:
    """Raise unless ``names`` are all Tabletop suites or all LIBERO ones (one state layout)."""
    kinds = {is_libero(n) for n in names}
    if len(kinds) > 1:
        raise ValueError(
            f"suites {names} mix Tabletop and LIBERO suites, whose states differ: a run's policies read one; "
            "run them as two benchmarks"
        )


def libero_env_kwargs(libero_suites: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """What a run on ``libero_suites`` makes each LIBERO env with: the objects of all of them in the state."""
    return {"object_states": sorted(set(libero_suites))} if libero_suites else {}


def libero_slots(libero_suites: list[str] | tuple[str, ...]) -> list[list[int]]:
    """The pointer's entities (each object's and fixture's entries) of that state."""
    return object_layout(tuple(sorted(set(libero_suites)))).slots(LIBERO_PROPRIO)
