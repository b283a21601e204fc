"""Observation encoders: normalized state vectors through an MLP, camera images through a small\ninstruction-modulated CNN with spatial-softmax keypoints."""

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


class SpatialSoftmax(nn.Module):
    """Per feature map, the expected image coordinates of its softmax (robomimic's keypoints):
    (B, C, H, W) -> (B, 2 * keypoints), x and y in [-1, 1]."""

    def __init__(self, channels: int, keypoints: int):
        super().__init__()
        self.keypoints = nn.Conv2d(channels, keypoints, 1)
        self.temperature = nn.Parameter(torch.ones(()))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        maps = self.keypoints(x)
        b, k, h, w = maps.shape
        weights = (maps.flatten(2) / self.temperature).softmax(-1).view(b, k, h, w)
        ys = torch.linspace(-1.0, 1.0, h, device=x.device, dtype=weights.dtype)
        xs = torch.linspace(-1.0, 1.0, w, device=x.device, dtype=weights.dtype)
        return torch.cat([(weights.sum(2) * xs).sum(-1), (weights.sum(3) * ys).sum(-1)], dim=-1)


def random_shift(images: torch.Tensor, pad: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """DrQ's augmentation: each image of (B, C, H, W) padded by ``pad`` (edge pixels repeated) and
    cropped back to H x W at a random offset, drawn per image from ``generator`` (torch's default
    one if None)."""
    b, _, h, w = images.shape
    padded = nn.functional.pad(images, (pad, pad, pad, pad), mode="replicate")
    offsets = torch.randint(0, 2 * pad + 1, (b, 2), generator=generator, device="cpu").to(images.device)
    rows = (offsets[:, :1] + torch.arange(h, device=images.device))[:, None, :, None]  # (B, 1, H, 1)
    cols = (offsets[:, 1:] + torch.arange(w, device=images.device))[:, None, None, :]  # (B, 1, 1, W)
    batch = torch.arange(b, device=images.device)[:, None, None, None]
    channel = torch.arange(images.shape[1], device=images.device)[None, :, None, None]
    return padded[batch, channel, rows, cols]


class CameraEncoder(nn.Module):
    """One camera's uint8 HxWx3 images as a vector, the field's recipe for policies trained from
    scratch: a small CNN whose blocks the instruction modulates (FiLM: a per-channel scale and
    shift, as RT-1's and BC-Z's image encoders), then robomimic's spatial softmax, whose
    keypoints say where in the image each learned feature is, then a linear layer. In training
    mode each image is randomly shifted by up to ``shift`` pixels first (DrQ, robomimic's crop
    randomizer's cheaper cousin)."""

    CHANNELS = (16, 32, 32)  # measured: 2.8x the training steps per second of (32, 64, 64) on 2 CPU cores

    def __init__(self, out_dim: int, condition_dim: int, keypoints: int = 32, shift: int = 4):
        super().__init__()
        c1, c2, c3 = self.CHANNELS
        self.convs = nn.ModuleList(
            [
                nn.Conv2d(3, c1, 5, stride=2, padding=2),
                nn.Conv2d(c1, c2, 3, stride=2, padding=1),
                nn.Conv2d(c2, c3, 3, padding=1),
            ]
        )
        self.norms = nn.ModuleList([nn.GroupNorm(8, c) for c in self.CHANNELS])
        self.film = nn.Linear(condition_dim, 2 * sum(self.CHANNELS))
        nn.init.zeros_(self.film.weight)  # starts unconditioned
        nn.init.zeros_(self.film.bias)
        self.pool = SpatialSoftmax(c3, keypoints)
        self.out = nn.Linear(2 * keypoints, out_dim)
        self.shift = shift

    def forward(self, image: torch.Tensor, condition: torch.Tensor) -> torch.Tensor:
        """``image`` (B, H, W, 3) uint8, ``condition`` (B, condition_dim) -> (B, out_dim)."""
        x = image.permute(0, 3, 1, 2).float() / 255.0
        if self.training and self.shift:
            x = random_shift(x, self.shift)
        films = self.film(condition).split([2 * c for c in self.CHANNELS], dim=-1)
        for conv, norm, film in zip(self.convs, self.norms, films, strict=True):
            scale, shift = film[:, :, None, None].chunk(2, dim=1)
            x = nn.functional.silu(norm(conv(x)) * (1 + scale) + shift)
        return self.out(self.pool(x))
