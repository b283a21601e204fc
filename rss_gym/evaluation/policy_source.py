"""Policies to evaluate, named by a source string, as batched act functions with optional steering.

- ``ckpt:DIR`` (or just ``DIR``): a policy saved by ``rss_gym.policies.save_policy``;
- ``sb3:FILE.zip``: a stable-baselines3 model trained on ``InstructionEncoding`` observations
  (the algorithm is read from the file; steering through ``ResidualSteering(model)``);
- ``module:attr``: an ``nn.Module`` (or any callable) taking ``{"state": tensor, "instruction":
  [str]}`` and returning (B, action_dim) actions or a torch distribution, or a function of no
  arguments that returns one. It is steered with ``ResidualSteering`` as is.
"""

from __future__ import annotations

import importlib
import inspect
import json
import os
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
import torch

from rss_gym.evaluation.rollouts import ActFn
from rss_gym.policies import load_policy
from rss_gym.policies.base import as_batch
from rss_gym.wrappers import ResidualSteering
from rss_gym.wrappers.sb3 import InstructionEncoder

SB3_ALGOS = ("a2c", "ddpg", "dqn", "ppo", "sac", "td3")


def load_actor(source: str) -> Actor:
    """The policy that ``source`` names (see the module docstring), ready to act."""
    if source.startswith("sb3:"):
        return SB3Actor(source[4:])
    path = source[5:] if source.startswith("ckpt:") else source
    if Path(path).is_dir():
        if not (Path(path) / "config.json").exists():
            raise ValueError(f"{path} is no rss-gym checkpoint (no config.json)")
        return Actor(load_policy(path))
    if source.startswith("ckpt:"):
        raise FileNotFoundError(f"no checkpoint directory {path}")
    module, sep, attr = source.partition(":")
    if not sep or not attr:
        raise ValueError(
            f"unknown policy source {source!r}; give a checkpoint directory, sb3:FILE.zip or module:function"
        )
    _import_from_current_folder()
    try:
        obj = getattr(importlib.import_module(module), attr)
    except ImportError as e:
        raise ValueError(
            f"cannot import {module!r} for the policy {source!r}: {e} (looked in the current folder "
            f"{os.getcwd()} and on sys.path; put the module there or on PYTHONPATH)"
        ) from None
    except AttributeError:
        raise ValueError(f"module {module!r} has no {attr!r} (the policy {source!r})") from None
    if not isinstance(obj, torch.nn.Module) and callable(obj) and _takes_no_arguments(obj):
        obj = obj()  # a factory
    if not callable(obj):
        raise TypeError(f"{source} is a {type(obj).__name__}, not a policy")
    return Actor(obj)


def recorded_training(source: str) -> str:
    """The training (``labels.TRAININGS``) a checkpoint records: ``"mcsi"`` when it was trained
    with MCSI (``train.mcsi_k`` > 0 in its ``config.json``), else ``"base"``; ``"base"`` for
    sources that record none (stable-baselines3 files, ``module:function``)."""
    path = Path(source.removeprefix("ckpt:")) / "config.json"
    if source.startswith("sb3:") or not path.is_file():
        return "base"
    train = json.loads(path.read_text()).get("train") or {}
    return "mcsi" if (train.get("mcsi_k") or 0) > 0 else "base"


def _import_from_current_folder() -> None:
    """Let ``module:function`` name a module of the current folder, as ``python -m`` does (a
    console script such as ``rss-gym`` puts only its own folder on ``sys.path``)."""
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)


def _takes_no_arguments(fn: Callable) -> bool:
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return False
    return all(p.default is not p.empty or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in params)


class Actor:
    """A torch policy as batched act functions (numpy actions in [-1, 1]), optionally steered."""

    def __init__(self, policy: Callable):
        self.policy = policy
        self._null_reads: dict[str, bool] = {}
        if isinstance(policy, torch.nn.Module):
            policy.eval()

    @property
    def observation(self) -> tuple[str, int | tuple[int, int]]:
        """The env's ``(obs_mode, image_size)`` for this policy: an rss-gym policy says what it
        reads (state, camera images or both); any other policy gets state vectors."""
        keys = getattr(self.policy, "obs_keys", ("state",))
        mode = "+".join(name for key, name in (("state", "state"), ("image", "pixels")) if key in keys)
        size = getattr(getattr(self.policy, "config", None), "image_size", None)
        return mode or "state", tuple(size) if size else 128

    def act_fn(self, gamma: float = 1.0, flow_steps: int | None = None, guard: float | None = None) -> ActFn:
        """Batched observations -> the (N, action_dim) actions to execute now (steered at ``gamma``,
        by guarded RAS with ``guard`` = tau if given)."""
        return self._fn(gamma, flow_steps, guard, lockstep=False)

    def lockstep_fn(self, gamma: float = 1.0, flow_steps: int | None = None, guard: float | None = None) -> ActFn:
        """What the lockstep runner takes: batched observations -> (actions, measures). The actions
        are an rss-gym policy's chunks of ``config.execute`` actions (any other policy's single
        actions); the measures say per episode of the batch whether its instruction reads as the
        policy's null (``null_input``) and, when steered, the instruction's share of the output
        (``instruction_share``, see ``ResidualSteering.share``)."""
        return self._fn(gamma, flow_steps, guard, lockstep=True)

    def _fn(self, gamma: float, flow_steps: int | None, guard: float | None, lockstep: bool) -> ActFn:
        p = self.policy
        call: dict[str, Any] = {}
        if flow_steps is not None:  # passed with each call: the policy itself is left as it is
            if not callable(getattr(p, "sample", None)):
                raise ValueError(f"flow_steps={flow_steps} needs a flow policy (with sample()); got {type(p).__name__}")
            call["steps"] = int(flow_steps)
        model = ResidualSteering(p, gamma=gamma, guard=guard) if gamma != 1.0 else p

        def answer(batch: dict[str, Any], actions: np.ndarray) -> Any:
            if not lockstep:
                return actions
            measures: dict[str, Any] = {"null_input": [float(self.reads_as_null(t)) for t in batch["instruction"]]}
            share = getattr(model, "share", None) if model is not p else None
            if share is not None:
                measures["instruction_share"] = share.cpu().numpy()
            return actions, measures

        if hasattr(p, "act") and hasattr(p, "obs_keys"):  # an rss-gym LanguagePolicy
            return lambda batch: answer(batch, p.act(batch, model=model, chunk=lockstep, **call))

        @torch.no_grad()
        def act(batch: dict[str, Any]) -> Any:
            out = model(as_batch(batch, [k for k in batch if k != "instruction"])[0], **call)
            if isinstance(out, torch.distributions.Distribution):
                out = out.mean
            return answer(batch, torch.as_tensor(out).clamp(-1.0, 1.0).cpu().numpy())

        return act

    def reads_as_null(self, instruction: str) -> bool:
        """Whether ``instruction`` reaches the policy as its null does (``LanguagePolicy.reads_as_null``;
        for another policy: it is the null string, by default ``""``); cached per text."""
        if instruction not in self._null_reads:
            reads = getattr(self.policy, "reads_as_null", None)
            self._null_reads[instruction] = (
                reads(instruction) if callable(reads) else instruction == getattr(self.policy, "null_instruction", "")
            )
        return self._null_reads[instruction]


class SB3Actor(Actor):
    """A stable-baselines3 model: instructions encoded as its observation space says."""

    def __init__(self, path: str):
        if not Path(path).is_file() and Path(path + ".zip").is_file():
            path += ".zip"  # as stable-baselines3's load
        if not Path(path).is_file():
            raise FileNotFoundError(f"no stable-baselines3 model file {path}")
        if not zipfile.is_zipfile(path):
            raise ValueError(f"{path} is no stable-baselines3 model (not a zip archive)")
        with zipfile.ZipFile(path) as z:
            if "data" not in z.namelist():
                raise ValueError(f"{path} is no stable-baselines3 model (its archive has no 'data' entry)")
            data = json.loads(z.read("data"))
        module = data.get("policy_class", {}).get("__module__", "")
        algo = next((a for a in SB3_ALGOS if f".{a}." in module), "ppo")  # common.policies: PPO / A2C
        self.model = getattr(stable_baselines3, algo.upper()).load(path, device="cpu")
        space = self.model.observation_space
        if "instruction" not in getattr(space, "spaces", {}):
            raise ValueError(f"{path}: the model's observations have no 'instruction' entry: {space}")
        self.encoder = InstructionEncoder.for_space(space["instruction"])
        self.keys = [k for k in space.spaces if k != "instruction"]
        self.policy = self.model
        self._null_reads = {}

    def act_fn(self, gamma: float = 1.0, flow_steps: int | None = None, guard: float | None = None) -> ActFn:
        if flow_steps is not None:
            raise ValueError("flow_steps applies to flow policies, not to stable-baselines3 models")
        # the steering leaves the model as it is: a worker's cached model stays unsteered
        steered = gamma != 1.0
        model = ResidualSteering(self.model, gamma, null=self.encoder(""), guard=guard) if steered else self.model

        def act(batch: dict[str, Any]) -> np.ndarray:
            obs = {k: np.asarray(batch[k]) for k in self.keys}
            obs["instruction"] = np.stack([self.encoder(t) for t in batch["instruction"]])
            return model.predict(obs, deterministic=True)[0]

        return act

    def lockstep_fn(self, gamma: float = 1.0, flow_steps: int | None = None, guard: float | None = None) -> ActFn:
        act = self.act_fn(gamma, flow_steps, guard)
        return lambda batch: (act(batch), {"null_input": [float(self.reads_as_null(t)) for t in batch["instruction"]]})

    def reads_as_null(self, instruction: str) -> bool:
        """Whether the model's encoding of ``instruction`` is that of its null, the empty string."""
        if instruction not in self._null_reads:
            self._null_reads[instruction] = bool(np.array_equal(self.encoder(instruction), self.encoder("")))
        return self._null_reads[instruction]
