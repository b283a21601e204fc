import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import A2C, DQN, PPO, SAC, TD3

from rss_gym.wrappers import ResidualSteering
from rss_gym.wrappers.language_conditioned import LanguageConditioned
from rss_gym.wrappers.sb3 import InstructionEncoding, LanguageFeaturesExtractor
from rss_gym.wrappers.sb3_steering import SB3Steering
from rss_gym.wrappers.steering_combine import SteeringRule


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
    own_predict = model.policy._predict
    steered = ResidualSteering(model, gamma=2.0)
    assert isinstance(steered, ResidualSteering)
    action, _ = steered.predict(batch, deterministic=True)
    expected = expected.numpy()
    if algo in (PPO, A2C):
        expected = np.clip(expected, env.action_space.low, env.action_space.high)
    else:
        expected = model.policy.unscale_action(expected)
    np.testing.assert_allclose(action, expected, rtol=1e-5, atol=1e-5)
    # the model is not modified: its own _predict in place, its plain predict as before
    assert model.policy._predict == own_predict and "_predict" not in vars(model.policy)
    np.testing.assert_array_equal(model.predict(batch, deterministic=True)[0], plain)
    # one observation, not a batch: the shape predict gives it
    single = {k: v[0] for k, v in batch.items()}
    one, _ = steered.predict(single, deterministic=True)
    assert one.shape == env.action_space.shape
    np.testing.assert_allclose(one, expected[0], rtol=1e-5, atol=1e-5)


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
        np.testing.assert_array_equal(action, expected)
        two_calls, _ = ResidualSteering(model, gamma=3.0, batched=False).predict(batch, deterministic=True)
        np.testing.assert_array_equal(two_calls, expected)
    model.exploration_rate = 1.0  # DQN explores when not deterministic, as its own predict does
    actions, _ = ResidualSteering(model, gamma=3.0).predict(batch, deterministic=False)
    assert actions.shape == (2,) and all(env.action_space.contains(int(a)) for a in actions)


def test_sb3_steering_gamma_one_and_minilm_encoding():
    env = make("Pendulum-v1", encoding="minilm")
    assert env.observation_space["instruction"].shape == (384,)
    model = PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, **kw())
    model.learn(128)
    obs, _ = env.reset(seed=0)
    plain, _ = model.predict(obs, deterministic=True)
    same, _ = ResidualSteering(model, gamma=1.0).predict(obs, deterministic=True)
    np.testing.assert_allclose(same, plain)


def test_sb3_steering_is_explicit_and_names_misuse():
    env = make("Pendulum-v1")
    model = PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, **kw())
    steered = SB3Steering(model, SteeringRule(2.0))  # the SB3 adapter on its own, with a rule
    obs, _ = env.reset(seed=0)
    a, _ = steered.predict(obs, deterministic=True)
    b, _ = ResidualSteering(model, gamma=2.0).predict(obs, deterministic=True)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(TypeError, match="predict"):
        ResidualSteering(model)(obs)
    with pytest.raises(TypeError, match="predict"):
        ResidualSteering(lambda o: o["state"]).predict(obs)
    with pytest.raises(ValueError, match="does not fit"):
        ResidualSteering(model, null=np.zeros(3)).predict(obs, deterministic=True)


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


def test_the_sb3_example_trains_saves_and_evaluates_plain_and_steered(tmp_path):
    import importlib.util
    import sys
    import tempfile
    from pathlib import Path

    from stable_baselines3 import PPO

    path = Path(__file__).parents[1] / "examples" / "train_sb3.py"
    spec = importlib.util.spec_from_file_location("train_sb3_example_run", path)
    example = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = example
    spec.loader.exec_module(example)
    args = example.Args(timesteps=64, n_envs=1, n_steps=64, eval_episodes=1, out=str(tmp_path))
    temp = set(Path(tempfile.gettempdir()).glob("SB3-*"))
    summary = example.main(args)
    # its training log is in --out, and nothing is left in the temp directory (SB3's default logger)
    assert (Path(example.log_path(args)) / "progress.csv").stat().st_size > 0
    assert set(Path(tempfile.gettempdir()).glob("SB3-*")) == temp
    model = PPO.load(example.model_path(args), device="cpu")
    assert model.num_timesteps >= 64  # it learned: PPO's first rollout (n_steps) and update ran
    fresh = PPO("MultiInputPolicy", example.make_env(args), seed=0, device="cpu",
                policy_kwargs={"features_extractor_class": example.LanguageFeaturesExtractor})  # fmt: skip
    trained, untrained = model.policy.state_dict(), fresh.policy.state_dict()
    assert any(not torch.equal(trained[k], untrained[k]) for k in trained if k.startswith("action_net"))
    assert set(summary["success"]) == {"plain", "steered_gamma1.5"}
