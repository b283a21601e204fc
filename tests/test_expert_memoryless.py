"""The scripted experts keep no memory: their action is a function of the current simulator state.

That is what lets DAgger label the states a learner reaches: a state restored with ``set_state``
into a fresh env gets from a fresh expert the clean action the expert gave in the running episode,
also when another policy (here a perturbed one) drove the episode there.
"""

import gymnasium as gym
import numpy as np
import pytest

import rss_gym

# One task per skill and step sequence: pick-place, stack, push, press, and two-step tasks.
CASES = [("goal", 0), ("goal", 3), ("goal", 5), ("goal", 7), ("long", 4), ("long", 5), ("object", 5), ("spatial", 2)]


def _labelled_episode(suite: str, task: int, init_state: int, perturbed: bool, seed: int = 0):
    """Run an episode (the expert acting, or a perturbed policy acting while the running expert
    labels); return the states and the running expert's clean action at each."""
    env = gym.make(rss_gym.suite(suite).env_id)
    obs, _ = env.reset(seed=0, options={"task": task, "init_state": init_state})
    expert = rss_gym.expert(env)
    rng = np.random.default_rng(seed)
    states, labels = [], []
    for t in range(rss_gym.suite(suite).max_episode_steps):
        states.append(env.unwrapped.get_state())
        action = expert.act(obs)
        labels.append(expert.clean_action.copy())
        if perturbed:  # another policy: the expert's motion with strong noise, and random actions at times
            action = action + np.r_[rng.normal(0.0, 0.3, 3), 0.0]
            if t % 7 == 3:
                action = rng.uniform(-1.0, 1.0, 4)
        obs, _, terminated, truncated, _ = env.step(np.clip(action, -1, 1))
        if terminated or truncated:
            break
    env.close()
    return states, labels


@pytest.mark.parametrize(("suite", "task"), CASES)
@pytest.mark.parametrize("perturbed", [False, True], ids=["expert", "perturbed"])
def test_restored_state_gets_the_running_episodes_label(suite, task, perturbed):
    states, labels = _labelled_episode(suite, task, init_state=3, perturbed=perturbed)
    env = gym.make(rss_gym.suite(suite).env_id)
    env.reset(seed=123, options={"task": task, "init_state": 3})
    for t in np.random.default_rng(1).permutation(len(states)):  # any order: nothing carries over
        obs = env.unwrapped.set_state(states[t])
        fresh = rss_gym.expert(env)
        fresh.act(obs)
        np.testing.assert_array_equal(fresh.clean_action, labels[t], err_msg=f"step {t} of {len(states)}")
    env.close()


def test_the_states_differ_in_phase():
    # The episodes hold more than one phase of the skills (else the test above would be trivial):
    # the gripper is commanded open and closed, and the hand goes up and down.
    _, labels = _labelled_episode("goal", 0, init_state=3, perturbed=True)
    labels = np.array(labels)
    assert {1.0, -1.0} <= set(labels[:, 3].tolist())
    assert labels[:, 2].max() > 0.5 and labels[:, 2].min() < -0.5


@pytest.mark.parametrize("env_id", ["rss_gym/FetchPickAndPlaceLang-v0", "rss_gym/FetchPushLang-v0"])
def test_fetch_expert_has_no_memory(env_id):
    # A fresh expert at each state of an episode gives the running expert's action.
    env = gym.make(env_id)
    obs, _ = env.reset(seed=4)
    running = rss_gym.expert(env)
    rng = np.random.default_rng(0)
    phases = set()
    for t in range(50):
        action = running.act(obs)
        fresh = rss_gym.expert(env)
        fresh.act(obs)
        np.testing.assert_array_equal(fresh.clean_action, running.clean_action, err_msg=f"step {t}")
        phases.add(float(running.clean_action[3]))
        if t % 5 == 2:
            action = rng.uniform(-1.0, 1.0, 4).astype(np.float32)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()
