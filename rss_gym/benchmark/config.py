"""The benchmark's configuration: a preset YAML (quick.yaml, full.yaml) with a user's file merged over
it, read into a tree of dataclasses (:class:`BenchmarkConfig`) and validated.

Every key's kind comes from its field's type: an unknown key, or a value of the wrong kind, is an
error naming the key and what is valid there. An experiment set to ``null`` is off.
"""

from __future__ import annotations

import copy
import dataclasses
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rss_gym.benchmark.bench_suites import bench_suite, check_one_kind, is_libero
from rss_gym.evaluation.labels import METHODS, OBFUSCATED_LABELS, REWRITE_VARIANTS, TRAININGS, perturbation_spec
from rss_gym.language.rewrite_sources import rewrite_source, rewrite_table
from rss_gym.policies.base import HEADS, NULLS, TEXT_ENCODERS
from rss_gym.policies.dagger import DaggerConfig
from rss_gym.tasks import suite, tasks

PRESETS = ("quick", "full")

__all__ = [
    "METHODS",
    "OBFUSCATED_LABELS",
    "PRESETS",
    "REWRITE_VARIANTS",
    "TRAININGS",
    "BenchmarkConfig",
    "load_config",
    "perturbation_spec",
]


@dataclass(frozen=True)
class Demos:
    episodes_per_task: int  # successful expert demonstrations per task
    noise: float  # expert action noise
    cache: str | None  # demonstrations are reused across runs from here (None: kept in the run)


@dataclass(frozen=True)
class Policy:
    head: str
    text_encoder: str
    hidden: int
    null_instruction: str
    pointer: bool
    horizon: int = 8  # the flow head's action chunk (the other heads predict one action)
    execute: int = 1  # the flow head: actions of each chunk executed before it is asked again
    observation: str = "state"  # one of OBSERVATIONS
    image_size: int = 64  # observation "vla": the cameras' square size


@dataclass(frozen=True)
class Train:
    steps: int
    batch_size: int
    lr: float
    mcsi_k: int
    mcsi_draws: int
    mcsi_batch_size: int
    cond_dropout: float


@dataclass(frozen=True)
class Dagger:
    """DAgger rounds after each shared policy's BC training (see ``rss_gym.policies.dagger``)."""

    rounds: int
    episodes_per_task: int  # policy rollouts per task and round, labelled by the expert
    steps: int  # fine-tuning steps per round
    mode: str  # finetune | retrain
    beta: float  # probability of executing the expert's action in round 1 (times beta_decay each round)
    beta_decay: float

    def to_config(self) -> DaggerConfig:
        """The library's :class:`DaggerConfig` of these rounds (which checks the values)."""
        return DaggerConfig(**dataclasses.asdict(self))


@dataclass(frozen=True)
class Eval:
    episodes_per_task: int
    gamma: float  # the steering coefficient of +RAS and +RAS & MCSI
    batch: int  # episodes run in lockstep per work unit


@dataclass(frozen=True)
class SuitesExperiment:
    """Table 1 (destructive) or Table 2 (obfuscated): the four methods on these suites and columns."""

    suites: list[str]
    perturbations: list[str]
    episodes_per_task: int | None = None  # None: eval.episodes_per_task


@dataclass(frozen=True)
class TeacherExperiment:
    """Table 5: the same policies under R1-R4 from each rewrite source."""

    suite: str
    sources: list[str]
    perturbations: list[str]
    methods: list[str]
    episodes_per_task: int | None = None


@dataclass(frozen=True)
class McsiTeachersExperiment:
    """Table 6: one MCSI policy per teacher, all evaluated on the same cells."""

    suite: str
    teachers: list[str]
    sources: list[str]
    perturbations: list[str]
    episodes_per_task: int | None = None


@dataclass(frozen=True)
class OodExperiment:
    """Table 4: trained without the held-out tasks, adapted on a few of their demonstrations."""

    suite: str
    adapt_steps: list[int]
    adapt_demos: int
    episodes_per_task: int


@dataclass(frozen=True)
class GammaExperiment:
    suite: str
    gammas: list[float]
    trainings: list[str]
    episodes_per_task: int | None = None


@dataclass(frozen=True)
class FlowStepsExperiment:
    suite: str
    steps: list[int]


@dataclass(frozen=True)
class Experiments:
    destructive: SuitesExperiment | None
    obfuscated: SuitesExperiment | None
    teacher: TeacherExperiment | None
    mcsi_teachers: McsiTeachersExperiment | None
    ood: OodExperiment | None
    gamma: GammaExperiment | None
    flow_steps: FlowStepsExperiment | None


@dataclass(frozen=True)
class Videos:
    count: int
    suite: str
    perturbation: str
    size: int


@dataclass(frozen=True)
class BenchmarkConfig:
    """A benchmark run's whole configuration (the preset's YAML documents every key)."""

    preset: str
    seed: int
    suites: list[str]
    demos: Demos
    policy: Policy
    train: Train
    eval: Eval
    dagger: Dagger | None = None  # None: behaviour cloning on the demonstrations only
    rewrites: dict[str, Any] = field(default_factory=dict)  # rewrite sources by name (see rewrite_sources)
    experiments: Experiments | None = None
    videos: Videos | None = None
    workers: int | None = None  # local processes (None: one per core)
    name: str | None = None  # the run's folder under --runs (None: the preset's name)

    def to_dict(self) -> dict[str, Any]:
        """The config as the plain mapping its YAML holds (saved in the run, compared on resume)."""
        return dataclasses.asdict(self)


def _preset(name: str) -> dict[str, Any]:
    return yaml.safe_load((Path(__file__).with_name(f"{name}.yaml")).read_text())


def _merge(base: dict, over: dict) -> dict:
    """``over`` merged into ``base``, key by key (a mapping over a mapping is merged in turn)."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(out.get(key), dict) and isinstance(value, dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _kind(hint: Any) -> str:
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return "a mapping"
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _kind(a) for a in typing.get_args(hint))
    return {
        bool: "true or false",
        int: "a whole number",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a mapping",
    }.get(origin or hint, str(hint))


def _read(hint: Any, value: Any, key: str) -> Any:
    """``value`` read as ``hint`` (a dataclass, a union with None, list[...], a scalar), or an error naming ``key``."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        if value is None:
            raise ValueError(f"config key {key!r} cannot be null; it must be {_kind(inner)}")
        return _read(inner, value, key)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ValueError(f"config key {key!r} must be a mapping (or null where it may be off), got {value!r}")
        return _build(hint, value, key + ".")
    ok = {
        bool: isinstance(value, bool),
        int: isinstance(value, int) and not isinstance(value, bool),
        float: isinstance(value, (int, float)) and not isinstance(value, bool),
        str: isinstance(value, str),
        list: isinstance(value, list),
        dict: isinstance(value, dict),
    }[origin or hint]
    if not ok and (origin or hint) is int and isinstance(value, float) and value.is_integer():
        return int(value)
    if not ok:
        raise ValueError(f"config key {key!r} must be {_kind(hint)}, got {value!r}")
    if origin is list:
        (item,) = typing.get_args(hint)
        return [_read(item, v, f"{key}[{i}]") for i, v in enumerate(value)]
    return float(value) if hint is float else value


def _build(cls: type, data: dict[str, Any], where: str = "") -> Any:
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = [k for k in data if k not in names]
    if unknown:
        raise ValueError(f"unknown config key {where + unknown[0]!r}; valid keys here: {sorted(names)}")
    required = [
        f.name
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    missing = [k for k in required if k not in data]
    if missing:
        raise ValueError(f"config key {where.rstrip('.') or 'the config'!r} needs {missing}")
    return cls(**{k: _read(hints[k], v, where + k) for k, v in data.items()})


def load_config(path: str | Path | None = None, preset: str = "quick", **overrides: Any) -> BenchmarkConfig:
    """The preset's config with the file at ``path`` (if any) and ``overrides`` merged over it, validated."""
    user: dict[str, Any] = {}
    if path is not None:
        user = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(user, dict):
            raise ValueError(f"{path}: a benchmark config is a mapping, got {type(user).__name__}")
        preset = user.get("preset", preset)
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; valid presets: {list(PRESETS)}")
    data = _preset("quick")
    if preset != "quick":
        data = _merge(data, _preset(preset))
    data = _merge(_merge(data, user), overrides)
    config = _build(BenchmarkConfig, data)
    validate(config)
    return config


#: What the shared policies read: "state", every object's and zone's coordinates (and the
#: robot's); "vla", what a VLA reads, the agentview and wrist cameras and the robot's own state
OBSERVATIONS = ("state", "vla")


def validate(config: BenchmarkConfig) -> None:
    """Every name the config uses exists: suites, heads, encoders, labels, trainings, methods, sources."""
    for name in config.suites:
        bench_suite(name)  # raises, naming the valid suites
    p = config.policy
    for key, value, valid in (
        ("head", p.head, HEADS),
        ("text_encoder", p.text_encoder, TEXT_ENCODERS),
        ("null_instruction", p.null_instruction, NULLS),
    ):
        if value not in valid:
            raise ValueError(f"unknown policy.{key} {value!r}; valid: {list(valid)}")
    if p.observation not in OBSERVATIONS:
        raise ValueError(f"unknown policy.observation {p.observation!r}; valid: {list(OBSERVATIONS)}")
    if p.observation == "vla":
        if p.pointer:
            raise ValueError(
                "policy.observation 'vla' holds no object coordinates for the pointer to attend over; set policy.pointer: false"
            )
        if any(is_libero(s) for s in config.suites):
            raise ValueError(
                "policy.observation 'vla' runs on the Tabletop suites; on LIBERO the benchmark reads states"
            )
    if not 1 <= p.execute <= p.horizon:
        raise ValueError(f"policy.execute must be in [1, policy.horizon={p.horizon}], got {p.execute}")
    if not 0.0 <= config.train.cond_dropout < 1.0:
        raise ValueError(f"train.cond_dropout must be in [0, 1), got {config.train.cond_dropout}")
    if config.dagger is not None:
        try:
            config.dagger.to_config()
        except ValueError as e:
            raise ValueError(f"config key 'dagger': {e}") from None
    if config.eval.gamma <= 1.0:
        raise ValueError(f"eval.gamma must be > 1 (1 is no steering), got {config.eval.gamma}")
    _check_counts(config)
    ex = config.experiments or Experiments(None, None, None, None, None, None, None)
    used = list(config.suites)
    for name in ("destructive", "obfuscated"):
        if e := getattr(ex, name):
            for s in e.suites:
                bench_suite(s)
            used += e.suites
            for label in e.perturbations:
                perturbation_spec(label)
    for e in (ex.ood, ex.gamma, ex.flow_steps, ex.teacher, ex.mcsi_teachers):
        if e:
            bench_suite(e.suite)
            used.append(e.suite)
    check_one_kind(used)
    if config.videos and config.videos.count and is_libero(config.videos.suite):
        raise ValueError(
            f"videos.suite {config.videos.suite!r}: the benchmark films Tabletop suites only; set videos: null"
        )
    for e in (ex.ood, ex.flow_steps, ex.teacher, ex.mcsi_teachers):
        if e and is_libero(e.suite):
            raise ValueError(
                f"experiment on {e.suite!r}: on LIBERO the benchmark runs Table 1, Table 2 and the gamma ablation "
                "(destructive, obfuscated, gamma); set the others to null"
            )
    if ex.gamma:
        bad = [t for t in ex.gamma.trainings if t not in TRAININGS]
        if bad:
            raise ValueError(f"unknown experiments.gamma.trainings {bad}; valid: {list(TRAININGS)}")
    if ex.teacher:
        _validate_sources(config, ex.teacher, ex.teacher.sources, "teacher")
        bad = [m for m in ex.teacher.methods if m not in METHODS]
        if bad:
            raise ValueError(f"unknown experiments.teacher.methods {bad}; valid: {list(METHODS)}")
    if ex.mcsi_teachers:
        m = ex.mcsi_teachers
        _validate_sources(config, m, m.sources, "mcsi_teachers")
        _validate_sources(config, m, m.teachers, "mcsi_teachers", as_teachers=True)
    if ex.ood and not [t for t in tasks(ex.ood.suite) if t.split == "heldout"]:
        raise ValueError(f"suite {ex.ood.suite!r} holds out no task for the OOD experiment")
    if config.name is not None and not re.fullmatch(r"[A-Za-z0-9_.-]+", config.name):
        raise ValueError(f"name {config.name!r}: a run's folder name, of letters, digits, '_', '.' and '-'")
    if config.workers is not None and config.workers < 1:
        raise ValueError(f"workers must be >= 1 or null, got {config.workers}")


ZERO_ALLOWED = ("seed", "mcsi_draws", "count", "adapt_steps")  # 0 means something: all K, no videos, no adaptation


def _check_counts(node: Any, where: str = "") -> None:
    """Every whole number of the config that counts something is >= 1 (as the CLI's counts are)."""
    for f in dataclasses.fields(node):
        value, key = getattr(node, f.name), where + f.name
        if dataclasses.is_dataclass(value):
            _check_counts(value, key + ".")
        elif f.name in ZERO_ALLOWED or f.name == "workers":  # workers: None or >= 1, checked below
            continue
        else:
            items = value if isinstance(value, list) else [value]
            for item in items:
                if isinstance(item, int) and not isinstance(item, bool) and item < 1:
                    raise ValueError(f"config key {key!r} must be >= 1 (a count), got {value!r}")


def _validate_sources(
    config: BenchmarkConfig,
    experiment: TeacherExperiment | McsiTeachersExperiment,
    names: list[str],
    where: str,
    as_teachers: bool = False,
) -> None:
    """An experiment's rewrite sources exist and, for a file, cover its suite's tasks (read now; an
    endpoint is asked later, once, before any episode)."""
    key = "teachers" if as_teachers else "sources"
    name = suite(experiment.suite).name
    bad = [p for p in experiment.perturbations if p not in REWRITE_VARIANTS]
    if bad:
        raise ValueError(f"experiments.{where}.perturbations {bad}: a rewrite source gives {list(REWRITE_VARIANTS)}")
    if not names:
        raise ValueError(f"experiments.{where}.{key} is empty; give at least one")
    variants = ["multi"] if as_teachers else [REWRITE_VARIANTS[p] for p in experiment.perturbations]
    for source_name in names:
        if not re.fullmatch(r"[A-Za-z0-9_-]+", str(source_name)):
            raise ValueError(f"rewrite source name {source_name!r}: use letters, digits, '_' and '-'")
        source = rewrite_source(source_name, config.rewrites.get(source_name))
        if source.kind == "file":
            rewrite_table(source, [x.instruction for x in tasks(name)], variants)
