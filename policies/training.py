"""Behaviour cloning on demonstrations, with condition dropout and MCSI.

MCSI (Monte Carlo Syntactic Integration): each sample's loss is the mean of the policy loss over
the K points of its instruction's neighbourhood, the instruction and K - 1 paraphrases from a
teacher (the paper's Expected Semantic Loss). Condition
dropout replaces the instruction by the policy's null instruction with probability ``cond_dropout``, so
that the policy learns the null branch ``ResidualSteering`` needs.
"""

from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from rss_gym.demos.dataset import DemoDataset
from rss_gym.language.teachers import Teacher, make_teacher
from rss_gym.policies.base import LanguagePolicy
from rss_gym.policies.protocol import policy_device, resolve_device


@dataclass
class TrainConfig:
    steps: int = 3000
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup: int = 200
    ema: float = 0.999
    grad_clip: float = 10.0
    cond_dropout: float = 0.1
    mcsi_k: int = 0  # 0: plain BC; K > 1: MCSI over the instruction and K - 1 paraphrases
    # MCSI: how many of the K points each sample is trained under per step, drawn at random (0: all
    # K, the exact mean). Fewer draws estimate the same expected loss at a fraction of the cost, so
    # that MCSI sees as many samples per step as plain BC for the same compute.
    mcsi_draws: int = 0
    teacher: str = "grammar"
    # fp32 unless asked: "bf16" runs the matrix products in bfloat16 (autocast; weights, optimizer
    # and loss stay float32), "auto" does so only on a CPU with native bf16 (AMX or AVX512-BF16).
    # bf16 was 1.16x faster at batch 1024 with the pointer (benchmarks/speed/training.py), but the
    # quick recipe's tokens policy trained in bf16 diverged after 4,500 steps (loss 1.0 -> 2.5,
    # Origin 2-64% per suite; docs/research/training_levers.md) where fp32 trains it to 0.7, and a
    # default that depended on the CPU trained the same command in another precision elsewhere.
    precision: str = "fp32"  # fp32 | bf16 | auto
    seed: int = 0
    log_dir: str | None = None
    log_every: int = 50


class EMA:
    """Exponential moving average of a model's trained weights (decay warmed up as in common practice)."""

    def __init__(self, model: torch.nn.Module, decay: float):
        self.decay, self.model, self.updates = decay, copy.deepcopy(model).eval(), 0
        # Only the trained weights move; frozen ones (a pretrained text encoder) are copies already.
        own = dict(self.model.named_parameters())
        trained = [(n, p) for n, p in model.named_parameters() if p.requires_grad]
        self._sources = [p for _, p in trained]
        self._params = [own[n] for n, _ in trained]
        self._buffers = list(zip(self.model.buffers(), model.buffers(), strict=True))
        for p in self.model.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self) -> None:
        """Move the average toward the model's current weights; buffers are copied."""
        self.updates += 1
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))
        torch._foreach_lerp_(self._params, [p.detach() for p in self._sources], 1 - d)
        for e, b in self._buffers:
            e.copy_(b)


PRECISIONS = ("auto", "bf16", "fp32")


def uses_bf16(precision: str) -> bool:
    """Whether training at ``precision`` runs its matrix products in bfloat16 on this machine."""
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r}; valid: {list(PRECISIONS)}")
    if precision == "auto":
        return torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported()
    return precision == "bf16"


def cosine_with_warmup(step: int, warmup: int, total: int) -> float:
    if step < warmup:
        return (step + 1) / warmup
    return 0.5 * (1 + math.cos(math.pi * min(1.0, (step - warmup) / max(1, total - warmup))))


class Neighbourhoods:
    """The K points of an instruction's neighbourhood: the instruction itself and K - 1 teacher
    paraphrases (the expectation is over wordings around the instruction, which is one of them),
    asked once and cached."""

    def __init__(self, teacher: Teacher, k: int, seed: int):
        self.teacher, self.k, self.seed, self.table = teacher, k, seed, {}

    def __call__(self, instruction: str) -> list[str]:
        if instruction not in self.table:
            rest = self.teacher.paraphrases(instruction, self.k - 1, seed=self.seed) if self.k > 1 else []
            self.table[instruction] = [instruction, *rest]
        return self.table[instruction]


def train_bc(
    policy: LanguagePolicy,
    demos: str | Path | list[str | Path] | DemoDataset,
    config: TrainConfig | None = None,
    teacher: Teacher | None = None,
    progress: bool = True,
    device: str | torch.device = "cpu",
) -> tuple[LanguagePolicy, list[dict]]:
    """Train ``policy`` on ``demos`` (a file, several, or a dataset) on ``device`` (``"auto"``:
    CUDA when torch sees one; the recipe is the same on any); returns the EMA policy (in eval
    mode, on that device) and the loss history."""
    cfg = config or TrainConfig()
    device = resolve_device(device) if isinstance(device, str) else torch.device(device)
    if device.type == "cuda":  # deterministic cuBLAS, for use_deterministic_algorithms below
        os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    bf16 = uses_bf16(cfg.precision)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    keys = policy.obs_keys
    data = (
        demos
        if isinstance(demos, DemoDataset)
        else DemoDataset(demos, obs_keys=keys, action_horizon=policy.config.horizon)
    )
    if policy.state_encoder is not None and not policy.state_encoder.fitted:  # fine-tuning keeps its statistics
        # The statistics of the expert's own states: a learner's relabelled rollouts (DAgger) reach far
        # off them (a can pushed off the table) and would stretch the scale of what the grasp must aim by.
        expert = [d for d in data.demos if not d.relabelled] or data.demos
        policy.state_encoder.fit(torch.as_tensor(np.concatenate([d.obs["state"] for d in expert])).float())
        policy.fit_text([d.instruction for d in data.demos])
    hoods = None
    if cfg.mcsi_k > 0:
        if not 0 <= cfg.mcsi_draws <= cfg.mcsi_k:
            raise ValueError(f"mcsi_draws must be in [0, mcsi_k={cfg.mcsi_k}], got {cfg.mcsi_draws}")
        hoods = Neighbourhoods(teacher or make_teacher(cfg.teacher), cfg.mcsi_k, cfg.seed)
    if policy_device(policy) != device:  # after the statistics: they are fitted where the demonstrations are
        policy.to(device)
    # Whole dataset as tensors: small enough, and far faster than a DataLoader on CPU.
    obs_all = {k: torch.as_tensor(data.obs[k]).to(device) for k in keys}  # on the CPU, the dataset's own arrays
    if "state" in obs_all:
        obs_all["state"] = obs_all["state"].float()
    distinct = list(dict.fromkeys(d.instruction for d in data.demos))
    instr_index = np.concatenate([[distinct.index(d.instruction)] * len(d.actions) for d in data.demos])
    table = [hoods(t) for t in distinct] if hoods is not None else []  # each instruction's K points
    if any(len(points) != cfg.mcsi_k for points in table):
        raise ValueError(f"every MCSI neighbourhood needs {cfg.mcsi_k} points; the teacher gave fewer")
    actions_all = torch.stack([data[i]["actions"] for i in range(len(data))]).to(device)
    n = len(data)
    null = policy.null_instruction

    trained = [p for p in policy.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(trained, lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: cosine_with_warmup(s, cfg.warmup, cfg.steps))
    ema = EMA(policy, cfg.ema)
    writer = None
    if cfg.log_dir:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(cfg.log_dir)
    history: list[dict] = []
    policy.train()
    start = time.perf_counter()
    bar = tqdm(
        range(cfg.steps),
        desc=f"train {policy.config.head}"
        + (f" mcsi k={cfg.mcsi_k} draws={cfg.mcsi_draws or cfg.mcsi_k}" if hoods else ""),
        disable=not progress,
    )
    was_deterministic = torch.are_deterministic_algorithms_enabled()
    # On two or more threads a backward op accumulates in a thread-dependent order at large
    # batches: without this, the same seed gives weights that differ in the last bits.
    torch.use_deterministic_algorithms(True)
    try:
        for step in bar:
            b = rng.integers(n, size=cfg.batch_size)
            which = instr_index[b]
            drop = rng.random(cfg.batch_size) < cfg.cond_dropout
            if hoods is None:
                texts = [null if dr else distinct[i] for i, dr in zip(which, drop, strict=True)]
                rows = torch.as_tensor(b, device=device)
                k = 1
            else:  # Expected Semantic Loss: each sample under k points of its neighbourhood
                k = cfg.mcsi_draws or cfg.mcsi_k
                # k distinct points of the K per sample, drawn for the whole batch at once (all K: in order)
                if k == cfg.mcsi_k:
                    points = np.broadcast_to(np.arange(k), (cfg.batch_size, k))
                else:
                    points = np.argsort(rng.random((cfg.batch_size, cfg.mcsi_k)), axis=1)[:, :k]
                texts = [null if dr else table[i][j] for i, dr, js in zip(which, drop, points, strict=True) for j in js]
                rows = torch.as_tensor(b, device=device).repeat_interleave(k)
            obs = {key: obs_all[key][rows] for key in keys}
            obs["instruction"] = texts
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
                loss = policy.loss(obs, actions_all[rows]).float().view(-1, k).mean(1).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(trained, cfg.grad_clip)
            opt.step()
            sched.step()
            ema.update()
            if step % cfg.log_every == 0 or step == cfg.steps - 1:
                row = {
                    "step": step,
                    "loss": loss.item(),
                    "lr": sched.get_last_lr()[0],
                    "time": time.perf_counter() - start,
                }
                history.append(row)
                bar.set_postfix(loss=f"{row['loss']:.3f}")
                if writer:
                    writer.add_scalar("train/loss", row["loss"], step)
                    writer.add_scalar("train/lr", row["lr"], step)
    finally:
        torch.use_deterministic_algorithms(was_deterministic)
    if writer:
        writer.close()
    return ema.model.eval(), history
