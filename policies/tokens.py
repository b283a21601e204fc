"""A discretized-action policy: each action dimension as logits over bins (RT-style tokens)."""

from __future__ import annotations

import torch
from torch.distributions import Categorical, Independent

from rss_gym.policies.base import LanguagePolicy, PolicyConfig, mlp


class TokenPolicy(LanguagePolicy):
    """``policy(obs)`` is an ``Independent(Categorical)`` over ``bins`` values per action dimension."""

    def __init__(self, config: PolicyConfig):
        super().__init__(config)
        self.head = mlp(self.fuse_dim, config.hidden, config.action_dim * config.bins, config.layers)
        self.register_buffer("centers", torch.linspace(-1.0, 1.0, config.bins))

    def forward(self, obs) -> Independent:
        logits = self.head(self.features(obs)).view(-1, self.config.action_dim, self.config.bins)
        # unvalidated: logits from the network are always valid, and the checks cost more than the head at batch 1
        return Independent(Categorical(logits=logits, validate_args=False), 1, validate_args=False)

    def tokenize(self, actions: torch.Tensor) -> torch.Tensor:
        return torch.bucketize(actions.clamp(-1, 1), (self.centers[1:] + self.centers[:-1]) / 2)

    def loss(self, obs, actions: torch.Tensor) -> torch.Tensor:
        return -self(obs).log_prob(self.tokenize(actions[:, 0]))

    def to_action(self, output: Independent) -> torch.Tensor:
        return self.centers[output.base_dist.logits.argmax(-1)]
