"""The benchmark's configuration: a preset YAML (quick.yaml, full.yaml) with a user's file merged over it."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import yaml

from rss_gym.language.rewrite_sources import rewrite_source, rewrite_table
from rss_gym.tasks import suite, tasks

PRESETS = ("quick", "full")

# The paper's column labels and the perturbation each stands for.
PERTURBATION_LABELS = {
    "Origin": "origin",
    "Multi": "multi",
    "Blank": "blank",
    "Rand": "rand",
    "M2": "mask:p=0.2",
    "M4": "mask:p=0.4",
    "M6": "mask:p=0.6",
    "M8": "mask:p=0.8",
    "Simple": "simple",
    "Swap": "swap",
    "R0": "r0",
    "R1": "r1",
    "R2": "r2",
    "R3": "r3",
    "R4": "r4",
}
TRAININGS = ("plain", "mcsi")
OBFUSCATED_LABELS = ("R0", "R1", "R2", "R3", "R4")  # Table 2; the other labels belong to Table 1
# The columns a rewrite source other than the grammar provides, and their variants in its table.
REWRITE_VARIANTS = {**{label: label.lower() for label in OBFUSCATED_LABELS}, "Multi": "multi"}
METHODS = ("base", "+RAS", "+MCSI", "+RAS & MCSI")


def _preset(name: str) -> dict[str, Any]:
    return yaml.safe_load((Path(__file__).with_name(f"{name}.yaml")).read_text())


def _merge(base: dict, over: dict, where: str = "") -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if key not in base:
            raise ValueError(f"unknown config key {where + key!r}; valid keys here: {sorted(base)}")
        if isinstance(base[key], dict) and not base[key] and isinstance(value, dict):
            out[key] = {**copy.deepcopy(base[key]), **copy.deepcopy(value)}  # an open mapping (rewrites)
        elif isinstance(base[key], dict) and isinstance(value, dict):
            out[key] = _merge(base[key], value, f"{where}{key}.")
        else:
            _check_kind(where + key, base[key], value)
            out[key] = copy.deepcopy(value)
    return out


def _check_kind(key: str, default: Any, value: Any) -> None:
    """A value must be of its default's kind (a number for a number, a list for a list...);
    ``null`` switches off what may be off (an experiment, the demo cache)."""
    if value is None or default is None:
        if value is None and isinstance(default, (bool, int, float, list)):
            raise ValueError(f"config key {key!r} cannot be null (default: {default!r})")
        return
    if isinstance(default, bool):
        ok, kind = isinstance(value, bool), "true or false"
    elif isinstance(default, (int, float)):
        ok, kind = isinstance(value, (int, float)) and not isinstance(value, bool), "a number"
        if ok and isinstance(default, int) and not isinstance(value, int) and not float(value).is_integer():
            ok, kind = False, "a whole number"
    elif isinstance(default, list):
        ok, kind = isinstance(value, list), "a list"
    elif isinstance(default, dict):
        ok, kind = isinstance(value, dict), "a mapping (or null to switch it off)"
    else:
        ok, kind = isinstance(value, str), "a string"
    if not ok:
        raise ValueError(f"config key {key!r} must be {kind}, got {value!r} (default: {default!r})")


def perturbation_spec(label: str) -> str:
    """The perturbation spec of a column label (``"M2"`` -> ``"mask:p=0.2"``); a spec stands for itself."""
    if label in PERTURBATION_LABELS:
        return PERTURBATION_LABELS[label]
    from rss_gym.language.registry import parse_spec

    try:
        parse_spec(label)
    except ValueError as e:
        raise ValueError(
            f"unknown perturbation {label!r}; valid labels: {list(PERTURBATION_LABELS)}, or a spec ({e})"
        ) from None
    return label


def load_config(path: str | Path | None = None, preset: str = "quick", **overrides: Any) -> dict[str, Any]:
    """The preset's config with the file at ``path`` (if any) and ``overrides`` merged over it, validated."""
    user: dict[str, Any] = {}
    if path is not None:
        user = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(user, dict):
            raise ValueError(f"{path}: a benchmark config is a mapping, got {type(user).__name__}")
        preset = user.get("preset", preset)
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; valid presets: {list(PRESETS)}")
    config = _preset("quick")
    if preset != "quick":
        config = _merge(config, _preset(preset))
    config = _merge(config, user)
    config = _merge(config, overrides)
    validate(config)
    return config


def validate(config: dict[str, Any]) -> None:
    from rss_gym.policies.base import HEADS, NULLS, TEXT_ENCODERS
    from rss_gym.tasks import suite, tasks

    for name in config["suites"]:
        suite(name)  # raises, naming the valid suites
    if config["policy"]["head"] not in HEADS:
        raise ValueError(f"unknown policy.head {config['policy']['head']!r}; valid heads: {list(HEADS)}")
    if config["policy"]["text_encoder"] not in TEXT_ENCODERS:
        raise ValueError(
            f"unknown policy.text_encoder {config['policy']['text_encoder']!r}; valid: {list(TEXT_ENCODERS)}"
        )
    if config["policy"]["null_instruction"] not in NULLS:
        raise ValueError(
            f"unknown policy.null_instruction {config['policy']['null_instruction']!r}; valid: {list(NULLS)}"
        )
    if config["eval"]["gamma"] <= 1.0:
        raise ValueError(f"eval.gamma must be > 1 (1 is no steering), got {config['eval']['gamma']}")
    for key in ("episodes_per_task", "batch"):
        if int(config["eval"][key]) < 1:
            raise ValueError(f"eval.{key} must be >= 1, got {config['eval'][key]}")
    ex = config["experiments"]
    for name in ("destructive", "obfuscated"):
        if ex.get(name):
            for s in ex[name]["suites"]:
                suite(s)
            for label in ex[name]["perturbations"]:
                perturbation_spec(label)
    for name in ("ood", "gamma", "flow_steps"):
        if ex.get(name):
            suite(ex[name]["suite"])
    if ex.get("gamma"):
        bad = [t for t in ex["gamma"]["trainings"] if t not in TRAININGS]
        if bad:
            raise ValueError(f"unknown experiments.gamma.trainings {bad}; valid: {list(TRAININGS)}")
    if ex.get("teacher"):
        _validate_sources(config, ex["teacher"], ex["teacher"]["sources"], "teacher")
        bad = [m for m in ex["teacher"]["methods"] if m not in METHODS]
        if bad:
            raise ValueError(f"unknown experiments.teacher.methods {bad}; valid: {list(METHODS)}")
    if ex.get("mcsi_teachers"):
        m = ex["mcsi_teachers"]
        _validate_sources(config, m, m["sources"], "mcsi_teachers")
        _validate_sources(config, m, m["teachers"], "mcsi_teachers", as_teachers=True)
    if ex.get("ood"):
        heldout = [t for t in tasks(ex["ood"]["suite"]) if t.split == "heldout"]
        if not heldout:
            raise ValueError(f"suite {ex['ood']['suite']!r} holds out no task for the OOD experiment")
    workers = config.get("workers")
    if workers is not None and int(workers) < 1:
        raise ValueError(f"workers must be >= 1 or null, got {workers}")


def _validate_sources(
    config: dict[str, Any], experiment: dict, names: list, where: str, as_teachers: bool = False
) -> None:
    """An experiment's rewrite sources exist and, for a file, cover its suite's tasks (read now; an
    endpoint is asked later, once, before any episode)."""
    key = "teachers" if as_teachers else "sources"
    name = suite(experiment["suite"]).name
    bad = [p for p in experiment["perturbations"] if p not in REWRITE_VARIANTS]
    if bad:
        raise ValueError(f"experiments.{where}.perturbations {bad}: a rewrite source gives {list(REWRITE_VARIANTS)}")
    if not names:
        raise ValueError(f"experiments.{where}.{key} is empty; give at least one")
    defined = config.get("rewrites") or {}
    variants = ["multi"] if as_teachers else [REWRITE_VARIANTS[p] for p in experiment["perturbations"]]
    for source_name in names:
        if not re.fullmatch(r"[A-Za-z0-9_-]+", str(source_name)):
            raise ValueError(f"rewrite source name {source_name!r}: use letters, digits, '_' and '-'")
        source = rewrite_source(source_name, defined.get(source_name))
        if source.kind == "file":
            rewrite_table(source, [x.instruction for x in tasks(name)], variants)
