"""DAgger: policy rollouts relabelled by the (memoryless) expert, aggregated and trained on."""

import gymnasium as gym
import h5py
import numpy as np
import pytest
import torch

import rss_gym
from rss_gym.demos import DemoDataset, collect_demos, read_demos
from rss_gym.demos.relabel import Rollout, relabelled_rollouts
from rss_gym.envs.tabletop.env import state_slots
from rss_gym.evaluation import evaluate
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
    cfg = DaggerConfig(rounds=1, episodes_per_task=2, steps=20, num_envs=2)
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


def test_dagger_improves_a_weak_policy(demos, tmp_path):
    policy = _weak_policy(demos)

    def success(p):
        episodes = evaluate(lambda b: p.act(b), "goal", episodes_per_task=10, tasks=[TASK], num_envs=10)
        return np.mean([e.success for e in episodes])

    weak = success(policy)
    cfg = DaggerConfig(rounds=3, episodes_per_task=8, steps=150, num_envs=8)
    improved, history, _ = dagger(
        policy, [demos], tmp_path, cfg, TrainConfig(batch_size=128), progress=False, log=lambda m: None
    )
    assert [h["round"] for h in history] == [1, 2, 3]
    assert success(improved) >= weak + 0.3, (weak, history)
