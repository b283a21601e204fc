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


@pytest.mark.parametrize("task", [0, 1])  # onto the plate, into the bowl
def test_a_hand_coming_down_a_little_off_the_destination_is_told_to_go_on_down(task):
    """A learner lowers the object a little off the destination's centre, well inside what counts
    as placed: the expert's label (what DAgger trains on) corrects sideways on the way down, it does
    not send the hand back up to lift height. A steady sideways bias while carrying keeps the hand
    about 1.5 cm off; executing the label plus that bias still places the object."""
    import gymnasium as gym
    import numpy as np

    from rss_gym.envs.tabletop.expert import LIFT_Z

    env = gym.make(rss_gym.suite("goal").env_id)
    obs, info = env.reset(options={"task": task, "init_state": 0})
    e = env.unwrapped
    step = e.bound_steps()[0][1]
    guide = rss_gym.expert(env)
    lowering = []
    for _ in range(rss_gym.suite("goal").max_episode_steps):
        action = guide.act(obs).copy()
        label = guide.clean_action.copy()
        if e.carrying(step.object):
            over = np.linalg.norm(e.pos(step.object)[:2] - e.pos(step.destination)[:2]) < 0.03
            if over and e.grip_pos()[2] < LIFT_Z - 0.03:
                lowering.append(label[2])
            action[0] += 0.3  # the learner's bias: 0.3 of full scale, about 1.5 cm off at rest
        obs, _, terminated, truncated, info = env.step(np.clip(action, -1, 1))
        if terminated or truncated:
            break
    env.close()
    assert info["is_success"]
    assert len(lowering) >= 3 and max(lowering) <= 0.0, lowering  # down all the way, never back up


@pytest.mark.parametrize("task", [5, 6, 8])  # push then put, push then press, push then push
def test_a_push_goes_on_well_into_the_zone_before_the_next_step(task):
    """The zone counts an object within 5 cm of its centre; an expert that moved on as soon as the
    object crossed that edge left its demonstrations' pushes ending on the boundary, and a policy
    imitating them stopped there, in or out (the quick run's Long pushes). The expert pushes on to
    within PUSH_SETTLED of the centre before it starts the next step."""
    import gymnasium as gym

    from rss_gym.envs.tabletop.conditions import zone_distance
    from rss_gym.envs.tabletop.expert import PUSH_SETTLED

    env = gym.make(rss_gym.suite("long").env_id)
    for k in range(3):
        obs, info = env.reset(options={"task": task, "init_state": k})
        e = env.unwrapped
        pushed = e.bound_steps()[0][1]
        guide = rss_gym.expert(env)
        for _ in range(rss_gym.suite("long").max_episode_steps):
            obs, _, terminated, truncated, info = env.step(guide.act(obs))
            if terminated or truncated:
                break
        assert info["is_success"], (task, k)
        # the next step leaves the pushed object where the push left it
        off = zone_distance(e, pushed.object, pushed.destination)
        assert off < PUSH_SETTLED + 0.005, (task, k, off)
    env.close()


@pytest.mark.parametrize("init_state", [36, 44])
def test_closing_fingers_keep_hold_of_a_can(init_state):
    """At the servo's full force (up to 1,500 N) the fingers drove through the soft contacts of a
    4.6 cm can and it shot out sideways: the yellow can's expert failed on exactly these two of its
    50 initial states, and the policies dropped cans the same way. With closing capped
    (FINGER_FORCE_RANGE) the can stays in the hand from the grasp to the basket."""
    import gymnasium as gym

    env = gym.make(rss_gym.suite("object").env_id)
    obs, info = env.reset(options={"task": 8, "init_state": init_state})
    e = env.unwrapped
    can = e.bound_steps()[0][1].object
    guide = rss_gym.expert(env)
    grasps, held = 0, False
    for _ in range(rss_gym.suite("object").max_episode_steps):
        obs, _, terminated, truncated, info = env.step(guide.act(obs))
        grasps += e.holds(can) and not held
        held = e.holds(can)
        if terminated or truncated:
            break
    env.close()
    assert info["is_success"], init_state
    assert grasps == 1, grasps  # one grasp: the can was never lost and grasped again
