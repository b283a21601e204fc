"""Training speed: ``train_bc`` against a bare MLP loop on the same demonstrations and batch size.

    python benchmarks/speed/training.py [--steps 500] [--rounds 3] [--text-encoders minilm,hashing]

The bare loop is the least a BC step can cost here: a plain 3x256 MLP on the state and a one-hot
of the task, squared error, Adam, the batch gathered from tensors. ``train_bc`` adds the text
encoder, FiLM, the Gaussian head's scale, condition dropout, EMA, gradient clipping and the
schedule. The minimal loop over the same model (the same policy, batch, precision and data; its
loss, backward and AdamW, nothing else) isolates what ``train_bc`` itself adds: its rows give
their speed as a share of that loop's (1.00x: no overhead). With ``--mcsi-k`` it also times an MCSI step as the quick preset takes it (one of the K
points of each sample's neighbourhood drawn per step, ``--mcsi-draws 1``, on the same batch).
``--precisions fp32,bf16`` times each precision side by side (``TrainConfig.precision``), and
``--pointer`` the benchmark's policy with the pointer, e.g. at its batch of 1024:

    python benchmarks/speed/training.py --batch 1024 --pointer --precisions fp32,bf16 --mcsi-k 0

Rounds are interleaved and the table reports medians of steps/s and of the per-round ratio.
Demonstrations of the Goal suite are collected into ``runs/demos/`` if missing.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from rss_gym.demos import DemoDataset, collect_demos  # noqa: E402
from rss_gym.envs.tabletop.env import state_slots  # noqa: E402
from rss_gym.policies import PolicyConfig, TrainConfig, build_policy, train_bc  # noqa: E402


def bare_loop(data: DemoDataset, steps: int, batch: int) -> float:
    """Seconds for ``steps`` steps of the bare loop."""
    x = torch.as_tensor(np.concatenate([d.obs["state"] for d in data.demos])).float()
    y = torch.as_tensor(np.concatenate([d.actions for d in data.demos]))
    tasks = sorted({d.task_id for d in data.demos})
    t = torch.as_tensor(np.concatenate([[tasks.index(d.task_id)] * len(d.actions) for d in data.demos]))
    onehot = torch.nn.functional.one_hot(t, len(tasks)).float()
    inputs = torch.cat([(x - x.mean(0)) / x.std(0).clamp(min=1e-3), onehot], dim=1)
    net = torch.nn.Sequential(
        torch.nn.Linear(inputs.shape[1], 256),
        torch.nn.ReLU(),
        torch.nn.Linear(256, 256),
        torch.nn.ReLU(),
        torch.nn.Linear(256, 256),
        torch.nn.ReLU(),
        torch.nn.Linear(256, y.shape[1]),
    )
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        b = torch.randint(len(inputs), (batch,), generator=gen)
        loss = ((net(inputs[b]) - y[b]) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return time.perf_counter() - start


def same_model_loop(
    data: DemoDataset,
    steps: int,
    batch: int,
    text_encoder: str,
    precision: str = TrainConfig.precision,
    pointer: bool = False,
) -> float:
    """Seconds for ``steps`` steps of the least a loop over ``train_bc``'s own model can do: the same
    policy, batch, precision and data, its loss, backward and AdamW, nothing else (no condition
    dropout, EMA, clipping or schedule)."""
    from rss_gym.policies.training import uses_bf16

    state_dim = data.demos[0].obs["state"].shape[1]
    slots = state_slots() if pointer else None
    policy = build_policy(PolicyConfig(head="gaussian", state_dim=state_dim, text_encoder=text_encoder, slots=slots))
    policy.text(sorted({d.instruction for d in data.demos}))
    states = torch.as_tensor(np.concatenate([d.obs["state"] for d in data.demos])).float()
    actions = torch.as_tensor(np.concatenate([d.actions for d in data.demos]))[:, None]
    texts = [d.instruction for d in data.demos for _ in range(len(d.actions))]
    policy.state_encoder.fit(states)
    policy.fit_text(texts)
    policy.train()
    opt = torch.optim.AdamW([p for p in policy.parameters() if p.requires_grad], lr=1e-3, fused=True)
    bf16 = uses_bf16(precision)
    gen = torch.Generator().manual_seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        b = torch.randint(len(states), (batch,), generator=gen)
        obs = {"state": states[b], "instruction": [texts[i] for i in b.tolist()]}
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = policy.loss(obs, actions[b]).float().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return time.perf_counter() - start


def library(
    data: DemoDataset,
    steps: int,
    batch: int,
    text_encoder: str,
    mcsi_k: int = 0,
    draws: int = 0,
    precision: str = TrainConfig.precision,
    pointer: bool = False,
) -> float:
    """Seconds for ``steps`` steps of ``train_bc`` (its setup included: a few tens of ms)."""
    state_dim = data.demos[0].obs["state"].shape[1]
    slots = state_slots() if pointer else None
    policy = build_policy(PolicyConfig(head="gaussian", state_dim=state_dim, text_encoder=text_encoder, slots=slots))
    policy.text(sorted({d.instruction for d in data.demos}))  # a frozen encoder's cache, as in any real run
    start = time.perf_counter()
    config = TrainConfig(steps=steps, batch_size=batch, mcsi_k=mcsi_k, mcsi_draws=draws, warmup=10, precision=precision)
    train_bc(policy, data, config, progress=False)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--text-encoders", default="minilm,hashing")
    parser.add_argument("--mcsi-k", type=int, default=4)
    parser.add_argument("--mcsi-draws", type=int, default=1)
    parser.add_argument("--demos", default="runs/demos/goal_20demos_noise0.1_seed0_expert2.hdf5")
    parser.add_argument(
        "--precisions",
        default=TrainConfig.precision,
        help="TrainConfig.precision values, e.g. fp32,bf16 (default: train_bc's)",
    )
    parser.add_argument("--pointer", action="store_true", help="the policy with the pointer (as the benchmark's)")
    args = parser.parse_args()
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    if not Path(args.demos).exists():
        collect_demos("goal", args.demos, 20, noise=0.1, seed=0, progress=False)
    data = DemoDataset(args.demos)
    runs = {"bare MLP loop (state + task one-hot)": lambda: bare_loop(data, args.steps, args.batch)}
    minimal: dict[str, str] = {}  # train_bc's row -> the minimal loop over the same model
    precisions = args.precisions.split(",")
    for enc in args.text_encoders.split(","):
        for prec in precisions:
            tag = f", {prec}" if len(precisions) > 1 else ""
            common = {"precision": prec, "pointer": args.pointer}
            minimal[f"train_bc, {enc}{tag}"] = f"minimal loop, same model, {enc}{tag}"
            runs[minimal[f"train_bc, {enc}{tag}"]] = lambda e=enc, c=common: same_model_loop(
                data, args.steps, args.batch, e, **c
            )
            runs[f"train_bc, {enc}{tag}"] = lambda e=enc, c=common: library(data, args.steps, args.batch, e, **c)
            if args.mcsi_k:
                runs[f"train_bc, {enc}{tag}, MCSI K={args.mcsi_k}, {args.mcsi_draws} drawn"] = lambda e=enc, c=common: (
                    library(data, args.steps, args.batch, e, args.mcsi_k, args.mcsi_draws, **c)
                )
    seconds: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(args.rounds):
        for name, fn in runs.items():
            seconds[name].append(fn())
    bare = seconds[next(iter(runs))]
    pointer = ", pointer" if args.pointer else ""
    print(f"{len(data)} samples, batch {args.batch}{pointer}, {args.steps} steps, {torch.get_num_threads()} threads")
    print("| loop | steps/s | time per step vs bare | speed vs the minimal loop over the same model |")
    print("|---|---:|---:|---:|")
    for name, secs in seconds.items():
        ratio = statistics.median(s / b for s, b in zip(secs, bare, strict=True))
        row = f"| {name} | {args.steps / statistics.median(secs):.0f} | {ratio:.2f}x |"
        if name in minimal:  # the same rounds side by side: the minimal loop's time over train_bc's
            same = statistics.median(m / s for m, s in zip(seconds[minimal[name]], secs, strict=True))
            row += f" {same:.2f}x |"
        else:
            row += " |"
        print(row)


if __name__ == "__main__":
    main()
