"""Envs stepped in parallel threads give the episodes one thread gives, and only where that is safe."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn

import rss_gym  # noqa: F401 - registers the envs
from rss_gym.evaluation import evaluate
from rss_gym.evaluation.env_source import env_source, register_env_factory
from rss_gym.evaluation.rollouts import EnvPool, env_threads, episode, run_episodes


class StateFeedback(nn.Module):
    """Actions from the state (a fixed random linear map): a slot handed another slot's
    observation, or stepped with another slot's action, changes its episode."""

    def __init__(self, state_dim: int):
        super().__init__()
        torch.manual_seed(3)
        self.map = nn.Linear(state_dim, 4)

    def forward(self, obs):
        return torch.tanh(self.map(obs["state"]))


def _outcomes(rows):
    return sorted((r.key, r.success, r.steps, r.actions_digest) for r in rows)


def test_two_env_threads_give_the_rows_of_one_thread():
    state_dim = gym.make("rss_gym/TabletopGoal-v0").observation_space["state"].shape[0]
    policy = StateFeedback(state_dim)
    mask = {"perturbation": "mask", "perturbation_params": {"p": 0.4}}
    runs = {
        t: evaluate(policy, "goal", tasks=[0, 3], episodes_per_task=4, num_envs=5, env_threads=t, **mask)
        for t in (1, 2, 3)
    }
    assert len({len(set(r.actions_digest for r in rows)) for rows in runs.values()}) == 1
    assert len(set(r.actions_digest for r in runs[1])) == 8  # each episode its own actions
    assert _outcomes(runs[1]) == _outcomes(runs[2]) == _outcomes(runs[3])


class FailsAtStep(gym.Wrapper):
    """Raises at its env's ``at``-th step."""

    def __init__(self, env, at: int):
        super().__init__(env)
        self.at, self.n = at, 0

    def reset(self, **kwargs):
        self.n = 0
        return self.env.reset(**kwargs)

    def step(self, action):
        self.n += 1
        if self.n == self.at:
            raise RuntimeError(f"step {self.at}")
        return self.env.step(action)


def test_an_env_that_raises_in_a_thread_ends_its_own_episode_only():
    pool = EnvPool()
    specs = [episode("goal", 0, k, "origin") for k in range(4)]
    zero = lambda batch: np.zeros((len(batch["instruction"]), 4))  # noqa: E731
    first = pool.take("goal", "origin")
    pool.give_back("goal", first)
    pool._free["goal"] = [FailsAtStep(first.env, at=7)]  # the first episode's env
    results = run_episodes(zero, specs, num_envs=4, pool=pool, env_threads=2)
    errors = [r.error for r in results]
    assert sum(e is not None for e in errors) == 1
    failed = next(r for r in results if r.error is not None)
    assert "RuntimeError: step 7" in failed.error and failed.steps == 6 and not failed.success
    assert all(r.steps == 120 for r in results if r.error is None)


def test_the_default_steps_own_state_envs_in_a_thread_per_core_and_anything_else_in_one():
    cores = len(__import__("os").sched_getaffinity(0))
    assert env_threads(None, EnvPool(), ["goal", "rss_gym/FetchReachLang-v0"]) == cores
    assert env_threads(None, EnvPool("pixels", 64), ["goal"]) == 1
    assert env_threads(None, EnvPool(wrist_camera=True), ["goal"]) == 1
    name = register_env_factory(lambda: gym.make("rss_gym/FetchReachLang-v0"), "a_users_env")
    assert not env_source(name).own
    assert env_threads(None, EnvPool(), [name]) == 1
    assert env_threads(2, EnvPool(), [name]) == 2  # the user says it is safe
    with pytest.raises(ValueError, match="env_threads=2 with obs_mode 'pixels'"):
        env_threads(2, EnvPool("pixels", 64), ["goal"])
    with pytest.raises(ValueError, match="env_threads=0"):
        env_threads(0, EnvPool(), ["goal"])
