"""Behaviour cloning (optionally with MCSI) on Tabletop demonstrations, then evaluation with and
without ResidualSteering. A single readable file, CleanRL-style: the arguments are the dataclass.

    python examples/train_bc.py --suite all                         # the quick preset's base policy
    python examples/train_bc.py --suite goal --head flow --mcsi-k 4 --batch-size 256
    python examples/train_bc.py --suite goal --obs-mode pixels --image-size 64   # through the CNN
    python examples/train_bc.py --suite goal --vla true --image-size 64   # what a VLA sees, no object coordinates
    python examples/train_bc.py --suite all --dagger-rounds 2 --dagger-episodes 10  # then DAgger

``--suite`` is a suite, a comma-separated list or ``all``: one policy is trained on the
demonstrations of all of them (the Tabletop suites share one state layout) and evaluated on
each. It collects the demonstrations if the files are missing, trains, saves the checkpoint
(safetensors + JSON) and TensorBoard logs under runs/, and prints success rates per suite.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

import rss_gym  # noqa: E402
from rss_gym.demos import DemoDataset, cached_demos, collect_demos, env_args  # noqa: E402
from rss_gym.envs.tabletop.env import state_slots  # noqa: E402
from rss_gym.evaluation import evaluate  # noqa: E402
from rss_gym.policies import PolicyConfig, TrainConfig, build_policy, save_policy, train_bc  # noqa: E402
from rss_gym.policies.dagger import DaggerConfig, dagger  # noqa: E402

OBS_MODES = ("state", "pixels", "state+pixels")


@dataclass
class Args:
    suite: str = "goal"  # a suite, a comma-separated list, or "all"
    head: str = "tokens"  # tokens (the benchmark's: clearly better on Long than the Gaussian) | gaussian | flow
    text_encoder: str = "minilm"  # minilm (frozen) | hashing (trainable)
    null_instruction: str = "token"  # token (learned null, not any text) | empty ("" is the null)
    pointer: bool = True  # attention from the instruction over the state's objects (state obs only)
    demos: str = ""  # a file (collected there if missing); default: the benchmark's cache runs/demos/
    # comma-separated HDF5 files trained on beside the demonstrations, e.g. relabelled rollouts
    # from `rss-gym collect --policy` or an earlier run's dagger/<suite>_round<i>.hdf5
    extra_demos: str = ""
    episodes_per_task: int = 100
    noise: float = 0.1  # the expert's action noise while collecting
    obs_mode: str = "state"  # state | pixels | state+pixels (the policy reads what the demos hold)
    image_size: int = 64  # pixels: square camera images of this size
    # a VLA's observation: the agentview and wrist cameras and the robot's own state (no object or
    # zone coordinates: object_states=False), i.e. --obs-mode state+pixels with both cameras
    vla: bool = False
    steps: int = 7000  # the quick preset's recipe: 7,000 steps of 1,024 at lr 3e-3
    batch_size: int = 1024
    lr: float = 3e-3
    mcsi_k: int = 0  # K > 1: MCSI over the instruction and K - 1 paraphrases per sample
    cond_dropout: float = 0.1
    horizon: int = 0  # 0: 8 for the flow head, 1 otherwise
    gamma: float = 1.5  # steering coefficient for the steered evaluation
    eval_episodes: int = 5  # per task
    perturbation: str = "origin"
    # DAgger after BC: rounds of rolling the policy out, labelling its states with the expert's
    # action and training on demos + labelled rollouts (0: none); see rss_gym.policies.dagger.
    dagger_rounds: int = 0
    dagger_episodes: int = 10  # rollouts per task and round
    dagger_steps: int = 0  # training steps per round (0: --steps)
    dagger_mode: str = "retrain"  # retrain | finetune
    dagger_beta: float = 0.5  # probability of executing the expert's action in round 1 (halved each round)
    seed: int = 0
    threads: int = 0  # torch threads (0: one per core)
    device: str = "cpu"  # where to train and evaluate: cpu, cuda, cuda:N or auto (CUDA when torch sees one)
    out: str = ""  # default: runs/bc/<suite>_<head>[_mcsi<k>]
    overwrite: bool = False  # replace an earlier checkpoint and results in --out


def _flag(text: str) -> bool:
    if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
        raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")
    return text.lower() in ("true", "1", "yes")


def parse() -> Args:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for f in fields(Args):
        kind = _flag if isinstance(f.default, bool) else type(f.default)
        parser.add_argument("--" + f.name.replace("_", "-"), type=kind, default=f.default)
    return Args(**vars(parser.parse_args()))


def suites_of(text: str) -> list[str]:
    names = rss_gym.suites() if text == "all" else [n.strip() for n in text.split(",") if n.strip()]
    return [rss_gym.suite(n).name for n in names]  # an unknown name raises, naming the valid ones


OUTPUTS = ("config.json", "model.safetensors", "results.json")  # what a run writes into --out (and tensorboard/)


def out_dir(args: Args, suites: list[str]) -> Path:
    name = "all" if args.suite == "all" else "+".join(suites)
    return Path(args.out or f"runs/bc/{name}_{args.head}" + (f"_mcsi{args.mcsi_k}" if args.mcsi_k else ""))


def success(args: Args, policy, suites: list[str], gamma: float = 1.0) -> dict[str, float]:
    """Success of ``policy`` steered at ``gamma`` (1: not steered) per suite, on the observation it
    declares (its cameras, its image size, the env kwargs of its state)."""
    rates = {}
    for suite in suites:
        episodes = evaluate(
            policy, suite, episodes_per_task=args.eval_episodes, perturbation=args.perturbation, seed=args.seed,
            num_envs=10, gamma=gamma, device=args.device,
        )  # fmt: skip
        rates[suite] = float(np.mean([e.success for e in episodes]))
    return rates


def main(args: Args) -> dict:
    suites = suites_of(args.suite)
    out = out_dir(args, suites)
    earlier = [out / n for n in OUTPUTS if (out / n).exists()]
    if earlier and not args.overwrite:  # refused before any collection or training
        raise SystemExit(f"{earlier[0]} exists; pass --overwrite true to replace it, or choose another --out")
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads or max(1, os.cpu_count() or 1))
    if args.obs_mode not in OBS_MODES:
        raise SystemExit(f"unknown --obs-mode {args.obs_mode!r}; valid: {list(OBS_MODES)}")
    if args.vla:
        if args.obs_mode not in ("state", "state+pixels"):
            raise SystemExit(f"--vla true reads state+pixels; drop --obs-mode {args.obs_mode!r}")
        args.obs_mode = "state+pixels"
        if args.dagger_rounds:
            raise SystemExit(
                "--vla true with --dagger-rounds: DAgger's rollouts make envs with one camera and the full state"
            )
    pixels = "pixels" in args.obs_mode
    made = {"object_states": False} if args.vla else {}  # the env's kwargs for the state the policy reads
    if args.demos and len(suites) > 1:
        raise SystemExit("--demos names one file: give it with a single --suite")
    paths = []
    for suite in suites:
        if args.demos:  # the user's file: collected there first if it does not exist
            demos = Path(args.demos)
            if not demos.exists():
                collect_demos(
                    suite, demos, args.episodes_per_task, noise=args.noise, seed=args.seed, obs_mode=args.obs_mode,
                    image_size=args.image_size, wrist_camera=args.vla, env_kwargs=made,
                )  # fmt: skip
        else:  # the cache the benchmark uses too: reused only if collected with these arguments
            try:
                demos = cached_demos(
                    suite, "runs/demos", args.episodes_per_task, noise=args.noise, seed=args.seed,
                    obs_mode=args.obs_mode, image_size=args.image_size, wrist_camera=args.vla, env_kwargs=made,
                )  # fmt: skip
            except ValueError as e:
                raise SystemExit(str(e)) from None
        recorded = env_args(demos)
        if recorded["suite"] != suite:
            raise SystemExit(f"{demos} holds demonstrations of {recorded['suite']!r}, not of {suite!r}")
        if recorded.get("obs_mode", "state") != args.obs_mode or (pixels and recorded["image_size"] != args.image_size):
            raise SystemExit(
                f"{demos} holds obs_mode={recorded.get('obs_mode')!r}, image_size={recorded.get('image_size')}; "
                f"asked for {args.obs_mode!r}, {args.image_size}: pass matching --obs-mode / --image-size or another --demos"
            )
        paths.append(demos)
    import h5py

    with h5py.File(paths[0]) as f:
        state_dim = f["data/demo_0/obs/state"].shape[1] if "state" in args.obs_mode else None
    horizon = args.horizon or (8 if args.head == "flow" else 1)
    config = PolicyConfig(
        head=args.head,
        state_dim=state_dim,
        image_size=(args.image_size, args.image_size) if pixels else None,
        cameras=["image", "wrist_image"] if args.vla else None,
        env_kwargs=made,
        horizon=horizon,
        text_encoder=args.text_encoder,
        null_instruction=args.null_instruction,
        slots=state_slots() if args.pointer and state_dim is not None and not args.vla else None,
    )
    policy = build_policy(config)
    cfg = TrainConfig(
        steps=args.steps,
        batch_size=args.batch_size,
        lr=args.lr,
        mcsi_k=args.mcsi_k,
        cond_dropout=args.cond_dropout,
        seed=args.seed,
        log_dir=str(out / "tensorboard"),
    )
    start = time.perf_counter()
    extra = [Path(p.strip()) for p in args.extra_demos.split(",") if p.strip()]
    missing = [p for p in extra if not p.is_file()]
    if missing:
        raise SystemExit(f"--extra-demos: no file {missing[0]}")
    data = DemoDataset([*paths, *extra], obs_keys=policy.obs_keys, action_horizon=horizon)
    policy, history = train_bc(policy, data, cfg, device=args.device)
    dagger_history, before_dagger = [], {}
    if args.dagger_rounds:
        # the BC policy on the evaluation's own episodes: what DAgger's rounds are measured against
        before_dagger = {f"{s}/base": rate for s, rate in success(args, policy, suites).items()}
        dcfg = DaggerConfig(
            rounds=args.dagger_rounds,
            episodes_per_task=args.dagger_episodes,
            steps=args.dagger_steps or None,
            mode=args.dagger_mode,
            beta=args.dagger_beta,
        )
        policy, dagger_history, _ = dagger(policy, paths, out / "dagger", dcfg, cfg)
    train_seconds = time.perf_counter() - start
    meta = {
        "train": asdict(cfg),
        "demos": [str(p) for p in [*paths, *extra]],
        "history": history,
        "dagger": dagger_history,
    }
    save_policy(policy, out, meta)
    results = {
        f"{suite}/{name}": rate
        for name, gamma in (("base", 1.0), (f"steered_gamma{args.gamma}", args.gamma))
        for suite, rate in success(args, policy, suites, gamma).items()
    }
    summary = {
        "args": asdict(args),
        "train_seconds": train_seconds,
        "final_loss": history[-1]["loss"],
        "dagger": dagger_history,
        "success_before_dagger": before_dagger,
        "success": results,
    }
    (out / "results.json").write_text(json.dumps(summary, indent=2))
    if before_dagger:
        print("before DAgger:", json.dumps(before_dagger))
    print(json.dumps(summary["success"]), f"(checkpoint and results in {out})")
    return summary


if __name__ == "__main__":
    main(parse())
