"""Work units: episodes of one policy at one gamma (and flow step count), run as one lockstep batch.

A :class:`PolicyEpisode` is an :class:`~rss_gym.evaluation.rollouts.Episode` run by a named policy
at a gamma, under a table's column label; its ``key`` names all of that, so a resumed run knows
which episodes are done. A unit's id seeds torch for its batch, so a unit re-run anywhere gives the
rows it gave.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from rss_gym.evaluation.env_source import env_source
from rss_gym.evaluation.labels import method_label
from rss_gym.evaluation.rollouts import Episode, episode
from rss_gym.language.registry import parse_spec
from rss_gym.language.rewrite_sources import GRAMMAR, rewrite_source, rewrite_table


@dataclass(frozen=True)
class PolicyEpisode:
    """An episode as a run plans it: run by ``policy`` at ``gamma``, in the column ``label``."""

    episode: Episode
    label: str  # the table's column, e.g. "M2" for the spec "mask:p=0.2"
    policy: str
    gamma: float
    flow_steps: int | None = None
    guard: float | None = None  # guarded RAS's tau (ResidualSteering's guard); None: plain RAS

    @property
    def key(self) -> str:
        e = self.episode
        fs = f"/steps{self.flow_steps}" if self.flow_steps else ""
        fs += f"/guard{self.guard:g}" if self.guard is not None else ""
        return f"{e.suite}/{self.policy}/gamma{self.gamma:g}{fs}/{e.perturbation}/task{e.task}/init{e.init_state}"


@dataclass(frozen=True)
class Unit:
    """Episodes of one policy at one gamma (and flow step count), run as one lockstep batch."""

    id: str
    source: str  # where the policy comes from, e.g. "ckpt:runs/quick/policies/all/base"
    policy: str
    training: str  # one of labels.TRAININGS
    head: str
    adapt_steps: int | None
    gamma: float
    flow_steps: int | None
    episodes: tuple[PolicyEpisode, ...]
    experiments: dict[str, tuple[str, ...]] = field(default_factory=dict)  # episode key -> experiments
    rewrites: dict[str, dict] = field(default_factory=dict)  # rewrite tables its episodes draw on, by source
    guard: float | None = None  # guarded RAS's tau; None: plain RAS

    @property
    def method(self) -> str:
        return method_label(self.training, self.gamma, self.guard)


def cell_episodes(
    suite: str,
    label: str,
    spec: str,
    policy: str,
    gamma: float,
    episodes_per_task: int,
    seed: int,
    tasks: list[int] | None = None,
    flow_steps: int | None = None,
    guard: float | None = None,
) -> list[PolicyEpisode]:
    """The episodes of one table cell, in order: initial states 0..episodes_per_task-1 of every task
    of the env ``suite`` (or of ``tasks``) under the perturbation ``spec``, run by ``policy`` at ``gamma``."""
    source = env_source(suite)
    task_ids = list(range(len(source.tasks))) if tasks is None else tasks
    bad = [t for t in task_ids if not 0 <= t < len(source.tasks)]
    if bad:
        raise ValueError(f"no task {bad[0]} in {source.name!r}; valid tasks: 0..{len(source.tasks) - 1}")
    return [
        PolicyEpisode(episode(source.name, t, k, spec, seed), label, policy, gamma, flow_steps, guard)
        for t in task_ids
        for k in range(episodes_per_task)
    ]


def chunked(prefix: str, episodes: list[PolicyEpisode], experiments: dict, batch: int, **fields: Any) -> list[Unit]:
    """``episodes`` cut, in order, into units of at most ``batch`` with ids ``prefix/0``, ``prefix/1``, ..."""
    units = []
    for i in range(0, len(episodes), batch):
        chunk = tuple(episodes[i : i + batch])
        units.append(
            Unit(
                id=f"{prefix}/{i // batch}",
                episodes=chunk,
                experiments={e.key: experiments[e.key] for e in chunk},
                **fields,
            )
        )
    return units


def table_rewrite(spec: str) -> dict | None:
    """The ``rewrite`` step's parameters of a spec when it draws on a table (not the grammar)."""
    params = dict(parse_spec(spec)).get("rewrite")
    return params if params and params.get("source", GRAMMAR) != GRAMMAR else None


def with_tables(unit: Unit, tables: dict[str, dict]) -> Unit:
    """``unit`` carrying the rewrite tables its episodes draw on (and only those)."""
    names = sorted({p["source"] for e in unit.episodes if (p := table_rewrite(e.episode.perturbation))})
    return replace(unit, rewrites={n: tables[n] for n in names}) if names else unit


def rewrite_tables(defined: dict[str, dict], episodes: Iterable[PolicyEpisode]) -> dict[str, dict]:
    """The tables of the rewrite sources ``episodes`` draw on (not the grammar; ``defined``: the
    config's sources by name), materialized now: before any episode runs, a missing instruction or
    variant is an error naming it."""
    needed: dict[str, dict[str, set]] = defaultdict(lambda: defaultdict(set))
    drawing = defaultdict(list)  # env -> its episodes that draw on a table
    for ep in episodes:
        if params := table_rewrite(ep.episode.perturbation):
            drawing[ep.episode.suite].append((ep, params))
    for env, eps in drawing.items():
        said = env_source(env).instructions([(ep.episode.task, ep.episode.init_state) for ep, _ in eps])
        for (_, params), instruction in zip(eps, said, strict=True):
            needed[params["source"]][instruction].add(params["variant"])
    out = {}
    for name, by_instruction in needed.items():
        source = rewrite_source(name, defined.get(name))
        variants = sorted({v for vs in by_instruction.values() for v in vs})
        out[name] = rewrite_table(source, sorted(by_instruction), variants)
    return out
