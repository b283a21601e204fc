import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rss_gym
from rss_gym.wrappers import InstructionNoise
from rss_gym.wrappers.language_conditioned import LanguageConditioned

FETCH = ["FetchReach", "FetchPush", "FetchPickAndPlace", "FetchSlide"]


def test_language_conditioned_on_a_box_env():
    env = LanguageConditioned(gym.make("CartPole-v1"), instruction=["keep it up", "balance the pole"])
    check_env(env, skip_render_check=True)
    texts = {env.reset(seed=s)[0]["instruction"] for s in range(20)}
    assert texts == {"keep it up", "balance the pole"}
    assert env.reset(seed=3)[0]["instruction"] == env.reset(seed=3)[0]["instruction"]
    env = LanguageConditioned(
        gym.make("CartPole-v1"), instruction="keep it up", success_fn=lambda e, obs, info: abs(obs[0]) < 10
    )
    obs, info = env.reset(seed=0)
    assert info["is_success"] and set(obs) == {"state", "instruction"}
    with pytest.raises(TypeError, match="instruction must be"):
        LanguageConditioned(gym.make("CartPole-v1"), instruction=3)


def test_non_ascii_text_is_folded_the_same_on_every_path():
    from rss_gym.language import perturb
    from rss_gym.language.teachers.http import parse_rewrites

    text = "Pose le cube sur l'assiette, s'il te plaît, au café"
    folded = "Pose le cube sur l'assiette, s'il te plait, au cafe"
    env = LanguageConditioned(gym.make("CartPole-v1"), instruction=text)
    assert env.reset(seed=0)[0]["instruction"] == folded
    assert perturb("origin", text, seed=0) == folded
    assert parse_rewrites(f'["{text}"]', "put it on the plate", 1) == [folded]


@pytest.mark.parametrize("base", FETCH)
def test_fetch_lang_envs_pass_the_checker_and_hide_the_goal(base):
    env = gym.make(f"rss_gym/{base}Lang-v0")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert "desired_goal" not in obs and obs["instruction"].endswith("of the table")
    assert env.spec.max_episode_steps == 50
    seen = {env.reset(seed=s)[0]["instruction"] for s in range(30)}
    assert len(seen) >= 3, "the region, and so the instruction, varies"
    kept = gym.make(f"rss_gym/{base}Lang-v0", keep_goal=True)
    assert "desired_goal" in kept.reset(seed=0)[0]


def test_fetch_instructions_are_unique_per_region_and_name_the_goal():
    env = gym.make("rss_gym/FetchPushLang-v0")
    by_text = {}
    for s in range(40):
        obs, info = env.reset(seed=s)
        goal = env.unwrapped.core.goal
        by_text.setdefault(obs["instruction"], []).append(goal[:2])
    centres = {t: np.mean(g, axis=0) for t, g in by_text.items()}
    left = [c for t, c in centres.items() if "left" in t]
    right = [c for t, c in centres.items() if "right" in t]
    assert min(c[1] for c in left) > max(c[1] for c in right)  # +y is the robot's left


@pytest.mark.parametrize("base", ["FetchReach", "FetchPush", "FetchPickAndPlace"])
def test_fetch_experts_reach_the_named_goal(base):
    env = gym.make(f"rss_gym/{base}Lang-v0")
    wins = 0
    for s in range(10):
        obs, info = env.reset(seed=s)
        expert = rss_gym.expert(env)
        while True:
            obs, _, terminated, truncated, info = env.step(expert.act(obs))
            if terminated or truncated:
                break
        wins += info["is_success"]
    assert wins >= 9


def test_fetch_slide_has_no_expert():
    with pytest.raises(TypeError, match="no scripted expert for FetchSlide"):
        rss_gym.expert(gym.make("rss_gym/FetchSlideLang-v0"))


def test_kitchen_lang_names_one_subtask_and_checks_it():
    env = gym.make("rss_gym/FrankaKitchenLang-v0", task="microwave")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert "microwave" in obs["instruction"] and info["task_id"] == "kitchen/microwave" and not info["is_success"]
    assert set(obs) == {"observation", "instruction"}
    # Open the microwave by setting its joint to the goal: the env's own check must fire.
    import mujoco

    base = env.unwrapped.core
    model, data = base.robot_env.model, base.robot_env.data
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "microwave")
    data.qpos[model.jnt_qposadr[j]] = -0.75
    mujoco.mj_forward(model, data)
    obs, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert info["is_success"] and terminated
    other = gym.make("rss_gym/FrankaKitchenLang-v0", task="kettle")
    other.reset(seed=0)
    b = other.unwrapped.core
    j = mujoco.mj_name2id(b.robot_env.model, mujoco.mjtObj.mjOBJ_JOINT, "microwave")
    b.robot_env.data.qpos[b.robot_env.model.jnt_qposadr[j]] = -0.75
    mujoco.mj_forward(b.robot_env.model, b.robot_env.data)
    assert not other.step(np.zeros(other.action_space.shape))[4]["is_success"], "a distractor subtask is no success"
    names = {gym.make("rss_gym/FrankaKitchenLang-v0").reset(seed=s)[1]["task_id"] for s in range(40)}
    assert len(names) == 7


def test_wrapped_envs_run_under_instruction_noise_and_async_vectors():
    envs = gym.make_vec(
        "rss_gym/FetchPushLang-v0",
        num_envs=2,
        vectorization_mode="async",
        wrappers=[lambda e: InstructionNoise(e, "r1", seed=0)],
    )
    try:
        obs, info = envs.reset(seed=[0, 1])
        for _ in range(3):
            for shown, original in zip(obs["instruction"], info["instruction_original"], strict=True):
                assert original.startswith("push the block to the") and original in shown.lower()
            obs, _, _, _, info = envs.step(envs.action_space.sample())
    finally:
        envs.close()


@pytest.mark.parametrize("env_id", ["rss_gym/FetchPushLang-v0", "rss_gym/FrankaKitchenLang-v0"])
def test_composed_envs_declare_render_modes_and_render(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gym.make warns when the class does not declare the mode
        env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    env.close()


@pytest.mark.parametrize("mode", ["pixels", "state+pixels"])
def test_fetch_lang_envs_have_the_pixel_observation_modes(mode):
    env = gym.make("rss_gym/FetchPickAndPlaceLang-v0", obs_mode=mode, image_size=48)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    keys = {"instruction", "image"} | ({"observation", "achieved_goal"} if mode == "state+pixels" else set())
    assert set(obs) == keys and obs["image"].shape == (48, 48, 3) and obs["image"].dtype == np.uint8
    expert = rss_gym.expert(env)
    expert.reset()
    first = obs["image"]
    for _ in range(10):
        obs, *_ = env.step(expert.act(obs))
    assert np.abs(obs["image"].astype(int) - first).mean() > 0.5  # the picture follows the robot
    env.close()
    with pytest.raises(ValueError, match="unknown obs_mode 'rgb'"):
        gym.make("rss_gym/FetchPushLang-v0", obs_mode="rgb")
    with pytest.raises(ValueError, match="unknown camera 'top'.*external_camera_0"):
        gym.make("rss_gym/FetchPushLang-v0", obs_mode="pixels", camera="top")
