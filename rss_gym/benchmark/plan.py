"""What a benchmark run does, worked out from its config before anything runs.

The plan is a list of policies to train (in dependency order) and a list of work units: batches
of episodes that run in lockstep with one policy. An episode is shared by every experiment that
needs it (the gamma ablation's gamma = 1.5 on Goal is Table 1's +RAS on Goal), and its key names
what it is, so a resumed run knows which episodes are done. The units depend only on the config,
so a resumed run re-runs an unfinished unit with exactly the batch it had.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from rss_gym.benchmark.bench_suites import bench_suite, is_libero, libero_env_kwargs, libero_slots
from rss_gym.benchmark.config import BenchmarkConfig
from rss_gym.envs.tabletop.env import state_slots
from rss_gym.evaluation.labels import DESTRUCTIVE_LABELS, method_label, rewrite_spec
from rss_gym.evaluation.units import PolicyEpisode, Unit, cell_episodes, chunked, rewrite_tables, with_tables
from rss_gym.language.rewrite_sources import GRAMMAR
from rss_gym.policies import PolicyConfig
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
    training: str  # one of labels.TRAININGS: base | mcsi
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


def training_waves(config: BenchmarkConfig, workers: int, cores: int) -> list[tuple[list[PolicyJob], int]]:
    """The plan's policies in waves, each with the torch threads of every job in it.

    The jobs of a wave train side by side in up to ``workers`` processes: a job waits for the
    wave after the policy it adapts (``init_from``). On a small CPU two processes of one thread
    each do more optimizer steps together than one process on both threads
    (``benchmarks/speed/training_side_by_side.py``). A shared policy that runs DAgger (whose
    rollouts take the workers themselves) trains alone on the ``cores``, as every job does on one
    worker; the others still train side by side. The waves depend on the plan alone, not on
    which policies exist already, so a resumed run trains each policy on the threads an
    uninterrupted run does (which decides its weights to the bit).
    """
    jobs, waves, done = policy_jobs(config), [], set()
    parallel = max(1, workers)
    while len(done) < len(jobs):
        ready = [
            j for j in jobs if (j.suite, j.name) not in done and (not j.init_from or (j.suite, j.init_from) in done)
        ]
        if not ready:
            raise ValueError(
                f"policies {[j.name for j in jobs if (j.suite, j.name) not in done]} adapt ones not in the plan"
            )
        alone = ready if parallel == 1 else [j for j in ready if runs_dagger(config, j)]
        together = [j for j in ready if j not in alone]
        waves += [([j], cores) for j in alone]
        if together:
            waves.append((together, max(1, cores // min(parallel, len(together)))))
        done |= {(j.suite, j.name) for j in ready}
    return waves


def runs_dagger(config: BenchmarkConfig, job: PolicyJob) -> bool:
    """Whether ``job`` runs DAgger after its BC training: the shared policies do, when the config has it."""
    return config.dagger is not None and job.suite == SHARED


def method_policies(training_gamma: float) -> list[tuple[str, float]]:
    """The paper's four methods as (policy, gamma): base, +RAS, +MCSI, +RAS & MCSI."""
    return [("base", 1.0), ("base", training_gamma), ("mcsi", 1.0), ("mcsi", training_gamma)]


def policy_jobs(config: BenchmarkConfig) -> list[PolicyJob]:
    """Every policy the config's experiments need, each once, in an order that trains parents first.

    The shared policies are named for their training (``base``, ``mcsi``)."""
    ex, head, steps = config.experiments, config.policy.head, config.train.steps
    need: dict[tuple[str, str], PolicyJob] = {}

    def add(job: PolicyJob) -> None:
        need.setdefault((job.suite, job.name), job)

    shared = shared_suites(config)
    trainings = ["base", "mcsi"] if ex.destructive or ex.obfuscated else []
    trainings += [t for t in (ex.gamma.trainings if ex.gamma else []) if t not in trainings]
    for training in trainings:
        add(PolicyJob(SHARED, training, head, training, steps, demo_suites=shared))
    if ex.flow_steps:
        add(PolicyJob(bench_suite(ex.flow_steps.suite).name, "flow", "flow", "base", steps))
    if m := ex.mcsi_teachers:
        for teacher in m.teachers:
            add(PolicyJob(bench_suite(m.suite).name, f"mcsi-{teacher}", head, "mcsi", steps, teacher=teacher))
    if o := ex.ood:
        s = bench_suite(o.suite).name
        for training in ("base", "mcsi"):
            pre = f"ood-{training}"
            add(PolicyJob(s, pre, head, training, steps, split="train"))
            for a in o.adapt_steps:
                add(PolicyJob(s, f"{pre}-{a}", head, training, a, "heldout", pre, o.adapt_demos, a))
    return list(need.values())


def demo_suites(jobs: list[PolicyJob]) -> list[str]:
    """The suites whose demonstrations the policies of ``jobs`` train on, in order."""
    return list(dict.fromkeys(s for j in jobs for s in j.trains_on))


def action_horizon(config: BenchmarkConfig, head: str) -> int:
    """The actions a policy with ``head`` predicts per call: ``policy.horizon`` for flow, else one."""
    return config.policy.horizon if head == "flow" else 1


def env_kwargs(config: BenchmarkConfig) -> dict:
    """What the run makes its envs with beyond the obs mode: on LIBERO, the objects of every
    LIBERO suite it trains on in the state (one layout for the shared policies); for a VLA's
    observation, no objects in the state."""
    if config.policy.observation == "vla":
        return {"object_states": False}
    return libero_env_kwargs([s for s in shared_suites(config) if is_libero(s)])


def observation(config: BenchmarkConfig) -> dict:
    """The obs mode the run makes its envs with, as ``gym.make`` takes it: the state alone (the
    envs' default), or for a VLA's observation both cameras at ``policy.image_size``."""
    if config.policy.observation == "vla":
        return {"obs_mode": "state+pixels", "image_size": config.policy.image_size, "wrist_camera": True}
    return {}


def policy_config(config: BenchmarkConfig, head: str, state_dim: int, action_dim: int = 4) -> PolicyConfig:
    """The architecture of a freshly trained policy of the run with ``head``."""
    p, kwargs, seen = config.policy, env_kwargs(config), observation(config)
    slots = (libero_slots(kwargs["object_states"]) if kwargs else state_slots()) if p.pointer else None
    size = seen.get("image_size")
    return PolicyConfig(
        head=head,
        state_dim=state_dim,
        image_size=(size, size) if size else None,
        cameras=["image", "wrist_image"] if seen.get("wrist_camera") else None,
        action_dim=action_dim,
        horizon=action_horizon(config, head),
        execute=p.execute if head == "flow" else 1,
        text_encoder=p.text_encoder,
        hidden=p.hidden,
        null_instruction=p.null_instruction,
        slots=slots,  # the same in every suite
        env_kwargs=kwargs,
    )


def shared_suites(config: BenchmarkConfig) -> tuple[str, ...]:
    """The suites the shared policies train on: every suite the main tables and the gamma ablation use."""
    ex = config.experiments
    names = [s for e in (ex.destructive, ex.obfuscated) if e for s in e.suites]
    names += [ex.gamma.suite] if ex.gamma else []
    return tuple(dict.fromkeys(bench_suite(s).name for s in names))


def find_job(jobs: dict[tuple[str, str], PolicyJob], suite: str, policy: str) -> PolicyJob:
    """The job of the policy named ``policy`` that a suite's episodes run: the suite's own, else the shared one."""
    return jobs.get((suite, policy)) or jobs[(SHARED, policy)]


def build_units(config: BenchmarkConfig, policy_dir: str) -> list[Unit]:
    """The config's episodes, grouped into lockstep units of at most ``eval.batch`` episodes."""
    ex, seed, gamma = config.experiments, config.seed, config.eval.gamma
    eps_default = config.eval.episodes_per_task
    destructive = ex.destructive.perturbations if ex.destructive else list(DESTRUCTIVE_LABELS)
    wanted: dict[PolicyEpisode, set[str]] = defaultdict(set)

    def add(experiment, suite, labels, policies, episodes, tasks=None, flow_steps=None, source=GRAMMAR):
        episodes = eps_default if episodes is None else episodes
        for label in labels:
            spec = rewrite_spec(label, source)
            for policy, g in policies:
                for ep in cell_episodes(suite, label, spec, policy, g, episodes, seed, tasks, flow_steps):
                    wanted[ep].add(experiment)

    for name in ("destructive", "obfuscated"):
        if e := getattr(ex, name):
            for s in e.suites:
                add(name, s, e.perturbations, method_policies(gamma), e.episodes_per_task)
    if g := ex.gamma:
        policies = [(t, x) for t in g.trainings for x in g.gammas]
        add("gamma", g.suite, destructive, policies, g.episodes_per_task)
    if f := ex.flow_steps:
        for n in f.steps:
            add("flow_steps", f.suite, destructive, [("flow", gamma)], None, flow_steps=n)
    if t := ex.teacher:
        policies = [(p, x) for p, x in method_policies(gamma) if method_label(p, x) in t.methods]
        for source in t.sources:
            add("teacher", t.suite, t.perturbations, policies, t.episodes_per_task, source=source)
    if m := ex.mcsi_teachers:
        policies = [(f"mcsi-{teacher}", 1.0) for teacher in m.teachers]
        for source in m.sources:
            add("mcsi_teachers", m.suite, m.perturbations, policies, m.episodes_per_task, source=source)
    if o := ex.ood:
        heldout = [t.index for t in get_tasks(o.suite) if t.split == "heldout"]
        policies = [(f"ood-{t}-{a}", x) for t in ("base", "mcsi") for a in o.adapt_steps for x in (1.0, gamma)]
        add("ood", o.suite, ["Origin"], policies, o.episodes_per_task, tasks=heldout)

    tables = rewrite_tables(config.rewrites, wanted)
    jobs = {(j.suite, j.name): j for j in policy_jobs(config)}
    groups: dict[tuple, list[PolicyEpisode]] = defaultdict(list)
    for ep in wanted:
        groups[(ep.episode.suite, ep.policy, ep.gamma, ep.flow_steps)].append(ep)
    units = []
    for (suite, policy, g, fs), eps in sorted(
        groups.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2], kv[0][3] or 0)
    ):
        job = find_job(jobs, suite, policy)
        units += chunked(
            f"{suite}/{policy}/gamma{g:g}" + (f"/steps{fs}" if fs else ""),
            eps,
            {ep.key: tuple(sorted(wanted[ep])) for ep in eps},
            config.eval.batch,
            source=f"ckpt:{policy_dir}/{job.suite}/{policy}",
            policy=policy,
            training=job.training,
            head=job.head,
            adapt_steps=job.adapt_steps,
            gamma=g,
            flow_steps=fs,
        )
    return [with_tables(u, tables) for u in units]
