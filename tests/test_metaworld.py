"""Meta-World MT10 with language. Meta-World pins mujoco 3.3.0, so these tests run in the
metaworld venv that .ci/run makes (the main run skips them)."""

import gymnasium as gym
import h5py
import pytest
from click.testing import CliRunner
from gymnasium.utils.env_checker import check_env

pytest.importorskip("metaworld")

import rss_gym  # noqa: E402
from rss_gym.cli import main  # noqa: E402
from rss_gym.envs.metaworld.env import mt10_tasks  # noqa: E402
from rss_gym.wrappers import InstructionNoise  # noqa: E402

ENV = "rss_gym/MetaWorldMT10Lang-v0"


def test_checker_and_unique_instructions():
    env = gym.make(ENV)
    check_env(env.unwrapped, skip_render_check=True)
    phrasings = [p for ps in mt10_tasks().values() for p in ps]
    assert len(mt10_tasks()) == 10 and len(set(phrasings)) == len(phrasings)
    obs, info = env.reset(seed=0, options={"task": "drawer-open-v3"})
    assert obs["instruction"] in mt10_tasks()["drawer-open-v3"] and info["task_id"] == "mt10/drawer-open-v3"
    assert obs["state"].shape == (39,)
    assert len({gym.make(ENV).reset(seed=s)[1]["task_id"] for s in range(30)}) >= 8


@pytest.mark.parametrize("task", range(10))
def test_metaworld_expert_succeeds(task):
    env = gym.make(ENV, task=task)
    wins = 0
    for seed in range(2):
        obs, _ = env.reset(seed=seed)
        expert = rss_gym.expert(env)
        while True:
            obs, _, terminated, truncated, info = env.step(expert.act(obs))
            if terminated or truncated:
                break
        wins += info["is_success"]
    assert wins >= 1


def test_collect_on_mt10_and_instruction_noise(tmp_path):
    out = tmp_path / "mt10.hdf5"
    result = CliRunner().invoke(
        main,
        ["collect", "--env", ENV, "--episodes-per-task", "1", "--tasks", "4,6", "--workers", "1", "--out", str(out)],
    )
    assert result.exit_code == 0, result.output
    with h5py.File(out) as f:
        assert len(f["data"]) == 2
        assert f["data/demo_0"].attrs["task_id"] == "mt10/drawer-open-v3"
        assert f["data/demo_0/obs/state"].shape[1] == 39
    env = InstructionNoise(gym.make(ENV, task=0), "r1", seed=0)
    obs, info = env.reset(seed=0)
    assert info["instruction_original"].lower() in obs["instruction"].lower()


def test_rss_gym_eval_steers_a_users_numpy_module_on_mt10(tmp_path):
    """`rss-gym eval --env` on MT10, a user's torch module that answers numpy, steered at gamma 3:
    every action the env received is null + 3 (cond - null), each task's initial state the same at
    both gammas, and the report has MT10's table."""
    import sys
    from pathlib import Path

    from rss_gym.evaluation.results import read_rows

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from benchmark_fixtures.numpy_policy import executed_digest, run_eval

    out = tmp_path / "run"
    run_eval(out, "--env", ENV, "--perturbations", "Origin", "--gammas", "1.0,3.0")
    rows = read_rows(out / "results.jsonl")
    assert len(rows) == 20 and all(r.error is None and r.suite == ENV for r in rows)
    assert {r.task_id for r in rows} == {f"mt10/{name}" for name in mt10_tasks()}
    assert all(r.actions_digest == executed_digest(r.instruction, r.gamma, r.steps) for r in rows)
    by_task = {}
    for r in rows:
        by_task.setdefault(r.task, set()).add(r.instruction_original)
    assert all(len(said) == 1 for said in by_task.values())  # one initial state per task, at both gammas
    assert f"| {ENV} |" in (out / "report.md").read_text()
