"""What a benchmark run does, worked out from its config before anything runs.

The plan is a list of policies to train (in dependency order) and a list of work units: batches
of episodes that run in lockstep with one policy. An episode is shared by every experiment that
needs it (the gamma ablation's gamma = 1.5 on Goal is Table 1's +RAS on Goal), and its key names
what it is, so a resumed run knows which episodes are done. The units depend only on the config,
so a resumed run re-runs an unfinished unit with exactly the batch it had.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field, replace
from typing import Any

from rss_gym.benchmark.config import OBFUSCATED_LABELS, REWRITE_VARIANTS, perturbation_spec
from rss_gym.evaluation.rollouts import EpisodeSpec, episode_seed
from rss_gym.language.registry import parse_spec
from rss_gym.language.rewrite_sources import GRAMMAR, rewrite_source, rewrite_table
from rss_gym.tasks import suite as get_suite
from rss_gym.tasks import tasks as get_tasks

#: Where the policies trained on every suite together live (``policies/all/<name>``).
SHARED = "all"


@dataclass(frozen=True)
class PolicyJob:
    """A policy the benchmark trains (or adapts from ``init_from``) on demonstrations.

    ``suite`` is the folder it is saved in: a suite's name, or :data:`SHARED` for the policies
    trained on the demonstrations of all of ``demo_suites`` together (the main tables' base and
    MCSI policies, as the paper's are trained on the four LIBERO suites together).
    """

    suite: str
    name: str
    head: str
    training: str  # plain | mcsi
    steps: int
    split: str | None = None  # None: every task; "train": without the held-out tasks; "heldout"
    init_from: str | None = None
    max_per_task: int | None = None
    adapt_steps: int | None = None
    demo_suites: tuple[str, ...] = ()  # the suites whose demonstrations it trains on (default: its own)
    teacher: str = GRAMMAR  # MCSI: the rewrite source whose paraphrases make the neighbourhoods

    @property
    def trains_on(self) -> tuple[str, ...]:
        return self.demo_suites or (self.suite,)


@dataclass(frozen=True)
class Episode:
    suite: str
    task: int
    init_state: int
    label: str  # the table's column, e.g. "M2"
    spec: str  # its perturbation, e.g. "mask:p=0.2"
    policy: str
    gamma: float
    flow_steps: int | None
    seed: int

    @property
    def key(self) -> str:
        fs = f"/steps{self.flow_steps}" if self.flow_steps else ""
        return f"{self.suite}/{self.policy}/gamma{self.gamma:g}{fs}/{self.spec}/task{self.task}/init{self.init_state}"

    def spec_for_env(self) -> EpisodeSpec:
        return EpisodeSpec(self.suite, self.task, self.init_state, self.spec, self.seed)


@dataclass(frozen=True)
class Unit:
    """Episodes of one policy at one gamma (and flow step count), run as one lockstep batch."""

    id: str
    source: str  # where the policy comes from, e.g. "ckpt:runs/quick/policies/all/base"
    policy: str
    training: str
    head: str
    adapt_steps: int | None
    gamma: float
    flow_steps: int | None
    episodes: tuple[Episode, ...]
    experiments: dict[str, tuple[str, ...]] = field(default_factory=dict)  # episode key -> experiments
    rewrites: dict[str, dict] = field(default_factory=dict)  # rewrite tables its episodes draw on, by source

    def method(self) -> str:
        return method_label(self.training == "mcsi", self.gamma)


def _chunked(prefix: str, episodes: list[Episode], experiments: dict, batch: int, **fields: Any) -> list[Unit]:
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


def method_policies(training_gamma: float) -> list[tuple[str, float]]:
    """The paper's four methods as (policy, gamma): base, +RAS, +MCSI, +RAS & MCSI."""
    return [("base", 1.0), ("base", training_gamma), ("mcsi", 1.0), ("mcsi", training_gamma)]


def policy_jobs(config: dict[str, Any]) -> list[PolicyJob]:
    """Every policy the config's experiments need, each once, in an order that trains parents first."""
    ex, head, steps = config["experiments"], config["policy"]["head"], int(config["train"]["steps"])
    need: dict[tuple[str, str], PolicyJob] = {}

    def add(job: PolicyJob) -> None:
        need.setdefault((job.suite, job.name), job)

    shared = shared_suites(config)
    trainings = ["plain", "mcsi"] if any(ex.get(n) for n in ("destructive", "obfuscated")) else []
    trainings += [t for t in (ex.get("gamma") or {}).get("trainings", []) if t not in trainings]
    for training in trainings:
        add(PolicyJob(SHARED, _name(training), head, training, steps, demo_suites=shared))
    if ex.get("flow_steps"):
        add(PolicyJob(get_suite(ex["flow_steps"]["suite"]).name, "flow", "flow", "plain", steps))
    if ex.get("mcsi_teachers"):
        m = ex["mcsi_teachers"]
        for teacher in m["teachers"]:
            add(PolicyJob(get_suite(m["suite"]).name, f"mcsi-{teacher}", head, "mcsi", steps, teacher=teacher))
    if ex.get("ood"):
        s = get_suite(ex["ood"]["suite"]).name
        for training in ("plain", "mcsi"):
            pre = f"ood-{_name(training)}"
            add(PolicyJob(s, pre, head, training, steps, split="train"))
            for a in ex["ood"]["adapt_steps"]:
                add(
                    PolicyJob(
                        s, f"{pre}-{a}", head, training, int(a), "heldout", pre, int(ex["ood"]["adapt_demos"]), int(a)
                    )
                )
    return list(need.values())


def shared_suites(config: dict[str, Any]) -> tuple[str, ...]:
    """The suites the shared policies train on: every suite the main tables and the gamma ablation use."""
    ex = config["experiments"]
    names = [s for n in ("destructive", "obfuscated") for s in (ex.get(n) or {}).get("suites", [])]
    names += [ex["gamma"]["suite"]] if ex.get("gamma") else []
    return tuple(dict.fromkeys(get_suite(s).name for s in names))


def find_job(jobs: dict[tuple[str, str], PolicyJob], suite: str, policy: str) -> PolicyJob:
    """The job of the policy named ``policy`` that a suite's episodes run: the suite's own, else the shared one."""
    return jobs.get((suite, policy)) or jobs[(SHARED, policy)]


def _name(training: str) -> str:
    return "base" if training == "plain" else "mcsi"


def build_units(config: dict[str, Any], policy_dir: str) -> list[Unit]:
    """The config's episodes, grouped into lockstep units of at most ``eval.batch`` episodes."""
    ex, seed, gamma = config["experiments"], int(config["seed"]), float(config["eval"]["gamma"])
    eps_default = int(config["eval"]["episodes_per_task"])
    destructive = (ex.get("destructive") or {}).get("perturbations") or [
        "Origin", "Multi", "Blank", "Rand", "M2", "M4", "M6", "M8", "Simple", "Swap"
    ]  # fmt: skip
    wanted: dict[Episode, set[str]] = defaultdict(set)

    def add(experiment, suite, labels, policies, episodes, tasks=None, flow_steps=None, source=GRAMMAR):
        s = get_suite(suite)
        task_ids = [t.index for t in get_tasks(s.name)] if tasks is None else tasks
        for label in labels:
            spec = rewrite_spec(label, source)
            for policy, g in policies:
                for t in task_ids:
                    for k in range(episodes):
                        ep = Episode(
                            s.name, t, k, label, spec, policy, g, flow_steps, episode_seed(s.name, t, k, spec, seed)
                        )
                        wanted[ep].add(experiment)

    for name in ("destructive", "obfuscated"):
        if ex.get(name):
            for s in ex[name]["suites"]:
                add(
                    name,
                    s,
                    ex[name]["perturbations"],
                    method_policies(gamma),
                    int(ex[name].get("episodes_per_task", eps_default)),
                )
    if ex.get("gamma"):
        g = ex["gamma"]
        policies = [(_name(t), float(x)) for t in g["trainings"] for x in g["gammas"]]
        add("gamma", g["suite"], destructive, policies, int(g.get("episodes_per_task", eps_default)))
    if ex.get("flow_steps"):
        f = ex["flow_steps"]
        for n in f["steps"]:
            add("flow_steps", f["suite"], destructive, [("flow", gamma)], eps_default, flow_steps=int(n))
    if ex.get("teacher"):
        t = ex["teacher"]
        policies = [(p, g) for p, g in method_policies(gamma) if method_label(p == "mcsi", g) in t["methods"]]
        for source in t["sources"]:
            add(
                "teacher",
                t["suite"],
                t["perturbations"],
                policies,
                int(t.get("episodes_per_task", eps_default)),
                source=source,
            )
    if ex.get("mcsi_teachers"):
        m = ex["mcsi_teachers"]
        policies = [(f"mcsi-{teacher}", 1.0) for teacher in m["teachers"]]
        for source in m["sources"]:
            episodes = int(m.get("episodes_per_task", eps_default))
            add("mcsi_teachers", m["suite"], m["perturbations"], policies, episodes, source=source)
    if ex.get("ood"):
        o = ex["ood"]
        heldout = [t.index for t in get_tasks(o["suite"]) if t.split == "heldout"]
        policies = [
            (f"ood-{_name(t)}-{a}", x) for t in ("plain", "mcsi") for a in o["adapt_steps"] for x in (1.0, gamma)
        ]
        add("ood", o["suite"], ["Origin"], policies, int(o["episodes_per_task"]), tasks=heldout)

    tables = rewrite_tables(config, wanted)
    jobs = {(j.suite, j.name): j for j in policy_jobs(config)}
    groups: dict[tuple, list[Episode]] = defaultdict(list)
    for ep in wanted:
        groups[(ep.suite, ep.policy, ep.gamma, ep.flow_steps)].append(ep)
    batch = int(config["eval"]["batch"])
    units = []
    for (suite, policy, g, fs), eps in sorted(
        groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2], kv[0][3] or 0)
    ):
        job = find_job(jobs, suite, policy)
        units += _chunked(
            f"{suite}/{policy}/gamma{g:g}" + (f"/steps{fs}" if fs else ""),
            eps,
            {ep.key: tuple(sorted(wanted[ep])) for ep in eps},
            batch,
            source=f"ckpt:{policy_dir}/{job.suite}/{policy}",
            policy=policy,
            training=job.training,
            head=job.head,
            adapt_steps=job.adapt_steps,
            gamma=g,
            flow_steps=fs,
        )
    return [with_tables(u, tables) for u in units]


def method_label(mcsi: bool, gamma: float) -> str:
    """The method a policy (MCSI-trained or not) at ``gamma`` stands for in the tables."""
    steered = gamma != 1.0
    if mcsi:
        return "+RAS & MCSI" if steered else "+MCSI"
    return "+RAS" if steered else "base"


def rewrite_spec(label: str, source: str = GRAMMAR) -> str:
    """The perturbation spec of a column under a rewrite source: the grammar's own perturbation, or
    ``rewrite:source=<name>,variant=<r0..r4|multi>`` for R0-R4 and Multi from another source."""
    if source == GRAMMAR or label not in REWRITE_VARIANTS:
        return perturbation_spec(label)
    return f"rewrite:source={source},variant={REWRITE_VARIANTS[label]}"


def _table_rewrite(spec: str) -> dict | None:
    """The ``rewrite`` step's parameters of a spec when it draws on a table (not the grammar)."""
    params = dict(parse_spec(spec)).get("rewrite")
    return params if params and params.get("source", GRAMMAR) != GRAMMAR else None


def rewrite_tables(config: dict[str, Any], episodes) -> dict[str, dict]:
    """The tables of the rewrite sources ``episodes`` draw on (not the grammar), materialized now:
    before any episode runs, a missing instruction or variant is an error naming it."""
    needed: dict[str, dict[str, set]] = defaultdict(lambda: defaultdict(set))
    for ep in episodes:
        if params := _table_rewrite(ep.spec):
            needed[params["source"]][get_tasks(ep.suite)[ep.task].instruction].add(params["variant"])
    defined = config.get("rewrites") or {}
    out = {}
    for name, by_instruction in needed.items():
        source = rewrite_source(name, defined.get(name))
        variants = sorted({v for vs in by_instruction.values() for v in vs})
        out[name] = rewrite_table(source, sorted(by_instruction), variants)
    return out


def with_tables(unit: Unit, tables: dict[str, dict]) -> Unit:
    """``unit`` carrying the rewrite tables its episodes draw on (and only those)."""
    names = sorted({p["source"] for e in unit.episodes if (p := _table_rewrite(e.spec))})
    return replace(unit, rewrites={n: tables[n] for n in names}) if names else unit


def eval_units(
    source: str,
    suites: list[str],
    labels: list[str],
    gammas: list[float],
    episodes_per_task: int,
    seed: int = 0,
    batch: int = 10,
    flow_steps: int | None = None,
    name: str = "policy",
    rewrites: tuple[str, Any] | None = None,
) -> list[Unit]:
    """Units evaluating any policy ``source`` (see ``policy_source``) on suites x perturbations x gammas.

    Episodes land in the report's tables by their labels: Table 1's columns under "destructive",
    R0-R4 under "obfuscated", and every gamma under "gamma" when more than one steered gamma is given.
    ``rewrites`` = (name, spec) of a rewrite source (see ``rewrite_sources``): R0-R4 and Multi then
    come from it rather than from the grammar.
    """
    rewrite_from = GRAMMAR if rewrites is None else rewrites[0]
    config = {"rewrites": {} if rewrites is None or rewrites[1] is None else {rewrites[0]: rewrites[1]}}
    obfuscated = set(OBFUSCATED_LABELS)
    steered = [g for g in gammas if g != 1.0]
    main = steered[0] if steered else None
    units = []
    for s_name in suites:
        s = get_suite(s_name)
        for g in gammas:
            eps, experiments = [], {}
            for label in labels:
                spec = rewrite_spec(label, rewrite_from)
                for t in get_tasks(s.name):
                    for k in range(episodes_per_task):
                        seed_k = episode_seed(s.name, t.index, k, spec, seed)
                        ep = Episode(s.name, t.index, k, label, spec, name, float(g), flow_steps, seed_k)
                        ex = []
                        if g in (1.0, main):
                            ex.append("obfuscated" if label in obfuscated else "destructive")
                        if len(steered) > 1 and label not in obfuscated:
                            ex.append("gamma")
                        eps.append(ep)
                        experiments[ep.key] = tuple(ex)
            units += _chunked(
                f"{s.name}/{name}/gamma{g:g}",
                eps,
                experiments,
                batch,
                source=source,
                policy=name,
                training="plain",
                head="",
                adapt_steps=None,
                gamma=float(g),
                flow_steps=flow_steps,
            )
    tables = rewrite_tables(config, [e for u in units for e in u.episodes])
    return [with_tables(u, tables) for u in units]
