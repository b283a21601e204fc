"""ResidualSteering (RAS): run a policy with the instruction and with the null instruction, combine.

``out = null + gamma * (cond - null)``: gamma = 1 is the plain policy, gamma > 1 amplifies what
the instruction changes. For iterative samplers (flow matching, diffusion) the combination is
applied to the velocity at every denoising step, both branches sharing x_t and the noise.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from rss_gym.wrappers.steering_combine import FORMULATIONS, Combination, first_tensor, split

log = logging.getLogger(__name__)
SCHEDULES = ("constant", "linear_decay", "linear_rise")


@dataclass
class SteeringOutput:
    """What the last steered call computed: both branches, the result, and ||cond - null|| per sample."""

    cond: Any
    null: Any
    guided: Any
    delta_norm: torch.Tensor | None


class ResidualSteering:
    """Steers any language-conditioned torch policy, with the same call signature as the policy.

    The instruction is found as the keyword ``instruction_key`` or as that key of a dict passed
    as any argument. ``null`` is the null instruction: a string, a tensor (token ids or an
    embedding, broadcast over the batch) or a callable mapping the instruction batch to its null;
    by default the policy's ``null_instruction`` when it has one (rss-gym's BC policies do), else
    ``""``. Cond and null run as ONE forward of batch 2B (every tensor argument with batch B is
    doubled). Whether the policy answers a doubled batch in full is checked once, by the batch
    size of its first answer; a policy that does not is run as two calls from then on (with a
    warning), and ``batched=False`` asks for two calls from the start. An error raised by the
    policy reaches the caller as it is: it never changes the path.

    Knobs, after diffusers' guiders: ``formulation`` ``"null"`` (null + gamma*delta) or ``"cond"``
    (cond + gamma*delta); ``gamma`` a float or a per-dimension tensor; ``rescale`` (guidance
    rescale phi); for samplers, ``start`` / ``stop`` (the share of the denoising process where
    steering acts), ``schedule`` (``constant``, ``linear_decay``, ``linear_rise`` or a callable
    ``progress -> gamma``) and ``progress`` (maps the sampler's t to [0, 1]). ``adaptive=tau``
    falls back toward the conditional output when ||delta|| / ||cond|| is under tau, i.e. when the
    instruction carries no signal (the paper's limitation on "do something"). With gamma at its
    identity value (1 for ``"null"``, 0 for ``"cond"``) no second pass is run.

    A stable-baselines3 model is steered through its policy's ``_predict``, so that
    ``ResidualSteering(model).predict(obs)`` keeps ``predict()``'s conveniences.

    >>> import torch
    >>> policy = lambda obs: torch.tensor([[1.0 if t else 0.0] for t in obs["instruction"]])
    >>> ResidualSteering(policy, gamma=1.5)({"instruction": ["put the bowl on the plate"]})
    tensor([[1.5000]])
    """

    def __new__(cls, policy: Any = None, *args, **kwargs):
        if cls is ResidualSteering and _is_sb3_model(policy):
            from rss_gym.wrappers.sb3 import SB3ResidualSteering

            return SB3ResidualSteering(policy, *args, **kwargs)
        return super().__new__(cls)

    def __init__(
        self,
        policy: Callable[..., Any],
        gamma: float | torch.Tensor = 1.5,
        *,
        instruction_key: str = "instruction",
        null: str | torch.Tensor | Callable[[Any], Any] | None = None,
        formulation: str = "null",
        rescale: float = 0.0,
        start: float = 0.0,
        stop: float = 1.0,
        schedule: str | Callable[[float], float] = "constant",
        progress: Callable[[Any], float] | None = None,
        adaptive: float | None = None,
        log_std: bool = False,
        batched: bool = True,
        diagnostics: bool = False,
    ):
        if formulation not in FORMULATIONS:
            raise ValueError(f"unknown formulation {formulation!r}; valid formulations: {list(FORMULATIONS)}")
        if not callable(schedule) and schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {schedule!r}; valid schedules: {list(SCHEDULES)} or a callable")
        if not 0.0 <= start <= stop <= 1.0:
            raise ValueError(f"need 0 <= start <= stop <= 1, got start={start}, stop={stop}")
        if not 0.0 <= rescale <= 1.0:
            raise ValueError(f"rescale must be in [0, 1], got {rescale}")
        if null is None:  # the policy's own null (our BC policies record theirs), else the empty string
            null = getattr(policy, "null_instruction", "")
        self.policy, self.instruction_key, self.null = policy, instruction_key, null
        self.gamma = gamma if isinstance(gamma, torch.Tensor) else float(gamma)
        self.formulation, self.rescale, self.log_std = formulation, rescale, log_std
        self.start, self.stop, self.schedule, self.adaptive = start, stop, schedule, adaptive
        self.progress = progress or (lambda t: float(torch.as_tensor(t, dtype=torch.float32).mean()))
        self.batched, self.diagnostics = batched, diagnostics
        self._doubled_checked = False  # whether the first answer to a 2B batch was looked at
        self.identity = 1.0 if formulation == "null" else 0.0
        self.last: SteeringOutput | None = None
        self.calls = 0  # forwards of the wrapped function, for measuring
        # An iterative sampler (sample + velocity, e.g. a flow policy) is guided at every step.
        self._iterative = callable(getattr(policy, "sample", None)) and callable(getattr(policy, "velocity", None))

    def __getattr__(self, name: str) -> Any:  # the policy's other attributes, e.g. to_action
        if name == "policy":
            raise AttributeError(name)
        return getattr(self.policy, name)

    def __repr__(self) -> str:
        return f"ResidualSteering({self.policy!r}, gamma={self.gamma})"

    # ---- gamma ------------------------------------------------------------------------

    def _is_identity(self, gamma) -> bool:
        return not isinstance(gamma, torch.Tensor) and gamma == self.identity

    def gamma_at(self, progress: float):
        """The gamma the schedule gives at ``progress`` in [0, 1] of a sampler's run."""
        if callable(self.schedule):
            return self.schedule(progress)
        span = max(self.stop - self.start, 1e-8)
        frac = min(max((progress - self.start) / span, 0.0), 1.0)
        weight = {"constant": 1.0, "linear_decay": 1.0 - frac, "linear_rise": frac}[self.schedule]
        return self.identity + (self.gamma - self.identity) * weight

    def _combination(self, gamma, cond: Any = None, null: Any = None) -> Combination:
        """The rule for one call; in the adaptive mode it needs both branches to weigh each sample."""
        weight = None
        if self.adaptive is not None and cond is not None:
            c = first_tensor(cond)
            if c is not None:
                d = (c - first_tensor(null)).flatten(1).norm(dim=1)
                ratio = d / c.flatten(1).norm(dim=1).clamp(min=1e-8)
                weight = (ratio / self.adaptive).clamp(0.0, 1.0)
        return Combination(gamma, self.formulation, self.rescale, self.log_std, weight)

    # ---- building the two branches -------------------------------------------------------

    def _locate(self, args: tuple, kwargs: dict) -> tuple[str, Any]:
        key = self.instruction_key
        if key in kwargs:
            return ("kw", key)
        for i, a in enumerate(args):
            if isinstance(a, Mapping) and key in a:
                return ("arg", i)
        for k, v in kwargs.items():
            if isinstance(v, Mapping) and key in v:
                return ("kwdict", k)
        raise ValueError(
            f"ResidualSteering found no instruction: pass {key}=..., or a dict holding {key!r}, "
            f"or set instruction_key (got {len(args)} positional and keywords {sorted(kwargs)})"
        )

    def _get(self, where, args, kwargs):
        kind, at = where
        if kind == "kw":
            return kwargs[at]
        container = args[at] if kind == "arg" else kwargs[at]
        return container[self.instruction_key]

    def _put(self, where, args: list, kwargs: dict, value) -> None:
        """Put ``value`` as the instruction into ``args`` / ``kwargs`` (copies of the call's)."""
        kind, at = where
        if kind == "kw":
            kwargs[at] = value
        elif kind == "arg":
            args[at] = {**args[at], self.instruction_key: value}
        else:
            kwargs[at] = {**kwargs[at], self.instruction_key: value}

    def _null_of(self, instruction: Any) -> Any:
        if callable(self.null):
            return self.null(instruction)
        if isinstance(self.null, str):
            if isinstance(instruction, str):
                return self.null
            if isinstance(instruction, torch.Tensor | np.ndarray):
                raise TypeError("the instruction is a tensor: give ResidualSteering a tensor (or callable) null")
            return (
                type(instruction)([self.null] * len(instruction))
                if isinstance(instruction, tuple)
                else [self.null] * len(instruction)
            )
        null = torch.as_tensor(self.null)
        inst = torch.as_tensor(instruction)
        if null.shape == inst.shape:
            return null.to(inst)
        if null.shape != inst.shape[1:]:
            raise ValueError(
                f"null of shape {tuple(null.shape)} does not fit instructions of shape {tuple(inst.shape)}"
            )
        return null.to(inst).expand_as(inst)

    def _double(self, x: Any, b: int) -> Any:
        if isinstance(x, torch.Tensor):
            return torch.cat([x, x]) if x.dim() > 0 and x.shape[0] == b else x
        if isinstance(x, np.ndarray):
            return np.concatenate([x, x]) if x.ndim > 0 and x.shape[0] == b else x
        if isinstance(x, Mapping):
            return type(x)({k: self._double(v, b) for k, v in x.items()})
        if isinstance(x, list) and len(x) == b:
            return x + x
        if isinstance(x, tuple) and len(x) == b and not hasattr(x, "_fields"):
            return x + x
        return x

    @staticmethod
    def _cat(cond: Any, null: Any) -> Any:
        if isinstance(cond, torch.Tensor):
            return torch.cat([cond, null])
        if isinstance(cond, np.ndarray):
            return np.concatenate([cond, null])
        return type(cond)(list(cond) + list(null)) if isinstance(cond, tuple) else list(cond) + list(null)

    def _run(self, fn: Callable, args: tuple, kwargs: dict, combine_fn: Callable[[Any, int | None], Any]) -> Any:
        """Run cond and null (one 2B forward when possible, else two calls) and hand them on.

        ``combine_fn(out, b)`` gets the 2B output and B, or ``((cond, null), None)`` after two calls.
        """
        where = self._locate(args, kwargs)
        instruction = self._get(where, args, kwargs)
        null = self._null_of(instruction)
        if self.batched and not isinstance(instruction, str):
            b = len(instruction)
            d_args = [self._double(a, b) for a in args]
            d_kwargs = {k: self._double(v, b) for k, v in kwargs.items()}
            self._put(where, d_args, d_kwargs, self._cat(instruction, null))
            self.calls += 1
            out = fn(*d_args, **d_kwargs)  # the policy's own errors reach the caller, as they are
            if not self._doubled_checked:  # checked once, on the first call: did it answer all 2B?
                self._doubled_checked = True
                first = first_tensor(out)
                got = None if first is None or first.dim() == 0 else first.shape[0]
                if got != 2 * b:
                    log.warning(
                        "the policy answered a doubled batch of %d with a batch of %s: steering with two calls",
                        2 * b,
                        got,
                    )
                    self.batched = False
            if self.batched:
                return combine_fn(out, b)
        self.calls += 2
        cond = fn(*args, **kwargs)
        n_args, n_kwargs = list(args), dict(kwargs)
        self._put(where, n_args, n_kwargs, null)
        return combine_fn((cond, fn(*n_args, **n_kwargs)), None)

    def _branches(self, fn: Callable, args: tuple, kwargs: dict) -> tuple[Any, Any]:
        """(cond, null) outputs of ``fn`` for the call."""
        return self._run(fn, args, kwargs, lambda out, b: out if b is None else split(out, b))

    def _steer(self, fn: Callable, gamma, args: tuple, kwargs: dict) -> Any:
        def steer(out, b):
            if b is None:
                cond, null = out
            elif self.diagnostics or self.adaptive is not None:
                cond, null = split(out, b)
            else:
                return None, None, self._combination(gamma).halves(out, b)
            return cond, null, self._combination(gamma, cond, null).pair(cond, null)

        cond, null, guided = self._run(fn, args, kwargs, steer)
        if self.diagnostics:
            c, n = first_tensor(cond), first_tensor(null)
            norm = (c - n).flatten(1).norm(dim=1) if c is not None and c.dim() > 0 else None
            self.last = SteeringOutput(cond, null, guided, norm)
        return guided

    # ---- public --------------------------------------------------------------------------

    def guide(self, velocity_fn: Callable[..., torch.Tensor]) -> Callable[..., torch.Tensor]:
        """A guided velocity function with ``velocity_fn``'s signature ``(x_t, t, ...)``, for samplers."""

        def guided(x_t: torch.Tensor, t: Any, *args, **kwargs) -> torch.Tensor:
            p = self.progress(t)
            gamma = self.gamma_at(p)
            if not (self.start <= p <= self.stop) or self._is_identity(gamma):
                self.calls += 1
                return velocity_fn(x_t, t, *args, **kwargs)
            return self._steer(velocity_fn, gamma, (x_t, t, *args), kwargs)

        return guided

    def __call__(self, *args, **kwargs) -> Any:
        if self._iterative:
            return self.policy.sample(*args, velocity_fn=self.guide(self.policy.velocity), **kwargs)
        if self._is_identity(self.gamma):
            self.calls += 1
            return self.policy(*args, **kwargs)
        return self._steer(self.policy, self.gamma, args, kwargs)

    def act(self, obs: Mapping[str, Any]) -> np.ndarray:
        """Steered actions for env observations, for rss-gym policies (``LanguagePolicy.act``)."""
        return self.policy.act(obs, model=self)


def _is_sb3_model(policy: Any) -> bool:
    try:
        from stable_baselines3.common.base_class import BaseAlgorithm
    except ImportError:
        return False
    return isinstance(policy, BaseAlgorithm)
