"""Rewrite sources: the packaged hand-written table, file and endpoint sources, and their use in evaluation."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import yaml
from test_teachers import _ChatServer

import rss_gym
from rss_gym.evaluation.results import read_rows
from rss_gym.instruction_space import INSTRUCTION_CHARSET
from rss_gym.language import perturb
from rss_gym.language.rewrite_sources import PACKAGED, rewrite_source, rewrite_table
from rss_gym.language.teachers.base import VARIANTS
from rss_gym.wrappers import InstructionNoise

HERE = Path(__file__).parent
GOAL = [t.instruction for t in rss_gym.tasks("goal")]


def test_the_handwritten_table_covers_goal_in_wording_the_grammar_cannot_produce():
    table = yaml.safe_load(PACKAGED["handwritten"].read_text())
    assert sorted(table) == sorted(GOAL)
    for instruction, variants in table.items():
        assert set(variants) == set(VARIANTS)
        for variant, rewrites in variants.items():
            assert len(rewrites) >= 4 and len(set(rewrites)) == len(rewrites), (instruction, variant)
            for r in rewrites:
                assert set(r) <= set(INSTRUCTION_CHARSET) and r.lower() != instruction
        # what the grammar writes for this task, under many seeds: none of it is in the table
        grammar = {
            perturb(v, instruction, seed=s, distractors=("the bowl", "the button")).lower()
            for v in VARIANTS
            for s in range(150)
        }
        written = {r.lower() for rs in variants.values() for r in rs}
        assert not written & grammar, written & grammar


def test_a_file_source_names_what_it_lacks(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump({GOAL[0]: {"r1": ["a", "b"], "r2": ["c"]}, GOAL[1]: {"r1": ["d"]}}))
    source = rewrite_source("mine", {"file": str(path)})
    assert rewrite_table(source, GOAL[:2], ["r1"]) == {GOAL[0]: {"r1": ["a", "b"]}, GOAL[1]: {"r1": ["d"]}}
    with pytest.raises(ValueError, match=rf"no rewrites for r2 of '{GOAL[1]}'"):
        rewrite_table(source, GOAL[:2], ["r1", "r2"])
    with pytest.raises(ValueError, match=rf"r1 of '{GOAL[2]}'"):
        rewrite_table(source, GOAL[:3], ["r1"])
    with pytest.raises(ValueError, match="unknown rewrite source 'nope'"):
        rewrite_source("nope")
    with pytest.raises(FileNotFoundError, match="no table file"):
        rewrite_source("mine", {"file": str(tmp_path / "missing.yaml")})
    with pytest.raises(ValueError, match="http needs a model"):
        rewrite_source("llm", {"http": {"base_url": "http://127.0.0.1:1/v1"}})


def test_instruction_noise_draws_from_a_rewrite_table_by_seed():
    table = rewrite_table(rewrite_source("handwritten"), GOAL, ["r2"])
    seen = set()
    for seed in range(12):
        env = InstructionNoise(
            gym.make("rss_gym/TabletopGoal-v0", task=7),
            "rewrite:source=handwritten,variant=r2",
            rewrites={"handwritten": table},
        )
        obs, info = env.reset(seed=seed)
        assert obs["instruction"] in table["press the button"]["r2"]
        assert env.reset(seed=seed)[0]["instruction"] == obs["instruction"]  # the same seed, the same draw
        seen.add(obs["instruction"])
    assert len(seen) > 1
    env = InstructionNoise(gym.make("rss_gym/TabletopGoal-v0", task=7), "rewrite:source=mine,variant=r2")
    with pytest.raises(ValueError, match="no rewrite table 'mine' was given"):
        env.reset(seed=0)
    # the grammar as a source is the grammar's own perturbation
    assert perturb("rewrite:source=grammar,variant=r1", GOAL[0], seed=3) == perturb("r1", GOAL[0], seed=3)


def _eval(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(HERE)}
    cmd = [sys.executable, "-m", "rss_gym", "eval", "--policy", "benchmark_fixtures.user_policy:make", *args]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)


def test_eval_on_ones_own_rewrites_and_a_bad_table_fails_before_any_episode(tmp_path):
    table = {t: {"r1": [f"{t}, said the lab manager"], "r2": [f"{t} (the coloured one)"]} for t in GOAL}
    path = tmp_path / "my_table.yaml"
    path.write_text(yaml.safe_dump(table))
    out = tmp_path / "run"
    common = ["--suites", "goal", "--perturbations", "Origin,R1,R2", "--gammas", "1.0", "--episodes", "1"]
    done = _eval(*common, "--rewrites", str(path), "--out", str(out), "--workers", "1")
    assert done.returncode == 0, done.stderr
    rows = read_rows(out / "results.jsonl")
    assert len(rows) == 30
    for r in rows:
        if r.perturbation == "Origin":
            assert r.instruction == r.instruction_original
        else:
            assert [r.instruction] == table[r.instruction_original][r.perturbation.lower()]
            assert r.perturbation_spec == f"rewrite:source=my_table,variant={r.perturbation.lower()}"
    assert json.loads((out / "run.json").read_text())["config"]["rewrites"] == {"my_table": {"file": str(path)}}
    del table[GOAL[4]]["r2"]
    path.write_text(yaml.safe_dump(table))
    bad = _eval(*common, "--rewrites", str(path), "--out", str(tmp_path / "bad"))
    assert (
        bad.returncode == 1 and f"no rewrites for r2 of '{GOAL[4]}'" in bad.stderr and "Traceback (" not in bad.stderr
    )
    assert not (tmp_path / "bad" / "results.jsonl").exists()  # refused before any episode


def test_an_endpoint_source_is_asked_once_and_then_read_from_its_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    answers = [(200, json.dumps([f"rewrite {i} a", f"rewrite {i} b"])) for i in range(4)]
    with _ChatServer(answers) as srv:
        source = rewrite_source("llm", {"http": {"base_url": srv.url, "model": "m", "k": 2, "min_similarity": None}})
        first = rewrite_table(source, GOAL[:2], ["r1", "r3"])
        assert len(srv.requests) == 4 and first[GOAL[0]]["r1"] == ["rewrite 0 a", "rewrite 0 b"]
        assert rewrite_table(source, GOAL[:2], ["r1", "r3"]) == first
        assert len(srv.requests) == 4, "a rerun must ask nothing"


def test_an_endpoint_answer_that_drifts_from_the_task_is_dropped(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    drifted = json.dumps(["The weather in Lisbon is mild in spring."])
    answer = json.dumps(["The weather in Lisbon is mild in spring.", "set the red cube down onto the plate"])
    with _ChatServer([(200, drifted), (200, answer)]) as srv:
        source = rewrite_source("llm", {"http": {"base_url": srv.url, "model": "m", "k": 1}})
        assert dict(source.http)["min_similarity"] == 0.4
        assert rewrite_table(source, GOAL[:1], ["r0"]) == {GOAL[0]: {"r0": ["set the red cube down onto the plate"]}}
        assert len(srv.requests) == 2  # the drifted answer was dropped and more asked for


def test_every_hand_written_rewrite_passes_the_endpoints_similarity_filter():
    from rss_gym.language import FileTeacher, SimilarityFilter
    from rss_gym.language.rewrite_sources import MIN_SIMILARITY

    table = yaml.safe_load(PACKAGED["handwritten"].read_text())
    check = SimilarityFilter(FileTeacher(PACKAGED["handwritten"]), MIN_SIMILARITY)
    lowest = min(min(check.similarities(i, rs)) for i, vs in table.items() for rs in vs.values())
    assert lowest >= MIN_SIMILARITY
