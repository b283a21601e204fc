"""stable-baselines3 integration: instruction observations SB3 accepts, and steering of SB3 models."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from rss_gym.wrappers.residual_steering import ResidualSteering

ENCODINGS = ("minilm", "tokens")


class InstructionEncoder:
    """An instruction as a Box value: its MiniLM embedding, or its hashed token ids (padded)."""

    def __init__(self, encoding: str = "minilm", max_tokens: int = 32):
        if encoding not in ENCODINGS:
            raise ValueError(f"unknown encoding {encoding!r}; valid encodings: {list(ENCODINGS)}")
        self.encoding, self.max_tokens = encoding, max_tokens
        if encoding == "minilm":
            from rss_gym.policies.text_encoders import MiniLMEncoder

            self.text = MiniLMEncoder()
            self.space = spaces.Box(-1.0, 1.0, (MiniLMEncoder.dim,), np.float32)
        else:
            from rss_gym.policies.text_encoders import HashingTextEncoder

            self.text = HashingTextEncoder(max_tokens=max_tokens)
            self.space = spaces.Box(0, self.text.buckets + 1, (max_tokens,), np.int64)

    @classmethod
    def for_space(cls, space: spaces.Box) -> InstructionEncoder:
        """The encoder that produced values of ``space`` (a model's ``observation_space["instruction"]``)."""
        if np.issubdtype(space.dtype, np.integer):
            return cls("tokens", max_tokens=space.shape[0])
        return cls("minilm")

    def __call__(self, text: str) -> np.ndarray:
        if self.encoding == "minilm":
            return self.text.encode_numpy([text])[0].astype(np.float32)
        ids = self.text.token_ids(text)[: self.max_tokens]
        out = np.full(self.max_tokens, self.text.PAD, dtype=np.int64)
        out[: len(ids)] = ids
        return out


class InstructionEncoding(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Turns ``obs["instruction"]`` into a Box SB3 accepts: MiniLM embeddings or hashed token ids.

    ``null_prob`` replaces the instruction by the null one (``""``) with that probability at each
    reset (condition dropout for RL), so that ``ResidualSteering(model)`` has a null the policy
    knows; ``null_encoding`` is that null's encoding.
    """

    def __init__(
        self,
        env: gym.Env,
        encoding: str = "minilm",
        null_prob: float = 0.0,
        max_tokens: int = 32,
        seed: int | None = None,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self, encoding=encoding, null_prob=null_prob, max_tokens=max_tokens, seed=seed
        )
        gym.ObservationWrapper.__init__(self, env)
        self.encoding, self.null_prob, self.max_tokens = encoding, null_prob, max_tokens
        self.encoder = InstructionEncoder(encoding, max_tokens)
        self.observation_space = spaces.Dict({**env.observation_space.spaces, "instruction": self.encoder.space})
        self.null_encoding = self.encode("")
        self._rng = np.random.default_rng(seed)
        self._dropped = False

    def encode(self, text: str) -> np.ndarray:
        return self.encoder(text)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._dropped = self._rng.random() < self.null_prob
        return super().reset(seed=seed, options=options)

    def observation(self, obs: dict) -> dict:
        text = "" if self._dropped else obs["instruction"]
        return {**obs, "instruction": self.encode(text)}


class LanguageFeaturesExtractor(nn.Module):
    """SB3 features extractor: an MLP per Box entry, token ids through an embedding, concatenated."""

    def __new__(cls, observation_space: spaces.Dict, features_dim: int = 128):
        from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

        class _Extractor(BaseFeaturesExtractor):
            def __init__(self, space: spaces.Dict, dim: int):
                super().__init__(space, features_dim=dim * len(space.spaces))
                self.nets = nn.ModuleDict()
                for key, sub in space.spaces.items():
                    if key == "instruction" and np.issubdtype(sub.dtype, np.integer):
                        self.nets[key] = _TokenBag(int(sub.high.max()) + 1, dim)
                    else:
                        self.nets[key] = nn.Sequential(nn.Flatten(), nn.Linear(int(np.prod(sub.shape)), dim), nn.ReLU())

            def forward(self, obs: dict) -> torch.Tensor:
                return torch.cat([net(obs[k]) for k, net in self.nets.items()], dim=-1)

        return _Extractor(observation_space, features_dim)


class _TokenBag(nn.Module):
    def __init__(self, vocab: int, dim: int):
        super().__init__()
        self.embed = nn.EmbeddingBag(vocab, dim, mode="mean")
        self.out = nn.ReLU()

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        return self.out(self.embed(ids.long()))


class SB3ResidualSteering:
    """Steers a stable-baselines3 model at its policy's ``_predict``; ``predict()`` works as usual.

    PPO / A2C: the action distribution (Gaussian by its mean, Categorical by its log-probabilities);
    SAC: the mean before the tanh squash, keeping the conditional log-std; TD3: the actor's output
    before its final tanh; DQN: the Q-values. ``null`` defaults to the ``null_encoding`` of the
    model's env (``InstructionEncoding``). Use it as a context manager, or call ``restore()``.
    """

    def __init__(self, model, gamma: float = 1.5, *, null: Any = None, instruction_key: str = "instruction", **knobs):
        self.model, self.policy = model, model.policy
        if null is None:
            env = model.get_env()
            if env is None:
                raise ValueError("give null= (the null instruction's encoding): the model has no env to ask")
            null = env.get_attr("null_encoding")[0]
        self.null = torch.as_tensor(np.asarray(null), device=self.policy.device)
        self.core = ResidualSteering(lambda obs: None, gamma, null=self.null, instruction_key=instruction_key, **knobs)
        self.gamma = self.core.gamma
        self._original = self.policy._predict
        self.policy._predict = self._predict

    def __getattr__(self, name: str) -> Any:
        return getattr(self.model, name)

    def restore(self) -> None:
        """Put the model's own ``_predict`` back."""
        self.policy._predict = self._original

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.restore()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        return self.model.predict(observation, state, episode_start, deterministic)

    def _combine(self, cond, null):
        return self.core._combination(self.gamma, cond, null).pair(cond, null)

    def _pair(self, fn, obs):
        return self.core._branches(fn, (obs,), {})

    def _predict(self, observation, deterministic: bool = False) -> torch.Tensor:
        p = self.policy
        if self.core._is_identity(self.gamma):
            return self._original(observation, deterministic)
        name = type(p).__name__
        if hasattr(p, "get_distribution") and hasattr(p, "mlp_extractor"):  # PPO, A2C
            holder = {}

            def dist_of(obs):
                d = p.get_distribution(obs)
                holder["sb3"] = d
                return d.distribution

            cond, null = self._pair(dist_of, observation)
            sb3 = holder["sb3"]
            sb3.distribution = self._combine(cond, null)
            return sb3.get_actions(deterministic=deterministic)
        if hasattr(p, "actor") and hasattr(p.actor, "get_action_dist_params"):  # SAC
            actor = p.actor
            (mc, lc, kw), (mn, _, _) = self._pair(lambda o: actor.get_action_dist_params(o), observation)
            mean = self._combine(mc, mn)
            return actor.action_dist.actions_from_params(mean, lc, deterministic=deterministic, **kw)
        if hasattr(p, "actor") and hasattr(p.actor, "mu"):  # TD3
            actor = p.actor
            head = actor.mu
            squash = isinstance(head[-1], nn.Tanh)
            pre = head[:-1] if squash else head

            def raw(o):
                return pre(actor.extract_features(o, actor.features_extractor))

            out = self._combine(*self._pair(raw, observation))
            return torch.tanh(out) if squash else out
        if hasattr(p, "q_net"):  # DQN
            q = self._combine(*self._pair(lambda o: p.q_net(o), observation))
            return q.argmax(dim=1).reshape(-1)
        raise TypeError(f"no steering hook for SB3 policy {name}; supported: PPO, A2C, SAC, TD3, DQN")
