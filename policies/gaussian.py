"""A Gaussian MLP policy: a diagonal Normal over the next action, or over a chunk of the next ones."""

from __future__ import annotations

import math

import torch
from torch.distributions import Independent, Normal

from rss_gym.policies.base import LanguagePolicy, PolicyConfig, mlp


class GaussianPolicy(LanguagePolicy):
    """``policy(obs)`` is an ``Independent(Normal)`` over actions, its mean unsquashed.

    With ``config.horizon`` 1 its event is the next action, shape (B, action_dim). With a
    horizon H > 1 it predicts the next H actions at once (action chunking, as ACT does, with a
    regression head): the event is (B, H, action_dim), trained on the demonstration's next H
    actions, and the first ``config.execute`` of them are executed. Steering combines the whole
    chunk's means.
    """

    def __init__(self, config: PolicyConfig):
        super().__init__(config)
        self.head = mlp(self.fuse_dim, config.hidden, 2 * config.horizon * config.action_dim, config.layers)

    def _mean_log_std(self, obs) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.head(self.features(obs))
        if self.config.horizon > 1:
            out = out.view(-1, self.config.horizon, 2 * self.config.action_dim)
        mean, log_std = out.chunk(2, dim=-1)
        return mean, log_std.clamp(-5.0, 1.0)

    def forward(self, obs) -> Independent:
        mean, log_std = self._mean_log_std(obs)
        return Independent(Normal(mean, log_std.exp()), mean.dim() - 1)

    def loss(self, obs, actions: torch.Tensor) -> torch.Tensor:
        # The mean learns by squared error and the scale by the likelihood of the detached mean:
        # plain Gaussian NLL lets a wide scale excuse a poor mean (it underfits the expert badly).
        mean, log_std = self._mean_log_std(obs)
        target = actions[:, 0] if self.config.horizon == 1 else actions
        mse = ((mean - target) ** 2).sum(-1)
        # Normal(mean.detach(), exp(log_std)).log_prob(target), without building the distribution
        nll = (0.5 * ((target - mean.detach()) * torch.exp(-log_std)) ** 2 + log_std + 0.5 * math.log(2 * math.pi)).sum(
            -1
        )
        loss = mse + 0.1 * nll
        return loss if self.config.horizon == 1 else loss.mean(-1)  # a chunk: the mean over its actions

    def to_action(self, output: Independent) -> torch.Tensor:
        return output.mean if self.config.horizon == 1 else output.mean[:, 0]

    def to_chunk(self, output: Independent) -> torch.Tensor:
        return output.mean[:, None] if self.config.horizon == 1 else output.mean[:, : self.config.execute]
