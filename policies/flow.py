"""A flow-matching policy over an action chunk (pi0-style), sampled with N Euler steps."""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from rss_gym.policies.base import LanguagePolicy, PolicyConfig, mlp

VelocityFn = Callable[[torch.Tensor, torch.Tensor, dict], torch.Tensor]


class FlowPolicy(LanguagePolicy):
    """``policy(obs)`` samples a (B, horizon, action_dim) action chunk from noise.

    ``velocity(x_t, t, obs)`` is the learned velocity field; ``sample(obs, velocity_fn=...)``
    integrates any velocity function with the same signature, so that steering can guide every
    denoising step (``ResidualSteering`` does this by itself for a policy like this one).
    """

    def __init__(self, config: PolicyConfig):
        super().__init__(config)
        c = config
        self.chunk = c.horizon * c.action_dim
        self.time_dim = 32
        self.net = mlp(self.fuse_dim + self.chunk + self.time_dim, c.hidden, self.chunk, c.layers + 1)

    def _time(self, t: torch.Tensor) -> torch.Tensor:
        half = self.time_dim // 2
        freqs = torch.exp(-math.log(1000.0) * torch.arange(half, device=t.device) / half)
        angles = t.reshape(-1, 1) * freqs * 100.0
        return torch.cat([angles.sin(), angles.cos()], dim=-1)

    def velocity(self, x_t: torch.Tensor, t: torch.Tensor, obs: dict) -> torch.Tensor:
        feats = self.features(obs)
        t = t.expand(x_t.shape[0]) if t.dim() == 0 else t
        v = self.net(torch.cat([feats, x_t.flatten(1), self._time(t)], dim=-1))
        return v.view_as(x_t)

    def sample(
        self,
        obs: dict,
        velocity_fn: VelocityFn | None = None,
        noise: torch.Tensor | None = None,
        steps: int | None = None,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        velocity_fn = velocity_fn or self.velocity
        steps = steps or self.config.flow_steps
        b = len(obs["instruction"])
        shape = (b, self.config.horizon, self.config.action_dim)
        x = noise if noise is not None else torch.randn(shape, generator=generator)
        dt = 1.0 / steps
        for i in range(steps):
            t = torch.full((b,), i * dt)
            x = x + dt * velocity_fn(x, t, obs)
        return x

    def forward(self, obs, noise: torch.Tensor | None = None, steps: int | None = None) -> torch.Tensor:
        """A sampled action chunk; ``steps`` Euler steps (default: ``config.flow_steps``)."""
        return self.sample(obs, noise=noise, steps=steps)

    def loss(self, obs, actions: torch.Tensor) -> torch.Tensor:
        x1 = actions
        x0 = torch.randn_like(x1)
        t = torch.rand(x1.shape[0], device=x1.device)
        x_t = (1 - t)[:, None, None] * x0 + t[:, None, None] * x1
        return ((self.velocity(x_t, t, obs) - (x1 - x0)) ** 2).flatten(1).mean(1)

    def to_action(self, output: torch.Tensor) -> torch.Tensor:
        return output[:, 0]
