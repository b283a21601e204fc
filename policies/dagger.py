"""DAgger: train, roll the policy out, label the states it visits with the expert's action, aggregate, repeat.

Behaviour cloning learns the expert's actions in the expert's states; the policy then drifts into
states the demonstrations never show and does not know the way back. DAgger (Ross et al., 2011)
rolls the current policy out (with probability ``beta`` the expert's action is executed instead,
the usual mixture, decaying by round), asks the expert what it would have done in every state the
rollout visited (the Tabletop experts are functions of the state, so they can answer anywhere),
adds those labelled rollouts to the demonstrations and trains again.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from rss_gym.demos.dataset import DemoDataset
from rss_gym.demos.hdf5 import env_args, read_demos
from rss_gym.demos.relabel import DAGGER_INIT_OFFSET, Rollout, relabelled_rollouts, write_relabelled
from rss_gym.language.teachers import Teacher
from rss_gym.policies.base import LanguagePolicy
from rss_gym.policies.checkpoint import build_policy
from rss_gym.policies.training import TrainConfig, train_bc

MODES = ("finetune", "retrain")


@dataclass
class DaggerConfig:
    rounds: int = 2  # rollout-label-train rounds after the policy trained on the demonstrations
    episodes_per_task: int = 10  # policy rollouts per task and round
    # Probability of executing the expert's action instead of the policy's, round 1. With small
    # Gaussian policies pure policy rollouts (0) spent most of their states stuck where a failing
    # episode stalls, and training on them made policies worse, while with half the steps the
    # expert's DAgger did no harm (docs/research/training_levers.md, "Why DAgger made policies worse"). With
    # the tokens head at the full recipe the order reversed: 0 lifted Object by 10 points, 0.5
    # lowered it (the same note). The default stays 0.5 (each beta did better on one head);
    # the full preset sets 0.
    beta: float = 0.5
    beta_decay: float = 0.5  # beta of round i (from 0): beta * beta_decay ** i
    mode: str = "retrain"  # retrain: a fresh policy each round; finetune: go on training the policy
    steps: int | None = None  # optimizer steps per round (finetune: added; retrain: the fresh
    #   policy's); None: the training recipe's own steps
    num_envs: int = 10  # rollouts in lockstep (one policy call per step for all of them)

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"unknown DAgger mode {self.mode!r}; valid: {list(MODES)}")
        for name in ("rounds", "episodes_per_task", "steps", "num_envs"):
            if getattr(self, name) is not None and getattr(self, name) < 1:
                raise ValueError(f"DaggerConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 <= self.beta <= 1.0 or not 0.0 <= self.beta_decay <= 1.0:
            raise ValueError(f"beta and beta_decay must be in [0, 1], got {self.beta} and {self.beta_decay}")


def dagger(
    policy: LanguagePolicy,
    demos: Sequence[str | Path],
    out: str | Path,
    config: DaggerConfig | None = None,
    train: TrainConfig | None = None,
    teacher: Teacher | None = None,
    progress: bool = True,
    log=print,
    device: str = "cpu",
) -> tuple[LanguagePolicy, list[dict], list[Path]]:
    """Run DAgger from ``policy`` (already trained on ``demos``, demonstration files of Tabletop
    suites) for ``config.rounds`` rounds; every task present in the demonstrations is rolled out.

    Each round's labelled rollouts are written to ``out/<suite>_round<i>.hdf5`` (robomimic layout,
    ``relabelled`` set; an existing file of this function's is reused, so an interrupted run goes on
    where it stopped). ``train`` is the training recipe (MCSI included, with ``teacher``); its
    ``steps`` are replaced by ``config.steps`` when that is set. Returns the final policy, one
    history row per round (the policy's rollout success before that round's training, overall and
    per suite, the samples added) and the files written. Each round trains on ``device`` (as
    :func:`train_bc`); the rollouts run the policy where it is.
    """
    cfg = config or DaggerConfig()
    train = train or TrainConfig()
    steps = cfg.steps or train.steps
    train = replace(train, steps=steps, warmup=min(train.warmup, steps // 10))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    demos = [Path(d) for d in demos]
    tasks: dict[str, list[int]] = {}
    for path in demos:
        recorded = env_args(path)
        suite = recorded.get("suite")
        if suite is None:
            raise ValueError(f"{path}: DAgger needs demonstrations of a Tabletop suite (its expert labels any state)")
        found = {d.task_index for d in read_demos(path, obs_keys=())}
        tasks[suite] = sorted(set(tasks.get(suite, [])) | found)
    obs_mode, image_size = recorded.get("obs_mode", "state"), recorded.get("image_size", 128)
    horizon = policy.config.horizon
    written: list[Path] = []
    history: list[dict] = []
    for r in range(cfg.rounds):
        beta = cfg.beta * cfg.beta_decay**r
        start = time.perf_counter()
        paths = {s: out / f"{s}_round{r}.hdf5" for s in tasks}
        plan = {"round": r, "beta": beta, "episodes_per_task": cfg.episodes_per_task, "seed": train.seed}
        success, samples = {}, 0
        for path in paths.values():  # a file there is reused or replaced only if it is this plan's
            if path.exists() and env_args(path).get("dagger") != plan:
                raise ValueError(
                    f"{path} holds DAgger rollouts of another plan ({env_args(path).get('dagger')}, not {plan})"
                )
        if all(p.exists() for p in paths.values()):  # this round's rollouts, from an interrupted run
            for s, path in paths.items():
                mine = read_demos(path, obs_keys=())
                success[s] = float(np.mean([d.success for d in mine]))
                samples += sum(len(d.actions) for d in mine)
        else:
            jobs = [
                Rollout(s, t, DAGGER_INIT_OFFSET + r * cfg.episodes_per_task + k, beta, seed=train.seed)
                for s, ts in tasks.items()
                for t in ts
                for k in range(cfg.episodes_per_task)
            ]
            policy.eval()
            runs = relabelled_rollouts(
                policy.act, jobs, cfg.num_envs, obs_mode, image_size, attrs={"round": r}, progress=progress
            )
            for s, path in paths.items():
                mine = [run for run in runs if run.job.suite == s]
                success[s] = float(np.mean([run.success for run in mine]))
                samples += sum(run.length for run in mine)
                write_relabelled(path, mine, s, plan, obs_mode, image_size)
        written += paths.values()
        pooled = float(np.mean(list(success.values())))
        log(
            f"DAgger round {r + 1}/{cfg.rounds}: rollout success {pooled:.1%} (beta {beta:g}), {samples} states labelled"
        )
        data = DemoDataset([*demos, *written], obs_keys=policy.obs_keys, action_horizon=horizon)
        learner = build_policy(policy.config)
        if cfg.mode == "finetune":  # a trainable copy of the current weights (the EMA model train_bc returns is frozen)
            learner.load_state_dict(policy.state_dict())
        round_train = replace(train, seed=train.seed + r + 1)
        policy, losses = train_bc(learner, data, round_train, teacher=teacher, progress=progress, device=device)
        history.append(
            {
                "round": r + 1,
                "beta": beta,
                "rollout_success": pooled,
                "rollout_success_by_suite": success,
                "states_added": samples,
                "samples_total": len(data),
                "final_loss": losses[-1]["loss"],
                "seconds": time.perf_counter() - start,
            }
        )
    return policy, history, written
