"""DAgger: policy rollouts relabelled by the (memoryless) expert, aggregated and trained on."""

import json

import gymnasium as gym
import h5py
import numpy as np
import pytest
import torch

import rss_gym
from rss_gym.demos import DemoDataset, collect_demos, read_demos
from rss_gym.demos.relabel import Rollout, relabelled_rollouts
from rss_gym.envs.tabletop.env import state_slots
from rss_gym.policies import DaggerConfig, PolicyConfig, TrainConfig, build_policy, dagger, train_bc

TASK = 0  # put the red cube on the plate


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("dagger") / "goal.hdf5"
    collect_demos("goal", path, 4, tasks=[TASK], workers=1, progress=False)
    return path


def _weak_policy(demos, steps=150):
    """A deliberately weak policy: a small net, a few demonstrations, few steps."""
    torch.manual_seed(0)
    data = DemoDataset(demos)
    config = PolicyConfig(
        head="gaussian", state_dim=data.demos[0].obs["state"].shape[1], hidden=64, slots=state_slots()
    )
    policy, _ = train_bc(
        build_policy(config), data, TrainConfig(steps=steps, batch_size=128, warmup=10), progress=False
    )
    return policy


def test_relabels_are_the_experts_action_on_the_restored_states(demos):
    policy = _weak_policy(demos, steps=40)
    jobs = [Rollout("goal", TASK, 2000 + k, beta=0.3) for k in range(3)]
    runs = relabelled_rollouts(policy.act, jobs, num_envs=3)
    assert [r.job.init_state for r in runs] == [2000, 2001, 2002]
    env = gym.make(rss_gym.suite("goal").env_id)
    for run in runs:
        assert run.relabelled == {"beta": 0.3} and len(run.states) == len(run.actions) == run.length
        env.reset(options={"task": TASK, "init_state": run.job.init_state})
        for t in range(0, run.length, 3):
            obs = env.unwrapped.set_state(run.states[t])
            np.testing.assert_array_equal(obs["state"], run.obs["state"][t])
            fresh = rss_gym.expert(env)
            fresh.act(obs)
            np.testing.assert_array_equal(fresh.clean_action, run.actions[t])
    # beta = 0.3: some steps executed the expert's action, the others the policy's.
    executed, labels = np.concatenate([r.executed_actions for r in runs]), np.concatenate([r.actions for r in runs])
    same = np.all(executed == labels, axis=1)
    assert 0.1 < same.mean() < 0.6
    env.close()


def test_a_round_adds_the_policys_states_marked_as_relabelled(demos, tmp_path):
    policy = _weak_policy(demos, steps=40)
    before = len(DemoDataset(demos))
    cfg = DaggerConfig(rounds=1, episodes_per_task=2, steps=20, num_envs=2, beta=0.0, mode="finetune")
    _, history, files = dagger(
        policy, [demos], tmp_path, cfg, TrainConfig(batch_size=64), progress=False, log=lambda m: None
    )
    assert files == [tmp_path / "goal_round0.hdf5"]
    added = read_demos(files[0])
    assert len(added) == 2 and all(d.relabelled for d in added)
    assert (
        history[0]["samples_total"]
        == before + sum(len(d.actions) for d in added)
        == before + history[0]["states_added"]
    )
    with h5py.File(files[0]) as f:
        g = f["data/demo_0"]
        assert g.attrs["relabelled"] and "states" in g and "executed_actions" in g
        # beta = 0: what was executed is the policy's own action, which is not the expert's label
        assert not np.array_equal(g["executed_actions"][()], g["actions"][()])
    with h5py.File(demos) as f:
        assert not f["data/demo_0"].attrs["relabelled"]
    # The original policy replays its rollout: the executed actions are its actions at those observations.
    first = added[0]
    np.testing.assert_allclose(
        policy.act({"state": first.obs["state"][:5], "instruction": [first.instruction] * 5}),
        h5py.File(files[0])["data/demo_0/executed_actions"][:5],
        atol=1e-6,
    )


def test_the_benchmark_runs_dagger_after_bc_and_reports_it(tmp_path):
    from rss_gym.benchmark import load_config, run_benchmark

    dagger_cfg = {"rounds": 1, "episodes_per_task": 1, "steps": 5, "mode": "finetune", "beta": 0.5, "beta_decay": 0.5}
    config = load_config(
        seed=0,
        suites=["goal"],
        demos={"episodes_per_task": 1, "cache": None},
        train={"steps": 10, "mcsi_k": 2, "mcsi_batch_size": 32, "batch_size": 32},
        policy={"hidden": 32},
        eval={"episodes_per_task": 1, "batch": 10},
        dagger=dagger_cfg,
        experiments={
            "destructive": {"suites": ["goal"], "perturbations": ["Origin"]},
            "obfuscated": None,
            "teacher": None,
            "gamma": None,
        },
        videos=None,
        workers=1,
    )
    report = run_benchmark(config, tmp_path / "run", progress=False, log=lambda m: None)
    for name in ("base", "mcsi"):
        saved = json.loads((tmp_path / "run" / "policies" / "all" / name / "config.json").read_text())
        assert [h["round"] for h in saved["dagger"]] == [1]
        rollouts = read_demos(tmp_path / "run" / "dagger" / name / "goal_round0.hdf5")
        assert len(rollouts) == 10 and all(d.relabelled for d in rollouts)
    assert (tmp_path / "run" / "plots" / "dagger_rounds.png").exists()
    assert "1 DAgger round(s) of 1 policy rollouts per task" in report.read_text()


def test_rss_gym_collect_with_a_policy_writes_relabelled_rollouts(demos, tmp_path):
    from click.testing import CliRunner

    from rss_gym.cli import main
    from rss_gym.policies import save_policy

    save_policy(_weak_policy(demos, steps=20), tmp_path / "weak")
    out = tmp_path / "dagger.hdf5"
    args = ["collect", "--suite", "goal", "--tasks", "0,7", "--episodes-per-task", "2", "--out", str(out)]
    result = CliRunner().invoke(main, [*args, "--policy", str(tmp_path / "weak"), "--beta", "0.2"])
    assert result.exit_code == 0, result.output
    assert "wrote 4 relabelled rollouts" in result.output
    rollouts = read_demos(out)
    assert [d.task_index for d in rollouts] == [0, 0, 7, 7] and all(d.relabelled for d in rollouts)
    with h5py.File(out) as f:
        assert json.loads(f["data/demo_0"].attrs["relabelled_by"])["beta"] == 0.2
        assert f["data/demo_0"].attrs["init_state"] == 2000


def test_dagger_refuses_a_round_file_of_another_plan_and_leaves_it(demos, tmp_path):
    from rss_gym.demos.relabel import write_relabelled

    policy = _weak_policy(demos, steps=10)
    other = tmp_path / "goal_round0.hdf5"
    runs = relabelled_rollouts(policy.act, [Rollout("goal", TASK, 2000)], num_envs=1)
    write_relabelled(other, runs, "goal", {"round": 0, "beta": 0.25, "episodes_per_task": 1, "seed": 0})
    before = other.read_bytes()
    cfg = DaggerConfig(rounds=1, episodes_per_task=1, steps=5, num_envs=1)
    with pytest.raises(ValueError, match="goal_round0.hdf5 holds DAgger rollouts of another plan"):
        dagger(policy, [demos], tmp_path, cfg, TrainConfig(batch_size=32), progress=False, log=lambda m: None)
    assert other.read_bytes() == before


def test_the_state_statistics_are_the_demonstrations_not_the_rollouts(demos, tmp_path):
    """A learner's rollouts reach far off the expert's states (an object pushed off the table) and
    would stretch the normalizer's scale of what the grasp aims by: train_bc fits it on the
    demonstrations only, whatever else it trains on."""
    from rss_gym.demos.relabel import write_relabelled

    policy = _weak_policy(demos, steps=10)
    runs = relabelled_rollouts(policy.act, [Rollout("goal", TASK, 2000 + k) for k in range(2)], num_envs=2)
    rolled = tmp_path / "goal_round0.hdf5"
    write_relabelled(rolled, runs, "goal", {"round": 0, "beta": 0.0, "episodes_per_task": 2, "seed": 0})
    data = DemoDataset([demos, rolled])
    fresh = build_policy(policy.config)
    trained, _ = train_bc(fresh, data, TrainConfig(steps=2, batch_size=32, warmup=1), progress=False)
    expert_states = np.concatenate([d.obs["state"] for d in read_demos(demos)])
    all_states = np.concatenate([d.obs["state"] for d in data.demos])
    assert len(all_states) > len(expert_states)
    np.testing.assert_allclose(trained.state_encoder.mean.numpy(), expert_states.mean(0), rtol=1e-4, atol=1e-5)
    assert not np.allclose(trained.state_encoder.mean.numpy(), all_states.mean(0), atol=1e-5)


def test_train_bc_example_reports_the_bc_policy_before_dagger_on_the_same_episodes(tmp_path):
    """examples/train_bc.py --dagger-rounds: the BC policy's success before the rounds and the
    final policy's, on the same evaluation episodes, in results.json and on the console."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parents[1] / "examples" / "train_bc.py"
    args = ["--suite", "goal", "--episodes-per-task", "1", "--steps", "5", "--batch-size", "16"]
    args += ["--eval-episodes", "1", "--text-encoder", "hashing", "--threads", "1", "--out", "run"]
    args += ["--dagger-rounds", "1", "--dagger-episodes", "1", "--demos", str(tmp_path / "goal.hdf5")]
    p = subprocess.run(
        [sys.executable, str(script), *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    assert p.returncode == 0, p.stderr[-2000:]
    results = json.loads((tmp_path / "run" / "results.json").read_text())
    assert set(results["success_before_dagger"]) == {"goal/base"}
    assert {"goal/base", "goal/steered_gamma1.5"} <= set(results["success"])
    assert [h["round"] for h in results["dagger"]] == [1] and results["dagger"][0]["beta"] == 0.5
    assert "before DAgger:" in p.stdout
    rollouts = read_demos(tmp_path / "run" / "dagger" / "goal_round0.hdf5")
    assert len(rollouts) == 10 and all(d.relabelled for d in rollouts)
