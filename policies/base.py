"""The shared body of the BC policies: observation and text encoders, fused into one feature."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from rss_gym.policies.obs_encoders import CameraEncoder, SlotPointer, StateEncoder
from rss_gym.text_encoders import NULL_INSTRUCTION, NULL_TOKEN, HashingTextEncoder, MiniLMEncoder

HEADS = ("gaussian", "flow", "tokens")
TEXT_ENCODERS = ("hashing", "minilm")
NULLS = ("token", "empty")  # the null instruction: a dedicated learned token, or the empty string
CAMERAS = ("image", "wrist_image")  # the observation keys of the envs' cameras: agentview, eye-in-hand


@dataclass
class PolicyConfig:
    """Everything needed to rebuild a policy; saved beside its weights."""

    head: str = "gaussian"
    state_dim: int | None = None
    image_size: tuple[int, int] | None = None
    # the cameras read, by observation key (see CAMERAS): by default the agentview ("image") when
    # image_size is given; a VLA's two: ["image", "wrist_image"]
    cameras: list[str] | None = None
    action_dim: int = 4
    text_encoder: str = "hashing"
    text_dim: int = 128
    hidden: int = 256
    layers: int = 3
    horizon: int = 1  # actions per prediction: a chunk for the flow and Gaussian heads (tokens: 1)
    execute: int = 1  # of each predicted chunk, the actions executed before the policy is asked again
    flow_steps: int = 10
    bins: int = 21
    null_instruction: str = "token"  # what condition dropout and steering's null branch feed: see NULLS
    slots: list[list[int]] | None = None  # the state's entities (e.g. TabletopEnv.state_slots()): a pointer
    pointer_heads: int = 4
    # what the env is made with besides its obs mode, for the state this policy reads (e.g. LIBERO's
    # {"object_states": [...]}); evaluation makes its envs so
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if self.head not in HEADS:
            raise ValueError(f"unknown head {self.head!r}; valid heads: {list(HEADS)}")
        if self.text_encoder not in TEXT_ENCODERS:
            raise ValueError(f"unknown text_encoder {self.text_encoder!r}; valid: {list(TEXT_ENCODERS)}")
        if self.null_instruction not in NULLS:
            raise ValueError(f"unknown null_instruction {self.null_instruction!r}; valid: {list(NULLS)}")
        if self.state_dim is None and self.image_size is None:
            raise ValueError("a policy needs a state_dim, an image_size or both")
        if self.image_size is not None:
            self.image_size = tuple(self.image_size)
            self.cameras = list(self.cameras or ["image"])
        elif self.cameras:
            raise ValueError(f"cameras {self.cameras} need an image_size")
        if self.cameras is not None:
            unknown = [c for c in self.cameras if c not in CAMERAS]
            if unknown or "image" not in self.cameras or len(set(self.cameras)) != len(self.cameras):
                raise ValueError(
                    f"cameras {self.cameras!r}: valid are {list(CAMERAS)}, each once, the agentview ('image') among them"
                )
        if self.head == "tokens" and self.horizon != 1:
            raise ValueError(f"the tokens head predicts one action: horizon must be 1, got {self.horizon}")
        if not 1 <= self.execute <= self.horizon:
            raise ValueError(f"execute must be in [1, horizon={self.horizon}], got {self.execute}")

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

    ``obs`` is a dict with ``"state"`` and/or the cameras' (``"image"``, ``"wrist_image"``) tensors
    of batch B and ``"instruction"``,
    a list of B strings. :attr:`null_instruction` is the policy's null (what condition dropout
    trains and ``ResidualSteering`` feeds its null branch): with ``null_instruction="token"`` a
    dedicated learned embedding that no text reaches, so that the blank instruction ``""`` is a
    text like any other; with ``"empty"`` the empty string itself.

    The instruction's embedding conditions the observation features by FiLM (a per-feature scale
    and shift, as in RT-1 and BC-Z), inside each camera's CNN too, and is also concatenated to them. With ``config.slots`` (the
    state's objects and zones), a :class:`SlotPointer` lets the instruction pick entities out of
    the state and hands their entries to the head. A frozen text encoder's
    embeddings are centred and scaled with statistics of the training instructions (see
    :meth:`fit_text`), as the state is.
    """

    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.config = config
        c = config
        self.state_encoder = StateEncoder(c.state_dim, c.hidden) if c.state_dim else None
        # one encoder per camera, each modulated by the instruction's embedding
        self.camera_encoders = nn.ModuleDict({key: CameraEncoder(c.hidden, c.hidden) for key in c.cameras or ()})
        self.text = HashingTextEncoder(c.text_dim) if c.text_encoder == "hashing" else MiniLMEncoder()
        text_out = self.text.dim
        n_obs = (c.state_dim is not None) + len(self.camera_encoders)
        self.pointer = None
        if c.slots and c.state_dim:
            self.pointer = SlotPointer(c.slots, c.hidden * (n_obs + 1), c.pointer_heads)
        self.fuse_dim = c.hidden * n_obs + c.hidden + (self.pointer.out_dim if self.pointer else 0)
        self.text_proj = nn.Linear(text_out, c.hidden)
        self.film = nn.Linear(c.hidden, 2 * c.hidden * n_obs)
        nn.init.zeros_(self.film.weight)  # starts as plain concatenation
        nn.init.zeros_(self.film.bias)
        self.register_buffer("text_mean", torch.zeros(text_out))
        self.register_buffer("text_scale", torch.ones(()))
        self.null_embedding = nn.Parameter(torch.zeros(c.hidden)) if c.null_instruction == "token" else None

    @property
    def obs_keys(self) -> tuple[str, ...]:
        return ("state",) * (self.state_encoder is not None) + tuple(self.camera_encoders)

    @property
    def null_instruction(self) -> str:
        """The instruction that stands for "no instruction" for this policy."""
        return NULL_TOKEN if self.config.null_instruction == "token" else NULL_INSTRUCTION

    @property
    def text_frozen(self) -> bool:
        return not any(p.requires_grad for p in self.text.parameters())

    @torch.no_grad()
    def fit_text(self, instructions: Sequence[str]) -> None:
        """Centre and scale a frozen encoder's embeddings by the training instructions' statistics.

        One scale for all dimensions (the RMS distance to the mean), so that the encoder's geometry,
        which places a paraphrase near its instruction, is kept. A trainable encoder is left as is.
        """
        texts = [t for t in dict.fromkeys(instructions) if t != self.null_instruction]
        if not self.text_frozen or len(texts) < 2:
            return
        emb = self.text(texts)
        self.text_mean.copy_(emb.mean(0))
        self.text_scale.copy_((emb - emb.mean(0)).pow(2).sum(-1).mean().sqrt().clamp(min=1e-6))

    def _unique_text(self, instructions: Sequence[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """(U, hidden) embeddings of the distinct instructions, and each instruction's row in them."""
        unique = list(dict.fromkeys(instructions))
        texts = [t for t in unique if t != self.null_instruction or self.null_embedding is None]
        rows = []
        if texts:
            rows.append(self.text_proj((self.text(texts) - self.text_mean) / self.text_scale))
        if len(texts) < len(unique):
            rows.append(self.null_embedding[None])
            texts = [*texts, self.null_instruction]
        emb = torch.cat(rows) if len(rows) > 1 else rows[0]
        index = {t: i for i, t in enumerate(texts)}
        return emb, torch.tensor([index[t] for t in instructions], device=emb.device)

    def encode_text(self, instructions: Sequence[str]) -> torch.Tensor:
        """(B, hidden) embeddings of the instructions, each distinct string encoded once per call."""
        emb, index = self._unique_text(instructions)
        return emb[index]

    def features(self, obs: Mapping[str, Any]) -> torch.Tensor:
        emb, index = self._unique_text(list(obs["instruction"]))
        parts = []
        if self.state_encoder is not None:
            parts.append(self.state_encoder(obs["state"]))
        if self.camera_encoders:
            condition = emb[index]
            parts += [encoder(obs[key], condition) for key, encoder in self.camera_encoders.items()]
        # FiLM per distinct instruction, then one gather spreads both over the batch
        film, text = torch.cat([self.film(emb), emb], dim=-1)[index].split([self.film.out_features, emb.shape[1]], -1)
        scale, shift = film.chunk(2, dim=-1)
        observed = torch.cat(parts, dim=-1)
        out = [observed * (1 + scale) + shift, text]
        if self.pointer is not None:
            state = obs["state"]
            out.append(self.pointer(self.state_encoder.normalize(state), state, torch.cat([observed, text], dim=-1)))
        return torch.cat(out, dim=-1)

    # ---- what every head provides -------------------------------------------------------

    def loss(self, obs: Mapping[str, Any], actions: torch.Tensor) -> torch.Tensor:
        """Per-sample BC loss (B,), for demonstration ``actions`` of shape (B, horizon, action_dim)."""
        raise NotImplementedError

    def to_action(self, output: Any) -> torch.Tensor:
        """The (B, action_dim) action to execute now, from the policy's output."""
        raise NotImplementedError

    def to_chunk(self, output: Any) -> torch.Tensor:
        """The (B, execute, action_dim) actions to execute open loop, from the policy's output."""
        return self.to_action(output)[:, None]

    @torch.no_grad()
    def act(
        self, obs: Mapping[str, Any], model: nn.Module | None = None, chunk: bool = False, **call: Any
    ) -> np.ndarray:
        """Actions for env observations (one, or a batch from a vector env) as a numpy array.

        ``model`` is what to call instead of the policy itself, e.g. its ``ResidualSteering``;
        ``call`` goes to that call (a flow policy's ``steps``). With ``chunk=True`` each is the
        (``config.execute``, action_dim) chunk to execute before asking again (what the lockstep
        runner takes); else the action to execute now.
        """
        batch, single = as_batch(obs, self.obs_keys, self.text_mean.device)
        output = (model or self)(batch, **call)
        out = (self.to_chunk(output) if chunk else self.to_action(output)).clamp(-1.0, 1.0).cpu().numpy()
        return out[0] if single else out

    @torch.no_grad()
    def reads_as_null(self, instruction: str) -> bool:
        """Whether ``instruction`` reaches the policy as its null instruction does: the null
        itself, or a text the encoder embeds exactly as it (under the empty null, ``" "`` for the
        MiniLM and hashing encoders). No text reaches the learned null token."""
        if instruction == self.null_instruction:
            return True
        if self.null_embedding is not None:
            return False
        return bool(torch.equal(self.text([instruction])[0], self.text([self.null_instruction])[0]))


def as_batch(
    obs: Mapping[str, Any], keys: Sequence[str], device: torch.device | str | None = None
) -> tuple[dict[str, Any], bool]:
    """Env observations as a policy batch: tensors (on ``device``) with a batch dimension and a
    list of strings; and whether ``obs`` was one observation rather than a batch."""
    text = obs["instruction"]
    single = isinstance(text, str)
    batch: dict[str, Any] = {"instruction": [text] if single else list(text)}
    for k in keys:
        arr = np.asarray(obs[k])
        batch[k] = torch.as_tensor(arr[None] if single else arr, device=device)
        if k == "state":
            batch[k] = batch[k].float()
    return batch, single
