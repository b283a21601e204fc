"""The policy protocol: what rss-gym's evaluation hands a policy, and what it takes back.

Any callable that follows :class:`Policy` can be evaluated (``rss_gym.evaluation.evaluate``,
``rss-gym eval --policy module:attr``) and steered (``ResidualSteering``); rss-gym's own BC
policies, the stable-baselines3 adapter and the openpi / LeRobot adapters follow it too.

**What a policy receives.** One call per step for every env slot whose actions are spent: a dict
``batch`` with

- ``"instruction"``: a list of N strings (the perturbed instruction the env shows);
- every other observation key the env gives, as an array with a leading batch dimension N:
  ``"state"`` (N, d), ``"image"`` and ``"wrist_image"`` (N, H, W, 3) uint8, proprioception
  (e.g. ``"robot0_eef_pos"``), whatever the env names. A policy that declares ``obs_keys``
  receives only those (and ``"instruction"``). Inputs are torch tensors on the policy's
  ``device`` (float32 for ``"state"``), or numpy arrays as the env gave them when the policy says
  ``inputs = "numpy"`` (a policy server's client).
- ``"slot"``: an int array (N,), the env slot of each row (0 .. num_envs - 1), so that a policy
  that keeps state between calls (a recurrent policy, an action queue) can key it by slot.

**What it may return.** For the N rows, torch or numpy:

- an action (N, action_dim), or a chunk (N, k, action_dim) executed open loop (the policy is
  asked again for a slot when its chunk is spent);
- a torch ``Distribution``: its mean is executed (a ``Categorical``'s most likely value);
- a mapping with an ``"actions"`` entry holding either of the above (as openpi servers answer);

Actions are clipped to [-1, 1] before they reach the env.

**Episodes.** ``reset(slot)``, when the policy has it, is called each time env slot ``slot``
starts an episode, before the first call that includes that slot.

**Steering.** ``ResidualSteering`` runs the policy on the batch with the instruction and with
the null (``null_instruction``, default ``""``) and combines the outputs, torch or numpy, leaf by
leaf. A :class:`SamplerPolicy` (flow matching, diffusion) is steered at every denoising step.

>>> import numpy as np
>>> class Reach:  # a user's policy: numpy in, numpy out
...     inputs = "numpy"
...     obs_keys = ("state",)
...     def __init__(self):
...         self.episodes = 0
...     def reset(self, slot):
...         self.episodes += 1
...     def __call__(self, batch):
...         return np.clip(-batch["state"][:, :4], -1, 1)
>>> isinstance(Reach(), Policy), isinstance(Reach(), EpisodicPolicy)
(True, True)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

import torch

#: ``inputs`` values: what arrays a policy's batch holds.
INPUTS = ("torch", "numpy")


@runtime_checkable
class Policy(Protocol):
    """A batched language-conditioned policy: ``policy(batch) -> actions`` (see the module docstring).

    Optional attributes, read when present: ``obs_keys`` (the observation keys it reads),
    ``inputs`` (``"torch"``, the default, or ``"numpy"``), ``device`` (where its torch inputs go;
    an ``nn.Module``'s parameters say it otherwise), ``null_instruction`` (steering's null),
    ``env_kwargs`` (a mapping the env is made with besides its observation mode, e.g.
    ``{"object_states": True}`` for a LIBERO state policy).
    """

    def __call__(self, batch: Mapping[str, Any]) -> Any: ...


@runtime_checkable
class EpisodicPolicy(Policy, Protocol):
    """A policy told when each env slot starts an episode."""

    def reset(self, slot: int) -> None: ...


@runtime_checkable
class SamplerPolicy(Protocol):
    """An iterative sampler (flow matching, diffusion), steered at every denoising step.

    ``sample(obs, velocity_fn=None, noise=None, steps=None)`` integrates ``velocity_fn(x_t, t,
    obs)`` (its own velocity by default); ``velocity(x_t, t, obs, context=None)`` is one step's
    velocity; ``context(obs)``, the part of the velocity that does not change between steps, lets
    steering compute the cond and null contexts once per call. rss-gym's ``FlowPolicy`` is one.
    """

    def sample(self, obs: Mapping[str, Any], velocity_fn: Callable[..., Any] | None = None, **kwargs: Any) -> Any: ...

    def velocity(self, x_t: torch.Tensor, t: torch.Tensor, obs: Mapping[str, Any], context: Any = None) -> Any: ...

    def context(self, obs: Mapping[str, Any]) -> Any: ...


def policy_device(policy: Any) -> torch.device:
    """Where a policy's torch inputs go: its ``device`` attribute, else its first parameter's
    device (an ``nn.Module``), else the CPU."""
    device = getattr(policy, "device", None)
    if device is not None and not callable(device):
        return torch.device(device)
    parameters = getattr(policy, "parameters", None)
    if callable(parameters):
        for p in parameters():
            return p.device
    return torch.device("cpu")


def policy_inputs(policy: Any) -> str:
    """``"torch"`` or ``"numpy"``: what arrays ``policy`` takes (its ``inputs``, default torch)."""
    inputs = getattr(policy, "inputs", "torch")
    if inputs not in INPUTS:
        raise ValueError(f"{type(policy).__name__}.inputs is {inputs!r}; valid: {list(INPUTS)}")
    return inputs


def resolve_device(name: str) -> torch.device:
    """``--device``'s value as a torch device: ``auto`` is CUDA when torch sees one, else the CPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError:
        raise ValueError(f"unknown device {name!r}; valid: 'auto', 'cpu', 'cuda' or 'cuda:N'") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {name!r} asked for, but torch sees no CUDA device; use --device cpu or auto")
    if device.type not in ("cpu", "cuda"):
        raise ValueError(f"unknown device {name!r}; valid: 'auto', 'cpu', 'cuda' or 'cuda:N'")
    return device
