import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rss_gym
from rss_gym.instruction_space import INSTRUCTION_CHARSET

ENV_IDS = [rss_gym.suite(s).env_id for s in rss_gym.suites()]


def test_four_suites_of_ten_tasks():
    assert rss_gym.suites() == ["spatial", "object", "goal", "long"]
    for s in rss_gym.suites():
        tasks = rss_gym.tasks(s)
        assert len(tasks) == 10
        assert len({t.instruction for t in tasks}) == 10, "instructions must be unique within a suite"
        assert len(rss_gym.tasks(s, "heldout")) == 2
        assert len(rss_gym.tasks(s, "train")) == 8
    long_tasks = rss_gym.tasks("long")
    assert all(len(t.intent.steps) == 2 for t in long_tasks)


def test_goal_heldout_compositions_are_made_of_seen_parts():
    train = rss_gym.tasks("goal", "train")
    for t in rss_gym.tasks("goal", "heldout"):
        obj, dest = t.bindings[0].object, t.bindings[0].destination
        assert any(b.object == obj for tr in train for b in tr.bindings), obj
        assert any(b.destination == dest for tr in train for b in tr.bindings), dest
        assert not any((b.object, b.destination) == (obj, dest) for tr in train for b in tr.bindings)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_checker_passes(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert set(info) >= {"is_success", "task_id", "intent"}
    env.close()


def test_env_checker_passes_in_pixel_mode():
    env = gym.make("rss_gym/TabletopGoal-v0", obs_mode="state+pixels", image_size=64)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (64, 64, 3) and obs["image"].dtype == np.uint8
    assert obs["image"].std() > 5, "the image must show a scene, not a blank frame"
    env.close()
    env = gym.make("rss_gym/TabletopGoal-v0", obs_mode="pixels", image_size=(48, 80))
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"instruction", "image"} and obs["image"].shape == (48, 80, 3)
    env.close()


def test_instruction_space_holds_perturbation_characters():
    space = rss_gym.instruction_space()
    for text in ["put the bowl on the plate", "Do something.", "<MASK> the [red] cube, please!", ""]:
        assert space.contains(text)
    assert " " in INSTRUCTION_CHARSET and "<" in INSTRUCTION_CHARSET


def test_every_suite_shares_one_state_layout_and_absent_objects_read_zero():
    layouts, sizes = [], set()
    for suite in rss_gym.suites():
        env = gym.make(rss_gym.suite(suite).env_id)
        for t in range(10):
            obs, _ = env.reset(options={"task": t, "init_state": 0})
            sizes.add(obs["state"].shape)
            base = env.unwrapped
            for name in ("red_can", "red_cube", "black_cube_a", "plate"):
                pose = obs["state"][base.state_layout[f"{name}_pose"]]
                on_table = name in base.layout.xy
                assert on_table == bool(np.any(pose != 0)), (suite, t, name)
                if on_table:
                    assert np.allclose(pose[:3], base.pos(name), atol=1e-5)
        layouts.append(env.unwrapped.state_layout)
        env.close()
    assert len(sizes) == 1 and all(lay == layouts[0] for lay in layouts)  # one policy can read them all


def test_task_selection_by_index_instruction_and_sampling():
    env = gym.make("rss_gym/TabletopGoal-v0", task="press the button")
    assert env.reset(seed=0)[0]["instruction"] == "press the button"
    env = gym.make("rss_gym/TabletopGoal-v0", task=3)
    assert env.reset(seed=0)[1]["task_id"] == "goal_03"
    env = gym.make("rss_gym/TabletopGoal-v0")
    seen = {env.reset(seed=s)[1]["task_id"] for s in range(40)}
    assert len(seen) >= 8
    env = gym.make("rss_gym/TabletopGoal-v0", split="heldout")
    seen = {env.reset(seed=s)[1]["task_id"] for s in range(20)}
    assert seen == {t.id for t in rss_gym.tasks("goal", "heldout")}


def test_same_seed_same_episode_and_fixed_init_states():
    env = gym.make("rss_gym/TabletopSpatial-v0")
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    assert a["instruction"] == b["instruction"] and np.array_equal(a["state"], b["state"])
    c, _ = env.reset(seed=8)
    assert not np.array_equal(a["state"], c["state"])
    # A fixed initial state depends on (suite, task, k) only, not on the seed or on history.
    x, _ = env.reset(seed=1, options={"task": 2, "init_state": 5})
    env.step(env.action_space.sample())
    y, _ = env.reset(seed=99, options={"task": 2, "init_state": 5})
    other = gym.make("rss_gym/TabletopSpatial-v0")
    z, _ = other.reset(options={"task": 2, "init_state": 5})
    assert np.array_equal(x["state"], y["state"]) and np.array_equal(x["state"], z["state"])


def test_goal_suite_scene_does_not_reveal_the_task():
    env = gym.make("rss_gym/TabletopGoal-v0")
    states = [env.reset(seed=3, options={"task": t})[0]["state"] for t in range(10)]
    assert all(np.array_equal(states[0], s) for s in states[1:])


def test_spatial_lookalikes_swap_roles():
    env = gym.make("rss_gym/TabletopSpatial-v0", task=0)
    targets = set()
    for k in range(20):
        env.reset(options={"init_state": k})
        targets.add(env.unwrapped.body_name("target"))
    assert targets == {"black_cube_a", "black_cube_b"}


@pytest.mark.parametrize(
    "kwargs, bad",
    [
        ({"obs_mode": "rgb"}, "rgb"),
        ({"reward_type": "shaped"}, "shaped"),
        ({"task": 10}, "10"),
        ({"task": "fly to the moon"}, "fly to the moon"),
        ({"split": "test"}, "test"),
        ({"camera": "topdown"}, "topdown"),
    ],
)
def test_bad_arguments_name_the_value_and_the_choices(kwargs, bad):
    with pytest.raises(ValueError, match="valid") as err:
        gym.make("rss_gym/TabletopGoal-v0", **kwargs)
    assert bad in str(err.value)


def test_unknown_suite_and_bad_action():
    from rss_gym.envs.tabletop.env import TabletopEnv

    with pytest.raises(ValueError, match="'kitchen'.*valid suites"):
        TabletopEnv("kitchen")
    env = gym.make("rss_gym/TabletopGoal-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(4,\).*\(3,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))


def test_expert_episode_terminates_on_success_and_timeout_truncates():
    env = gym.make("rss_gym/TabletopGoal-v0", task=0)
    obs, _ = env.reset(seed=0)
    policy = rss_gym.expert(env)
    for _ in range(env.spec.max_episode_steps):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["is_success"] and reward == 1.0
    obs, _ = env.reset(seed=0)
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.array([0, 0, 1.0, 1.0]))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and steps == env.spec.max_episode_steps and reward == 0.0


def test_dense_reward_rises_as_the_expert_works():
    env = gym.make("rss_gym/TabletopLong-v0", task=0, reward_type="dense")
    obs, _ = env.reset(seed=0)
    policy = rss_gym.expert(env)
    rewards = []
    for _ in range(env.spec.max_episode_steps):
        obs, reward, terminated, truncated, _ = env.step(policy.act(obs))
        rewards.append(reward)
        if terminated:
            break
    assert terminated
    assert rewards[-1] == 2.0  # both steps done
    assert rewards[0] < 0 and max(rewards[:-1]) >= 1.0 - 0.5  # the first step's completion shows


def test_rgb_array_rendering():
    env = gym.make("rss_gym/TabletopObject-v0", render_mode="rgb_array", render_size=(120, 160))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    env.close()


def test_async_vector_env_carries_the_right_instructions():
    envs = gym.make_vec("rss_gym/TabletopGoal-v0", num_envs=2, vectorization_mode="async")
    try:
        instructions = {t.index: t.instruction for t in rss_gym.tasks("goal")}
        obs, info = envs.reset(seed=[0, 1])
        for _ in range(3):
            assert list(obs["instruction"]) == [instructions[i] for i in info["task_index"]]
            obs, info = envs.reset(options={"task": 7})
        assert list(obs["instruction"]) == ["press the button"] * 2
        for _ in range(5):
            obs, _, _, _, info = envs.step(envs.action_space.sample())
            assert list(obs["instruction"]) == [instructions[i] for i in info["task_index"]]
        obs, info = envs.reset(options={"task": 1})
        assert list(obs["instruction"]) == ["put the green cube in the bowl"] * 2
    finally:
        envs.close()


@pytest.mark.parametrize("suite", ["spatial", "object", "goal", "long"])
def test_objects_rest_still_where_the_layout_put_them(suite):
    env = gym.make(rss_gym.suite(suite).env_id).unwrapped
    for k in range(3):
        env.reset(options={"task": 3 * k, "init_state": k})
        start = {n: env.pos(n).copy() for n in env.layout.xy}
        for i in range(50):
            env.step(np.array([0.0, 0.0, 0.3 if i < 10 else 0.0, 1.0]))
        drift = max(np.linalg.norm(env.pos(n) - p) for n, p in start.items())
        assert drift < 1e-3, f"{suite} task {3 * k}: an untouched object moved {drift:.4f} m"
