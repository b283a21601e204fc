import pytest

import rss_gym
from rss_gym.demos.rollout import DemoJob, run_demo, run_many


@pytest.mark.parametrize("suite", ["spatial", "object", "goal", "long"])
def test_expert_solves_every_task(suite):
    # Three fixed initial states per task; the README table (rss-gym experts) uses 50.
    jobs = [DemoJob(suite, t, k, record=False) for t in range(10) for k in range(3)]
    episodes = list(run_many(run_demo, jobs, workers=1))
    failed = [(e.task_id, e.job.init_state) for e in episodes if not e.success]
    assert not failed, failed
    limit = rss_gym.suite(suite).max_episode_steps
    assert max(e.length for e in episodes) < limit


def test_noisy_expert_still_succeeds_and_varies():
    jobs = [DemoJob("goal", t, 1000 + k, noise=0.1) for t in (0, 3, 5, 7) for k in range(3)]
    episodes = list(run_many(run_demo, jobs, workers=1))
    assert sum(e.success for e in episodes) >= len(episodes) - 1
    quiet = run_demo(DemoJob("goal", 0, 1000, noise=0.0))
    noisy = episodes[0]
    assert quiet.actions.shape != noisy.actions.shape or (quiet.actions != noisy.actions).any()


def test_expert_for_a_non_rss_env_is_a_clear_error():
    import gymnasium as gym

    with pytest.raises(TypeError, match="no scripted expert for CartPoleEnv"):
        rss_gym.expert(gym.make("CartPole-v1"))


def test_each_env_family_makes_its_own_expert():
    import gymnasium as gym

    from rss_gym.envs.fetch.env import FetchLangEnv
    from rss_gym.envs.kitchen.env import KitchenLangEnv
    from rss_gym.envs.metaworld.env import MetaWorldMT10LangEnv
    from rss_gym.envs.tabletop.env import TabletopEnv
    from rss_gym.envs.tabletop.expert import TabletopExpert

    assert all(callable(getattr(cls, "make_expert", None)) for cls in (TabletopEnv, FetchLangEnv, MetaWorldMT10LangEnv))
    assert not hasattr(KitchenLangEnv, "make_expert")  # FrankaKitchen has no scripted expert
    env = gym.make("rss_gym/TabletopGoal-v0")
    made = rss_gym.expert(env, noise=0.1, seed=3)
    assert type(made) is TabletopExpert and made.env is env.unwrapped and made.noise == 0.1
    env.close()
