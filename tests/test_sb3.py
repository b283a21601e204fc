import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import A2C, DQN, PPO, SAC, TD3

from rss_gym.wrappers import ResidualSteering
from rss_gym.wrappers.language_conditioned import LanguageConditioned
from rss_gym.wrappers.sb3 import InstructionEncoding, LanguageFeaturesExtractor


def make(env_id: str, encoding: str = "tokens"):
    env = LanguageConditioned(gym.make(env_id), instruction=["swing up and hold", "keep it still"])
    return InstructionEncoding(env, encoding=encoding, null_prob=0.1, seed=0)


def kw() -> dict:  # fresh each time: SB3 writes into policy_kwargs
    return {"policy_kwargs": {"features_extractor_class": LanguageFeaturesExtractor}, "seed": 0, "device": "cpu"}


def _obs_tensor(model, env):
    obs, _ = env.reset(seed=1)
    batch = {k: np.stack([v, v]) for k, v in obs.items()}
    return batch, model.policy.obs_to_tensor(batch)[0]


def _null(t, model):
    return {**t, "instruction": model.get_env().get_attr("null_encoding")[0][None].repeat(2, 0)}


@pytest.mark.parametrize("algo", [PPO, A2C, SAC, TD3])
def test_continuous_sb3_models_are_steered_as_null_plus_gamma_delta(algo):
    env = make("Pendulum-v1")
    model = algo("MultiInputPolicy", env, **kw())
    batch, t = _obs_tensor(model, env)
    nt = {k: torch.as_tensor(v) for k, v in _null(batch, model).items()}
    p = model.policy
    with torch.no_grad():
        if algo in (PPO, A2C):
            c, n = p.get_distribution(t).distribution.mean, p.get_distribution(nt).distribution.mean
            expected = n + 2.0 * (c - n)
        elif algo is SAC:
            c, n = p.actor.get_action_dist_params(t)[0], p.actor.get_action_dist_params(nt)[0]
            expected = torch.tanh(n + 2.0 * (c - n))  # guided before the squash
        else:
            f = lambda o: p.actor.mu[:-1](p.actor.extract_features(o, p.actor.features_extractor))  # noqa: E731
            c, n = f(t), f(nt)
            expected = torch.tanh(n + 2.0 * (c - n))
    plain, _ = model.predict(batch, deterministic=True)
    with ResidualSteering(model, gamma=2.0) as steered:
        action, _ = steered.predict(batch, deterministic=True)
    expected = expected.numpy()
    if algo in (PPO, A2C):
        expected = np.clip(expected, env.action_space.low, env.action_space.high)
    else:
        expected = model.policy.unscale_action(expected)
    np.testing.assert_allclose(action, expected, rtol=1e-5, atol=1e-5)
    after, _ = model.predict(batch, deterministic=True)
    np.testing.assert_allclose(after, plain)  # restored


def test_discrete_sb3_models_ppo_categorical_and_dqn_q_values():
    env = make("CartPole-v1")
    for algo in (PPO, DQN):
        model = algo("MultiInputPolicy", env, **kw())
        batch, t = _obs_tensor(model, env)
        nt = {k: torch.as_tensor(v) for k, v in _null(batch, model).items()}
        with torch.no_grad():
            if algo is PPO:
                c, n = (
                    model.policy.get_distribution(t).distribution.logits,
                    model.policy.get_distribution(nt).distribution.logits,
                )
            else:
                c, n = model.policy.q_net(t), model.policy.q_net(nt)
        expected = (n + 3.0 * (c - n)).argmax(-1).numpy()
        steered = ResidualSteering(model, gamma=3.0)
        action, _ = steered.predict(batch, deterministic=True)
        steered.restore()
        np.testing.assert_array_equal(action, expected)


def test_sb3_steering_gamma_one_and_minilm_encoding():
    env = make("Pendulum-v1", encoding="minilm")
    assert env.observation_space["instruction"].shape == (384,)
    model = PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, **kw())
    model.learn(128)
    obs, _ = env.reset(seed=0)
    plain, _ = model.predict(obs, deterministic=True)
    with ResidualSteering(model, gamma=1.0) as steered:
        same, _ = steered.predict(obs, deterministic=True)
    np.testing.assert_allclose(same, plain)


@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_the_sb3_example_trains_on_the_reward_type_it_is_given(reward_type):
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / "train_sb3.py"
    spec = importlib.util.spec_from_file_location("train_sb3_example", path)
    example = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = example  # dataclasses look their module up there
    spec.loader.exec_module(example)
    env = example.make_env(example.Args(reward_type=reward_type))
    env.reset(seed=0)
    _, reward, *_ = env.step(env.action_space.sample())
    assert env.unwrapped.core.reward_type == reward_type
    assert (reward in (0.0, -1.0)) == (reward_type == "sparse")  # a dense reward is minus a distance
