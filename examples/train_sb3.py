"""PPO or SAC on rss_gym/FetchReachLang-v0 (reach the region the instruction names), then
evaluation with and without ResidualSteering. CleanRL-style: the arguments are the dataclass.

    python examples/train_sb3.py --algo ppo --timesteps 50000
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import asdict, dataclass, fields

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
from stable_baselines3 import PPO, SAC  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402

import rss_gym  # noqa: E402, F401
from rss_gym.wrappers import ResidualSteering  # noqa: E402
from rss_gym.wrappers.sb3 import InstructionEncoding, LanguageFeaturesExtractor  # noqa: E402


@dataclass
class Args:
    algo: str = "ppo"  # ppo | sac
    env_id: str = "rss_gym/FetchReachLang-v0"
    timesteps: int = 50000
    reward_type: str = "dense"  # the Fetch envs' own choice: sparse or dense
    encoding: str = "tokens"  # tokens | minilm
    null_prob: float = 0.1  # condition dropout, so that steering has a null the policy knows
    n_envs: int = 4
    n_steps: int = 2048  # PPO: steps per env between updates (stable-baselines3's default)
    gamma: float = 1.5
    eval_episodes: int = 50
    seed: int = 0
    out: str = "runs/sb3"
    overwrite: bool = False  # replace an earlier model file in --out


def make_env(args: Args, seed_offset: int = 0, null_prob: float | None = None):
    return InstructionEncoding(
        gym.make(args.env_id, reward_type=args.reward_type),
        args.encoding,
        null_prob=args.null_prob if null_prob is None else null_prob,
        seed=args.seed + seed_offset,
    )


def success_rate(model, args: Args) -> float:
    env = make_env(args, 10_000, null_prob=0.0)
    wins = 0
    for i in range(args.eval_episodes):
        obs, _ = env.reset(seed=10_000 + i)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        wins += bool(info["is_success"])
    return wins / args.eval_episodes


def model_path(args: Args) -> str:
    return os.path.join(args.out, f"{args.algo}_fetch_reach_lang.zip")


def log_path(args: Args) -> str:
    return os.path.join(args.out, f"{args.algo}_logs")


def main(args: Args) -> dict:
    if os.path.exists(model_path(args)) and not args.overwrite:  # refused before any training
        raise SystemExit(f"{model_path(args)} exists; pass --overwrite true to replace it, or choose another --out")
    venv = make_vec_env(lambda: make_env(args), n_envs=args.n_envs, seed=args.seed)
    algo = {"ppo": PPO, "sac": SAC}[args.algo]
    kwargs = {
        "policy_kwargs": {"features_extractor_class": LanguageFeaturesExtractor},
        "seed": args.seed,
        "device": "cpu",
    }
    if args.algo == "ppo":
        kwargs.update(n_steps=args.n_steps, batch_size=min(64, args.n_steps * args.n_envs))
    model = algo("MultiInputPolicy", venv, verbose=0, **kwargs)
    # stable-baselines3's training log (progress.csv) in --out: its default makes a folder per run
    # in the system's temp directory and leaves it there
    model.set_logger(configure(log_path(args), ["csv"]))
    model.learn(args.timesteps, progress_bar=False)
    model.save(model_path(args))
    result = {"plain": success_rate(model, args)}
    steered = ResidualSteering(model, gamma=args.gamma)  # steers predict(); the model itself stays plain
    result[f"steered_gamma{args.gamma}"] = success_rate(steered, args)
    summary = {"args": asdict(args), "success": result}
    print(json.dumps(summary))
    return summary


def _flag(text: str) -> bool:
    if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
        raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")
    return text.lower() in ("true", "1", "yes")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for f in fields(Args):
        kind = _flag if isinstance(f.default, bool) else type(f.default)
        parser.add_argument("--" + f.name.replace("_", "-"), type=kind, default=f.default)
    main(Args(**vars(parser.parse_args())))
