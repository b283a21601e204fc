"""A Gaussian MLP policy: a diagonal Normal over the next action."""

from __future__ import annotations

import math

import torch
from torch.distributions import Independent, Normal

from rss_gym.policies.base import LanguagePolicy, PolicyConfig, mlp


class GaussianPolicy(LanguagePolicy):
    """``policy(obs)`` is an ``Independent(Normal)`` over actions, its mean unsquashed."""

    def __init__(self, config: PolicyConfig):
        super().__init__(config)
        self.head = mlp(self.fuse_dim, config.hidden, 2 * config.action_dim, config.layers)

    def forward(self, obs) -> Independent:
        mean, log_std = self.head(self.features(obs)).chunk(2, dim=-1)
        return Independent(Normal(mean, log_std.clamp(-5.0, 1.0).exp()), 1)

    def loss(self, obs, actions: torch.Tensor) -> torch.Tensor:
        # The mean learns by squared error and the scale by the likelihood of the detached mean:
        # plain Gaussian NLL lets a wide scale excuse a poor mean (it underfits the expert badly).
        mean, log_std = self.head(self.features(obs)).chunk(2, dim=-1)
        log_std = log_std.clamp(-5.0, 1.0)
        target = actions[:, 0]
        mse = ((mean - target) ** 2).sum(-1)
        # Normal(mean.detach(), exp(log_std)).log_prob(target), without building the distribution
        nll = (0.5 * ((target - mean.detach()) * torch.exp(-log_std)) ** 2 + log_std + 0.5 * math.log(2 * math.pi)).sum(
            -1
        )
        return mse + 0.1 * nll

    def to_action(self, output: Independent) -> torch.Tensor:
        return output.mean
