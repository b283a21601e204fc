"""Policies to evaluate, named by a source string, as batched act functions with optional steering.

- ``ckpt:DIR`` (or just ``DIR``): a policy saved by ``rss_gym.policies.save_policy``;
- ``sb3:FILE.zip``: a stable-baselines3 model trained on ``InstructionEncoding`` observations
  (the algorithm is read from the file; steering through ``ResidualSteering(model)``);
- ``openpi://HOST:PORT``: a policy served by openpi's websocket policy server
  (:mod:`rss_gym.policies.adapters.openpi`);
- ``lerobot:DIR``: a LeRobot pretrained-policy folder (:mod:`rss_gym.policies.adapters.lerobot`);
- ``module:attr``: any policy following :mod:`rss_gym.policies.protocol` (an ``nn.Module`` or any
  callable), or a function of no arguments that returns one. It is steered with
  ``ResidualSteering`` as is.
"""

from __future__ import annotations

import inspect
import json
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
import torch
from torch.distributions import Categorical, Distribution, Independent, TransformedDistribution

from rss_gym.env_kwargs import frozen_env_kwargs
from rss_gym.evaluation.module_attr import import_attr
from rss_gym.evaluation.rollouts import ActFn
from rss_gym.policies import load_policy
from rss_gym.policies.adapters.lerobot import LeRobotPolicy
from rss_gym.policies.adapters.openpi import parse_openpi_source
from rss_gym.policies.protocol import policy_device, policy_inputs
from rss_gym.wrappers import ResidualSteering
from rss_gym.wrappers.sb3 import InstructionEncoder

SB3_ALGOS = ("a2c", "ddpg", "dqn", "ppo", "sac", "td3")


def load_actor(source: str, device: str | torch.device | None = None) -> Actor:
    """The policy that ``source`` names (see the module docstring), ready to act on ``device``
    (default: where it is, the CPU for a checkpoint)."""
    if source.startswith("sb3:"):
        return SB3Actor(source[4:], device)
    if source.startswith("openpi://"):
        return Actor(parse_openpi_source(source))
    if source.startswith("lerobot:"):
        return Actor(LeRobotPolicy(source.removeprefix("lerobot:"), device=device if device is not None else "auto"))
    path = source[5:] if source.startswith("ckpt:") else source
    if Path(path).is_dir():
        if not (Path(path) / "config.json").exists():
            raise ValueError(f"{path} is no rss-gym checkpoint (no config.json)")
        return Actor(load_policy(path), device)
    if source.startswith("ckpt:"):
        raise FileNotFoundError(f"no checkpoint directory {path}")
    if ":" not in source:
        raise ValueError(
            f"unknown policy source {source!r}; give a checkpoint directory, sb3:FILE.zip, openpi://HOST:PORT, "
            "lerobot:DIR or module:attr"
        )
    obj = import_attr(source, "policy")
    if not isinstance(obj, torch.nn.Module) and callable(obj) and _takes_no_arguments(obj):
        obj = obj()  # a factory
    if not callable(obj):
        raise TypeError(f"{source} is a {type(obj).__name__}, not a policy")
    return Actor(obj, device)


def recorded_training(source: str) -> str:
    """The training (``labels.TRAININGS``) a checkpoint records: ``"mcsi"`` when it was trained
    with MCSI (``train.mcsi_k`` > 0 in its ``config.json``), else ``"base"``; ``"base"`` for
    sources that record none (stable-baselines3 files, ``module:function``)."""
    path = Path(source.removeprefix("ckpt:")) / "config.json"
    if source.startswith("sb3:") or not path.is_file():
        return "base"
    train = json.loads(path.read_text()).get("train") or {}
    return "mcsi" if (train.get("mcsi_k") or 0) > 0 else "base"


def _takes_no_arguments(fn: Callable) -> bool:
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return False
    return all(p.default is not p.empty or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in params)


def executed(out: Any) -> Any:
    """What the env executes of a policy's answer: a mapping's ``"actions"``; a distribution's
    mean (a Categorical's most likely value, a squashed distribution's squashed base)."""
    if isinstance(out, Mapping):
        if "actions" not in out:
            raise ValueError(f"the policy answered a mapping without an 'actions' entry (it has {sorted(out)})")
        out = out["actions"]
    if isinstance(out, TransformedDistribution):
        x = executed(out.base_dist)
        for transform in out.transforms:
            x = transform(x)
        return x
    if isinstance(out, Distribution):
        base = out.base_dist if isinstance(out, Independent) else out
        return out.mode if isinstance(base, Categorical) else out.mean
    return out


def as_actions(out: Any, n: int) -> np.ndarray:
    """A policy's answer for ``n`` rows as the float32 numpy actions ((n, A) or (n, k, A)) in [-1, 1]."""
    out = executed(out)
    if isinstance(out, torch.Tensor):
        out = out.detach().cpu().numpy()
    actions = np.asarray(out, dtype=np.float32)
    if actions.ndim not in (2, 3) or actions.shape[0] != n:
        raise ValueError(
            f"the policy answered actions of shape {actions.shape} for a batch of {n}; expected (N, action_dim) "
            "or (N, k, action_dim) chunks"
        )
    return np.clip(actions, -1.0, 1.0)


class Actor:
    """A policy following the protocol (:mod:`rss_gym.policies.protocol`) as batched act functions
    (numpy actions in [-1, 1]), optionally steered. ``device`` moves an ``nn.Module`` there."""

    def __init__(self, policy: Callable, device: str | torch.device | None = None):
        self.policy = policy
        self._null_reads: dict[str, bool] = {}
        if isinstance(policy, torch.nn.Module):
            if device is not None:
                policy.to(device)
            policy.eval()
        self.device = policy_device(policy)
        self.inputs = policy_inputs(policy)

    @property
    def observation(self) -> tuple[str, int | tuple[int, int], bool, tuple]:
        """The env's ``(obs_mode, image_size, wrist_camera, env_kwargs)`` for this policy, from the
        keys it declares (``obs_keys``: state, ``image``, ``wrist_image``), its ``image_size`` and
        its ``env_kwargs`` (its own or its config's: what else the env is made with, e.g. LIBERO's
        ``object_states``), the last as sorted ``(name, value)`` pairs; a policy that declares none
        gets state vectors."""
        keys = getattr(self.policy, "obs_keys", None) or ("state",)
        mode = "+".join(name for key, name in (("state", "state"), ("image", "pixels")) if key in keys)
        config = getattr(self.policy, "config", None)
        size = getattr(self.policy, "image_size", None) or getattr(config, "image_size", None)
        size = size if isinstance(size, int) else tuple(size) if size else 128
        kwargs = getattr(self.policy, "env_kwargs", None) or getattr(config, "env_kwargs", None) or {}
        return mode or "state", size, "wrist_image" in keys, frozen_env_kwargs(kwargs)

    def act_fn(self, gamma: float = 1.0, flow_steps: int | None = None, guard: float | None = None) -> ActFn:
        """Batched observations -> the (N, action_dim) actions to execute now (steered at ``gamma``,
        by guarded RAS with ``guard`` = tau if given)."""
        return self._fn(gamma, flow_steps, guard, lockstep=False)

    def lockstep_fn(self, gamma: float = 1.0, flow_steps: int | None = None, guard: float | None = None) -> ActFn:
        """What the lockstep runner takes: batched observations -> (actions, measures). The actions
        are an rss-gym policy's chunks of ``config.execute`` actions (any other policy's actions or
        chunks as it answers them); the measures say per episode of the batch whether its
        instruction reads as the policy's null (``null_input``) and, when steered, the
        instruction's share of the output (``instruction_share``, see ``ResidualSteering.share``).
        It has the policy's ``reset(slot)``, if any, for the runner to call."""
        return self._fn(gamma, flow_steps, guard, lockstep=True)

    def batch(self, obs: Mapping[str, Any]) -> dict[str, Any]:
        """The runner's numpy batch as the policy takes it: the keys it declares (``obs_keys``; all
        by default) with ``"instruction"`` and ``"slot"``, as numpy arrays or as torch tensors on
        its device (floating ones as float32)."""
        declared = getattr(self.policy, "obs_keys", None)
        if declared is not None:
            missing = [k for k in declared if k not in obs]
            if missing:
                raise ValueError(
                    f"the policy reads {missing}, which the env's observation lacks (it has {sorted(obs)}); "
                    "choose an env (or obs mode) that gives them"
                )
        keys = [k for k in obs if k == "instruction" or k == "slot" or declared is None or k in declared]
        if self.inputs == "numpy":
            return {k: obs[k] for k in keys}
        out: dict[str, Any] = {}
        for k in keys:
            v = obs[k]
            if k == "instruction":
                out[k] = list(v)
                continue
            t = torch.as_tensor(np.asarray(v))
            out[k] = (t.float() if t.is_floating_point() else t).to(self.device)
        return out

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

        if hasattr(p, "act") and hasattr(p, "obs_keys") and hasattr(p, "to_chunk"):  # an rss-gym LanguagePolicy

            def act(batch: dict[str, Any]) -> Any:
                return answer(batch, p.act(batch, model=model, chunk=lockstep, **call))

        else:

            @torch.no_grad()
            def act(batch: dict[str, Any]) -> Any:
                return answer(batch, as_actions(model(self.batch(batch), **call), len(batch["instruction"])))

        reset = getattr(p, "reset", None)
        if callable(reset):
            act.reset = reset  # type: ignore[attr-defined]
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

    def __init__(self, path: str, device: str | torch.device | None = None):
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
        self.model = getattr(stable_baselines3, algo.upper()).load(path, device=device or "cpu")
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
