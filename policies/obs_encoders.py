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

    def normalize(self, state: torch.Tensor) -> torch.Tensor:
        return (state - self.mean) / self.std

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.net(self.normalize(state))


class SlotPointer(nn.Module):
    """Attention from the instruction over the state's entities (objects, zones): a pointer.

    ``slots`` lists, per entity, the indices of its entries in the state vector (-1: padding that
    reads as 0). Each head's query comes from the instruction and the observation features, each
    entity's key is linear in its (normalized) entries plus a learned identity (cheap: the keys of
    all entities of a batch of 1024 cost less than the policy's first layer); the output is, per head,
    the attention-weighted entries themselves, so that "the red can" hands the head network that
    can's exact position relative to the gripper. Entities absent from the scene (all entries 0)
    are masked out.
    """

    def __init__(self, slots: list[list[int]], query_dim: int, heads: int = 4, dim: int = 32):
        super().__init__()
        width = {len(s) for s in slots}
        if len(width) != 1:
            raise ValueError(f"every slot needs the same number of entries (pad with -1), got widths {sorted(width)}")
        self.register_buffer("index", torch.tensor(slots, dtype=torch.long))
        self.heads, self.dim, self.width = heads, dim, width.pop()
        self.identity = nn.Parameter(torch.randn(len(slots), dim) * 0.1)
        self.key = nn.Linear(self.width, dim, bias=False)
        self.query = nn.Linear(query_dim, heads * dim)
        self.out_dim = heads * self.width

    def forward(self, state: torch.Tensor, raw: torch.Tensor, query: torch.Tensor) -> torch.Tensor:
        """``state`` normalized and ``raw`` (B, state_dim); ``query`` (B, query_dim) -> (B, out_dim)."""
        pad = state.new_zeros(state.shape[0], 1)
        index = torch.where(self.index < 0, state.shape[1], self.index)
        entries = torch.cat([state, pad], dim=1)[:, index]  # (B, S, width)
        present = torch.cat([raw, pad], dim=1)[:, index].abs().sum(-1) > 0  # (B, S)
        entries = entries * present.unsqueeze(-1)
        keys = self.key(entries) + self.identity
        q = self.query(query).view(-1, self.heads, self.dim)
        logits = q @ keys.transpose(1, 2) / self.dim**0.5  # (B, heads, S); matmul: einsum's bmm, less dispatch
        weights = logits.masked_fill(~present.unsqueeze(1), -1e9).softmax(-1)
        return (weights @ entries).flatten(1)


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
