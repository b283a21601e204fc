"""The packaged configs of the paper's other tables (Table 4, Table 6, the denoising-steps
ablation): each plans its own policies and cells at >= 50 episodes a cell and nothing else, and
each runs end to end at a tiny scale."""

from __future__ import annotations

from collections import Counter

import pytest

from rss_gym.benchmark import load_config, run_benchmark
from rss_gym.benchmark.cost import jobs_beside
from rss_gym.benchmark.packaged import packaged_config, tables
from rss_gym.benchmark.plan import build_units, policy_jobs, training_waves
from rss_gym.evaluation.results import read_rows

GOAL_TABLES = {
    "table4-ood": {
        "policies": {f"ood-{t}{a}" for t in ("base", "mcsi") for a in ("", "-10", "-100", "-1000")},
        "cells": 2 * 3 * 2,  # trainings x adaptation steps x (unsteered, steered)
        "experiment": "ood",
        "section": "## Table 4",
    },
    "table6-mcsi-teachers": {
        "policies": {"mcsi-grammar", "mcsi-handwritten"},
        "cells": 2 * 2 * 4,  # teachers x rewrite sources x R1-R4
        "experiment": "mcsi_teachers",
        "section": "## Table 6",
    },
    "denoising-steps": {
        "policies": {"flow"},
        "cells": 4 * 10,  # step counts x Table 1's perturbations
        "experiment": "flow_steps",
        "section": "## Denoising-steps ablation",
    },
}

# The tiny scale: one demonstration per task, a few steps, one episode a task, fewer cells.
TINY = {
    "demos": {"episodes_per_task": 1},  # cached in the module's folder: collected once
    "train": {"steps": 10, "mcsi_k": 2, "mcsi_batch_size": 16, "batch_size": 16, "lr": 1.0e-3},
    "policy": {"hidden": 32},
    "eval": {"batch": 10},
    "workers": 2,
}
TINY_EXPERIMENT = {
    "table4-ood": {"ood": {"adapt_steps": [2], "adapt_demos": 1, "episodes_per_task": 1}},
    "table6-mcsi-teachers": {"mcsi_teachers": {"sources": ["handwritten"], "perturbations": ["R2"], "episodes_per_task": 1}},
    "denoising-steps": {"flow_steps": {"steps": [2, 3]}},
}  # fmt: skip
TINY_POLICIES = {
    "table4-ood": {"ood-base", "ood-mcsi", "ood-base-2", "ood-mcsi-2"},
    "table6-mcsi-teachers": {"mcsi-grammar", "mcsi-handwritten"},
    "denoising-steps": {"flow"},
}


def test_every_table_config_is_listed():
    assert tables() == sorted(GOAL_TABLES)


@pytest.mark.parametrize("name", sorted(GOAL_TABLES))
def test_a_table_config_plans_its_policies_and_cells_alone_at_50_episodes_a_cell(name):
    want = GOAL_TABLES[name]
    config = load_config(packaged_config(name), preset="quick")
    quick = load_config(preset="quick")
    assert config.train == quick.train and config.demos == quick.demos  # the quick recipe
    jobs = policy_jobs(config)
    assert {j.name for j in jobs} == want["policies"] and {j.suite for j in jobs} == {"goal"}
    episodes = [ep for u in build_units(config, "policies") for ep in u.episodes]
    assert {x for u in build_units(config, "policies") for e in u.experiments.values() for x in e} == {
        want["experiment"]
    }
    cells = Counter((ep.policy, ep.gamma, ep.flow_steps, ep.episode.perturbation) for ep in episodes)
    assert len(cells) == want["cells"] and min(cells.values()) >= 50, cells
    if name == "denoising-steps":
        (flow,) = jobs
        assert flow.head == "flow" and (config.policy.horizon, config.policy.execute) == (10, 5)
        assert {ep.flow_steps for ep in episodes} == {5, 10, 15, 20} and {ep.gamma for ep in episodes} == {1.5}


def test_the_estimate_times_table_4s_adaptation_steps_with_as_many_jobs_beside_as_train_at_once():
    """Table 4's second wave holds six adaptations: on two workers two train at a time, so its
    training step is timed with one job beside it, not five (which had made the estimate 2.7x the
    run's training time)."""
    config = load_config(packaged_config("table4-ood"), preset="quick")
    waves = training_waves(config, workers=2, cores=2)
    assert [len(w) for w, _ in waves] == [2, 6] and {t for _, t in waves} == {1}
    assert jobs_beside(waves, "tokens", 1, workers=2) == 1
    assert jobs_beside(waves, "tokens", 1, workers=8) == 5
    assert jobs_beside(training_waves(config, workers=1, cores=2), "tokens", 2, workers=1) == 0


@pytest.fixture(scope="module")
def demo_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("demos")


@pytest.mark.parametrize("name", sorted(GOAL_TABLES))
def test_a_table_config_runs_end_to_end_at_a_tiny_scale(name, tmp_path, demo_cache):
    want = GOAL_TABLES[name]
    tiny = {**TINY, "demos": {**TINY["demos"], "cache": str(demo_cache)}}
    config = load_config(packaged_config(name), preset="quick", **tiny, experiments=TINY_EXPERIMENT[name])
    report = run_benchmark(config, tmp_path / name, backend="local")
    rows = read_rows(tmp_path / name / "results.jsonl")
    assert rows and all(r.error is None for r in rows)
    assert {x for r in rows for x in r.experiments} == {want["experiment"]}
    text = report.read_text()
    assert want["section"] in text and "## Table 1" not in text
    trained = {p.name for p in (tmp_path / name / "policies" / "goal").iterdir()}
    assert trained == TINY_POLICIES[name]
    # the groups a table sets side by side, each against the first with the interval of the difference
    first, other, n = {
        "table4-ood": (None, None, 0),
        "table6-mcsi-teachers": (
            "teacher against grammar",
            "handwritten",
            sum(r.policy == "mcsi-grammar" for r in rows),
        ),
        "denoising-steps": ("step count against 2 steps", "3 steps", sum(r.flow_steps == 3 for r in rows)),
    }[name]
    if first is not None:
        line = next(x for x in text.splitlines() if x.startswith(f"Each {first} ("))
        assert f"{other} " in line and f"(n = {n})" in line and n > 0
