"""Observation encoders: normalized state vectors through an MLP, images through a small CNN."""

from __future__ import annotations

import torch
from torch import nn


class StateEncoder(nn.Module):
    """Normalizes the state with statistics fit on the demonstrations, then an MLP."""

    def __init__(self, state_dim: int, out_dim: int):
        super().__init__()
        self.register_buffer("mean", torch.zeros(state_dim))
        self.register_buffer("std", torch.ones(state_dim))
        self.net = nn.Sequential(nn.Linear(state_dim, out_dim), nn.SiLU(), nn.Linear(out_dim, out_dim))

    @property
    def fitted(self) -> bool:
        return bool((self.mean != 0).any() or (self.std != 1).any())

    def fit(self, states: torch.Tensor) -> None:
        self.mean.copy_(states.mean(0))
        self.std.copy_(states.std(0).clamp(min=1e-3))

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.net((state - self.mean) / self.std)


class ImageEncoder(nn.Module):
    """A small CNN over uint8 HxWx3 images (as the envs give them), pooled to a vector."""

    def __init__(self, out_dim: int):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(3, 32, 5, stride=2, padding=2),
            nn.SiLU(),
            nn.Conv2d(32, 64, 3, stride=2, padding=1),
            nn.SiLU(),
            nn.Conv2d(64, 64, 3, stride=2, padding=1),
            nn.SiLU(),
            nn.AdaptiveAvgPool2d(4),
            nn.Flatten(),
            nn.Linear(64 * 16, out_dim),
        )

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        x = image.permute(0, 3, 1, 2).float() / 255.0
        return self.net(x)
