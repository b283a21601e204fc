"""The shared body of the BC policies: observation and text encoders, fused into one feature."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
from rss_gym.policies.obs_encoders import ImageEncoder, StateEncoder
from rss_gym.policies.text_encoders import HashingTextEncoder, MiniLMEncoder
from torch import nn

HEADS = ("gaussian", "flow", "tokens")
TEXT_ENCODERS = ("hashing", "minilm")


@dataclass
class PolicyConfig:
    """Everything needed to rebuild a policy; saved beside its weights."""

    head: str = "gaussian"
    state_dim: int | None = None
    image_size: tuple[int, int] | None = None
    action_dim: int = 4
    text_encoder: str = "hashing"
    text_dim: int = 128
    hidden: int = 256
    layers: int = 3
    horizon: int = 1  # actions per prediction (the flow head's chunk)
    flow_steps: int = 10
    bins: int = 21
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if self.head not in HEADS:
            raise ValueError(f"unknown head {self.head!r}; valid heads: {list(HEADS)}")
        if self.text_encoder not in TEXT_ENCODERS:
            raise ValueError(f"unknown text_encoder {self.text_encoder!r}; valid: {list(TEXT_ENCODERS)}")
        if self.state_dim is None and self.image_size is None:
            raise ValueError("a policy needs a state_dim, an image_size or both")
        if self.image_size is not None:
            self.image_size = tuple(self.image_size)

    def to_dict(self) -> dict:
        return asdict(self)


def mlp(inp: int, hidden: int, out: int, layers: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    d = inp
    for _ in range(layers - 1):
        mods += [nn.Linear(d, hidden), nn.LayerNorm(hidden), nn.SiLU()]
        d = hidden
    mods.append(nn.Linear(d, out))
    return nn.Sequential(*mods)


class LanguagePolicy(nn.Module):
    """Base of the BC policies: ``features(obs)`` fuses the observation and the instruction.

    ``obs`` is a dict with ``"state"`` and/or ``"image"`` tensors of batch B and ``"instruction"``,
    a list of B strings (``""`` is the null instruction).
    """

    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.config = config
        c = config
        self.state_encoder = StateEncoder(c.state_dim, c.hidden) if c.state_dim else None
        self.image_encoder = ImageEncoder(c.hidden) if c.image_size else None
        self.text = HashingTextEncoder(c.text_dim) if c.text_encoder == "hashing" else MiniLMEncoder()
        text_out = self.text.dim
        n_obs = (c.state_dim is not None) + (c.image_size is not None)
        self.fuse_dim = c.hidden * n_obs + c.hidden
        self.text_proj = nn.Linear(text_out, c.hidden)

    @property
    def obs_keys(self) -> tuple[str, ...]:
        return tuple(k for k, m in (("state", self.state_encoder), ("image", self.image_encoder)) if m is not None)

    def encode_text(self, instructions: Sequence[str]) -> torch.Tensor:
        """Embeddings of the instructions, each distinct string encoded once per call."""
        unique = list(dict.fromkeys(instructions))
        emb = self.text(unique)
        if len(unique) == len(instructions):
            return self.text_proj(emb)
        index = {t: i for i, t in enumerate(unique)}
        return self.text_proj(emb[torch.tensor([index[t] for t in instructions], device=emb.device)])

    def features(self, obs: Mapping[str, Any]) -> torch.Tensor:
        parts = []
        if self.state_encoder is not None:
            parts.append(self.state_encoder(obs["state"]))
        if self.image_encoder is not None:
            parts.append(self.image_encoder(obs["image"]))
        parts.append(self.encode_text(list(obs["instruction"])))
        return torch.cat(parts, dim=-1)

    # ---- what every head provides -------------------------------------------------------

    def loss(self, obs: Mapping[str, Any], actions: torch.Tensor) -> torch.Tensor:
        """Per-sample BC loss (B,), for demonstration ``actions`` of shape (B, horizon, action_dim)."""
        raise NotImplementedError

    def to_action(self, output: Any) -> torch.Tensor:
        """The (B, action_dim) action to execute now, from the policy's output."""
        raise NotImplementedError

    @torch.no_grad()
    def act(self, obs: Mapping[str, Any], model: nn.Module | None = None) -> np.ndarray:
        """Actions for env observations (one, or a batch from a vector env) as a numpy array.

        ``model`` is what to call instead of the policy itself, e.g. its ``ResidualSteering``.
        """
        batch, single = as_batch(obs, self.obs_keys)
        out = self.to_action((model or self)(batch)).clamp(-1.0, 1.0).cpu().numpy()
        return out[0] if single else out


def as_batch(obs: Mapping[str, Any], keys: Sequence[str]) -> tuple[dict[str, Any], bool]:
    """Env observations as a policy batch: tensors with a batch dimension and a list of strings."""
    text = obs["instruction"]
    single = isinstance(text, str)
    batch: dict[str, Any] = {"instruction": [text] if single else list(text)}
    for k in keys:
        arr = np.asarray(obs[k])
        batch[k] = torch.as_tensor(arr[None] if single else arr)
        if k == "state":
            batch[k] = batch[k].float()
    return batch, single
