"""stable-baselines3 integration: instruction observations SB3 accepts, and a features extractor
that reads them. Steering an SB3 model is ``ResidualSteering(model)`` (see ``sb3_steering``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from rss_gym.text_encoders import HashingTextEncoder, MiniLMEncoder

ENCODINGS = ("minilm", "tokens")


class InstructionEncoder:
    """An instruction as a Box value: its MiniLM embedding, or its hashed token ids (padded)."""

    def __init__(self, encoding: str = "minilm", max_tokens: int = 32):
        if encoding not in ENCODINGS:
            raise ValueError(f"unknown encoding {encoding!r}; valid encodings: {list(ENCODINGS)}")
        self.encoding, self.max_tokens = encoding, max_tokens
        if encoding == "minilm":
            self.text = MiniLMEncoder()
            self.space = spaces.Box(-1.0, 1.0, (MiniLMEncoder.dim,), np.float32)
        else:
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


class LanguageFeaturesExtractor(BaseFeaturesExtractor):
    """SB3 features extractor: an MLP per Box entry, token ids through an embedding, concatenated."""

    def __init__(self, observation_space: spaces.Dict, features_dim: int = 128):
        super().__init__(observation_space, features_dim=features_dim * len(observation_space.spaces))
        self.nets = nn.ModuleDict()
        for key, sub in observation_space.spaces.items():
            if key == "instruction" and np.issubdtype(sub.dtype, np.integer):
                self.nets[key] = _TokenBag(int(sub.high.max()) + 1, features_dim)
            else:
                self.nets[key] = nn.Sequential(
                    nn.Flatten(), nn.Linear(int(np.prod(sub.shape)), features_dim), nn.ReLU()
                )

    def forward(self, obs: dict) -> torch.Tensor:
        return torch.cat([net(obs[k]) for k, net in self.nets.items()], dim=-1)


class _TokenBag(nn.Module):
    def __init__(self, vocab: int, dim: int):
        super().__init__()
        self.embed = nn.EmbeddingBag(vocab, dim, mode="mean")
        self.out = nn.ReLU()

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        return self.out(self.embed(ids.long()))
