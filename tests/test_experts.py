import pytest

import rss_gym
from rss_gym.demos.rollout import EpisodeJob, run_expert_episode, run_many


@pytest.mark.parametrize("suite", ["spatial", "object", "goal", "long"])
def test_expert_solves_every_task(suite):
    # Three fixed initial states per task; the README table (rss-gym experts) uses 50.
    jobs = [EpisodeJob(suite, t, k, record=False) for t in range(10) for k in range(3)]
    episodes = list(run_many(run_expert_episode, jobs, workers=1))
    failed = [(e.task_id, e.job.init_state) for e in episodes if not e.success]
    assert not failed, failed
    limit = rss_gym.suite(suite).max_episode_steps
    assert max(e.length for e in episodes) < limit


def test_noisy_expert_still_succeeds_and_varies():
    jobs = [EpisodeJob("goal", t, 1000 + k, noise=0.1) for t in (0, 3, 5, 7) for k in range(3)]
    episodes = list(run_many(run_expert_episode, jobs, workers=1))
    assert sum(e.success for e in episodes) >= len(episodes) - 1
    quiet = run_expert_episode(EpisodeJob("goal", 0, 1000, noise=0.0))
    noisy = episodes[0]
    assert quiet.actions.shape != noisy.actions.shape or (quiet.actions != noisy.actions).any()


def test_expert_for_a_non_rss_env_is_a_clear_error():
    import gymnasium as gym

    with pytest.raises(TypeError, match="no scripted expert for CartPoleEnv"):
        rss_gym.expert(gym.make("CartPole-v1"))
