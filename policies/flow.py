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
    ``context(obs)`` is the part of the velocity that does not change between steps (the fused
    observation and instruction features): ``velocity(x_t, t, obs, context=...)`` takes it
    precomputed, so that a sampler computes it once per sample, as ``sample`` does.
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

    def context(self, obs: dict) -> torch.Tensor:
        """(B, fuse_dim): what the velocity reads of ``obs``, the same at every denoising step."""
        return self.features(obs)

    def velocity(
        self, x_t: torch.Tensor, t: torch.Tensor, obs: dict, context: torch.Tensor | None = None
    ) -> torch.Tensor:
        """The velocity at ``x_t`` (B, horizon, action_dim), time ``t`` ((B,) or a scalar);
        ``context`` is ``self.context(obs)`` when the caller has it already."""
        feats = self.features(obs) if context is None else context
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
        """An action chunk integrated from ``noise`` (default: drawn with ``generator``) by
        ``steps`` Euler steps of ``velocity_fn(x_t, t, obs)`` (default: the policy's velocity, its
        context computed once); ``t`` is the step's time, one scalar tensor for the whole batch."""
        steps = steps or self.config.flow_steps
        b = len(obs["instruction"])
        shape = (b, self.config.horizon, self.config.action_dim)
        device = self.text_mean.device  # the noise is drawn where the policy runs
        x = noise if noise is not None else torch.randn(shape, generator=generator, device=device)
        if velocity_fn is None:
            context = self.context(obs)  # once: it does not change between steps

            def velocity_fn(x_t, t, obs):
                return self.velocity(x_t, t, obs, context=context)

        dt = 1.0 / steps
        for i in range(steps):
            t = torch.full((), i * dt, device=x.device)  # one time for the batch: velocity() expands it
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

    def to_chunk(self, output: torch.Tensor) -> torch.Tensor:
        return output[:, : self.config.execute]
