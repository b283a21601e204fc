"""ResidualSteering (RAS): run a policy with the instruction and with the null instruction, combine.

``out = null + gamma * (cond - null)``: gamma = 1 is the unsteered policy, gamma > 1 amplifies what
the instruction changes. For iterative samplers (flow matching, diffusion) the combination is
applied to the velocity at every denoising step, both branches sharing x_t and the noise.

This module is the call adapter for torch policies: it finds the instruction in a call, builds
the null, doubles the batch and runs the policy; the combination itself is
:class:`~rss_gym.wrappers.steering_combine.SteeringRule`'s, and a stable-baselines3 model is
steered by :class:`~rss_gym.wrappers.sb3_steering.SB3Steering`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm

from rss_gym.wrappers.output_tree import first_floating, tree_map
from rss_gym.wrappers.sb3_steering import SB3Steering
from rss_gym.wrappers.steering_combine import (
    SteeringOutput,
    SteeringRule,
    batch_size,
    instruction_share,
    null_batch,
    split,
    split_first,
)

__all__ = ["ResidualSteering", "SteeringOutput"]

log = logging.getLogger(__name__)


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

    The knobs (``formulation``, ``gamma``, ``rescale``, ``start`` / ``stop``, ``schedule``,
    ``progress``, ``adaptive``, ``guard``, ``log_std``) are :class:`SteeringRule`'s, after diffusers'
    guiders; :attr:`rule` holds them. With gamma at its identity value (1 for ``"null"``, 0 for
    ``"cond"``) no second pass is run. ``diagnostics=True`` keeps the last call's branches in
    :attr:`last` (a :class:`SteeringOutput`).

    After every steered call, :attr:`share` holds the instruction's share of the output per
    sample, ``||cond - null|| / ||cond||`` (of the first floating tensor: a Gaussian's mean, a
    sampler's velocity), for a sampler its mean over the steered denoising steps: the quantity
    the paper's Proposition 1 is about (RAS should help where it is small). It is None after an
    unsteered call.

    A sampler (a policy with ``sample(..., velocity_fn=)`` and ``velocity(x_t, t, ...)``) is
    guided at every denoising step. One that also has ``context(obs)``, the part of its velocity
    that does not change between steps, with ``velocity(x_t, t, obs, context=...)`` (rss-gym's
    flow head) gets the instruction found, the batch doubled and the cond and null context
    computed once per sample; each step then runs only the velocity on the doubled x_t.

    A stable-baselines3 model is steered by :class:`SB3Steering`:
    ``ResidualSteering(model).predict(obs)`` works as ``model.predict(obs)``, and the model is
    left as it is.

    >>> import torch
    >>> policy = lambda obs: torch.tensor([[1.0 if t else 0.0] for t in obs["instruction"]])
    >>> ResidualSteering(policy, gamma=1.5)({"instruction": ["put the bowl on the plate"]})
    tensor([[1.5000]])
    """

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
        guard: float | None = None,
        log_std: bool = False,
        batched: bool = True,
        diagnostics: bool = False,
    ):
        self.rule = SteeringRule(
            gamma,
            formulation=formulation,
            rescale=rescale,
            start=start,
            stop=stop,
            schedule=schedule,
            progress=progress,
            adaptive=adaptive,
            guard=guard,
            log_std=log_std,
        )
        self.policy, self.instruction_key = policy, instruction_key
        self.batched, self.diagnostics = batched, diagnostics
        self.sb3: SB3Steering | None = None
        if isinstance(policy, BaseAlgorithm):
            if diagnostics:
                raise ValueError("diagnostics=True is for torch policies, not for stable-baselines3 models")
            self.sb3 = SB3Steering(policy, self.rule, null=null, instruction_key=instruction_key, batched=batched)
            null = self.sb3.null
        elif null is None:  # the policy's own null (our BC policies record theirs), else the empty string
            null = getattr(policy, "null_instruction", "")
        self.null = null
        self._doubled_checked = False  # whether the first answer to a 2B batch was looked at
        self.last: SteeringOutput | None = None
        self.share: torch.Tensor | None = None  # see the class docstring
        self._branches: list[tuple[Any, Any]] | None = None  # (cond, null) outputs of the call running now
        self.calls = 0  # forwards of the wrapped function (a sampler's velocity calls), for measuring
        self._sampler = callable(getattr(policy, "sample", None)) and callable(getattr(policy, "velocity", None))
        self._staged = self._sampler and callable(getattr(policy, "context", None))

    def __getattr__(self, name: str) -> Any:  # the policy's other attributes, e.g. to_action
        if name == "policy":
            raise AttributeError(name)
        return getattr(self.policy, name)

    def __repr__(self) -> str:
        return f"ResidualSteering({self.policy!r}, gamma={self.gamma})"

    @property
    def gamma(self) -> float | torch.Tensor:
        return self.rule.gamma

    @gamma.setter
    def gamma(self, gamma: float | torch.Tensor) -> None:
        self.rule.gamma = gamma

    def gamma_at(self, progress: float):
        """The gamma the schedule gives at ``progress`` in [0, 1] of a sampler's run."""
        return self.rule.gamma_at(progress)

    # ---- public --------------------------------------------------------------------------

    def __call__(self, *args, **kwargs) -> Any:
        if self.sb3 is not None:
            raise TypeError(
                "a stable-baselines3 model is steered through predict(): ResidualSteering(model).predict(obs)"
            )
        if self._sampler:
            return self.sample(*args, **kwargs)
        if self.rule.is_identity():
            self.calls += 1
            self.share = None
            return self.policy(*args, **kwargs)
        with self._measuring():
            return self._steer(self.policy, None, args, kwargs)

    @contextmanager
    def _measuring(self):
        """Collect the branches of the steered steps of one call, and set :attr:`share` from them."""
        self._branches, self.share = [], None
        try:
            yield
            self.share = instruction_share(self._branches)
        finally:
            self._branches = None

    def _note(self, out: Any, b: int | None, null: Any = None) -> None:
        """Keep a step's branches for :attr:`share`: ``out`` of batch 2B (``b``), or cond and ``null``."""
        if self._branches is not None:
            self._branches.append(split_first(out, b) if b is not None else (first_floating(out), first_floating(null)))

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        """A stable-baselines3 model's steered ``predict``: the same arguments and result."""
        if self.sb3 is None:
            raise TypeError("predict() steers a stable-baselines3 model; call the steering as the policy: steered(obs)")
        return self.sb3.predict(observation, state, episode_start, deterministic)

    def act(self, obs: Mapping[str, Any]) -> np.ndarray:
        """Steered actions for env observations, for rss-gym policies (``LanguagePolicy.act``)."""
        if not callable(getattr(self.policy, "act", None)):
            raise TypeError(
                f"act(obs) steers an rss-gym policy (LanguagePolicy.act); {type(self.policy).__name__} has no act(): "
                "call the steering as you call the policy, steered(batch)"
            )
        return self.policy.act(obs, model=self)

    def sample(self, *args, **kwargs) -> Any:
        """The sampler's ``sample(*args, **kwargs)``, guided at every denoising step."""
        policy = self.policy
        if self.rule.constant and self.rule.is_identity():
            self.share = None
            return policy.sample(*args, **kwargs)
        with self._measuring():
            if not self._staged:
                return policy.sample(*args, velocity_fn=self.guide(policy.velocity), **kwargs)
            where = self._locate(args, kwargs)
            if where[0] == "kw":  # no observation dict to take the context of
                return policy.sample(*args, velocity_fn=self.guide(policy.velocity), **kwargs)
            return policy.sample(*args, velocity_fn=self._staged_velocity(where, args, kwargs), **kwargs)

    def guide(self, velocity_fn: Callable[..., torch.Tensor]) -> Callable[..., torch.Tensor]:
        """A guided velocity function with ``velocity_fn``'s signature ``(x_t, t, ...)``, for samplers.

        Each call finds the instruction and doubles the batch: a sampler with ``context()`` is
        better steered by calling the steering itself (see the class docstring)."""

        def guided(x_t: torch.Tensor, t: Any, *args, **kwargs) -> torch.Tensor:
            gamma = self.rule.step_gamma(t)
            if gamma is None:
                self.calls += 1
                return velocity_fn(x_t, t, *args, **kwargs)
            return self._steer(velocity_fn, gamma, (x_t, t, *args), kwargs)

        return guided

    # ---- one call ------------------------------------------------------------------------

    def _steer(self, fn: Callable, gamma, args: tuple, kwargs: dict) -> Any:
        out, b = self._run(fn, args, kwargs)
        if b is not None:
            self._note(out, b)
            if not self.diagnostics:
                return self.rule.combine_halves(out, b, gamma)
        else:
            self._note(out[0], None, out[1])
        cond, null = out if b is None else split(out, b)
        guided = self.rule.combine(cond, null, gamma)
        if self.diagnostics:
            self.last = SteeringOutput.of(cond, null, guided)
        return guided

    def _run(self, fn: Callable, args: tuple, kwargs: dict) -> tuple[Any, int | None]:
        """``(out, b)``: the output of one forward of batch 2B (cond rows, then null rows) and B,
        or ``((cond, null), None)`` after two calls."""
        where = self._locate(args, kwargs)
        instruction = self._get(where, args, kwargs)
        null = self._null_of(instruction)
        if self.batched and not isinstance(instruction, str):
            b = len(instruction)
            d_args, d_kwargs = self._doubled_call(where, args, kwargs, b, _cat(instruction, null))
            self.calls += 1
            out = fn(*d_args, **d_kwargs)  # the policy's own errors reach the caller, as they are
            if self._takes_doubled(out, b):
                return out, b
        self.calls += 2
        cond = fn(*args, **kwargs)
        n_args, n_kwargs = self._with_instruction(where, args, kwargs, null)
        return (cond, fn(*n_args, **n_kwargs)), None

    def _takes_doubled(self, out: Any, b: int, unknown: bool = False) -> bool:
        """Whether the policy answers a batch of 2B in full, seen once, by its first answer's batch
        size; ``unknown`` is the answer while the output has none to see (then it is asked again)."""
        if self._doubled_checked:
            return self.batched
        got = batch_size(out)
        if got is None and unknown:
            return True
        self._doubled_checked = True
        if got != 2 * b:
            log.warning(
                "the policy answered a doubled batch of %d with a batch of %s: steering with two calls", 2 * b, got
            )
            self.batched = False
        return self.batched

    def _staged_velocity(self, where: tuple[str, Any], args: tuple, kwargs: dict) -> Callable[..., torch.Tensor]:
        """The guided velocity of one ``sample()`` of a sampler with ``context()``: the cond and
        null contexts are computed here, once; each step runs the velocity on the doubled x_t."""
        policy, rule, key = self.policy, self.rule, self.instruction_key
        velocity = policy.velocity
        obs = args[where[1]] if where[0] == "arg" else kwargs[where[1]]
        instruction = obs[key]
        null = self._null_of(instruction)
        null_obs = {**obs, key: null}
        b = len(instruction)
        contexts: dict[str, Any] = {}

        def context(branch: str) -> Any:  # the cond or null context, computed when first needed
            if branch not in contexts:
                contexts[branch] = policy.context(obs if branch == "cond" else null_obs)
            return contexts[branch]

        doubled = both = None
        if self.batched and not isinstance(instruction, str):
            doubled = self._double_dict(obs, b, _cat(instruction, null))
            both = policy.context(doubled)
            if not self._takes_doubled(both, b, unknown=True):
                doubled = None

        steady = rule.constant and not rule.is_identity() and not rule.weighs_samples and not self.diagnostics
        if steady and doubled is not None and self._doubled_checked:
            # every step the same: one velocity at 2B and one combination, and no more work than that
            combination = rule.combination()
            w, halves = combination.lerp_weight, combination.halves

            def steady_step(x_t: torch.Tensor, t: Any, *_) -> torch.Tensor:
                self.calls += 1
                tt = torch.cat([t, t]) if type(t) is torch.Tensor and t.dim() and t.shape[0] == b else t
                v = velocity(torch.cat([x_t, x_t]), tt, doubled, context=both)
                self._note(v, b)
                if w is not None and type(v) is torch.Tensor and v.dim() and v.shape[0] == 2 * b:
                    return torch.lerp(v[b:], v[:b], w)  # halves(v, b) for a tensor, written out: it runs every step
                return halves(v, b)

            return steady_step

        def guided(x_t: torch.Tensor, t: Any, *_) -> torch.Tensor:
            nonlocal doubled
            gamma = rule.step_gamma(t)
            if gamma is None:
                self.calls += 1
                return velocity(x_t, t, obs, context=context("cond"))
            if doubled is not None:
                self.calls += 1
                out = velocity(torch.cat([x_t, x_t]), self._double(t, b), doubled, context=both)
                if self._takes_doubled(out, b):
                    self._note(out, b)
                    if not self.diagnostics:
                        return rule.combine_halves(out, b, gamma)
                    cond, null_out = split(out, b)
                else:
                    doubled = None
            if doubled is None:
                self.calls += 2
                cond = velocity(x_t, t, obs, context=context("cond"))
                null_out = velocity(x_t, t, null_obs, context=context("null"))
                self._note(cond, None, null_out)
            guided = rule.combine(cond, null_out, gamma)
            if self.diagnostics:
                self.last = SteeringOutput.of(cond, null_out, guided)
            return guided

        return guided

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

    def _get(self, where: tuple[str, Any], args: tuple, kwargs: dict) -> Any:
        kind, at = where
        if kind == "kw":
            return kwargs[at]
        container = args[at] if kind == "arg" else kwargs[at]
        return container[self.instruction_key]

    def _with_instruction(self, where: tuple[str, Any], args: tuple, kwargs: dict, value: Any) -> tuple[list, dict]:
        """Copies of the call's arguments with ``value`` as the instruction."""
        kind, at = where
        args, kwargs = list(args), dict(kwargs)
        if kind == "kw":
            kwargs[at] = value
        elif kind == "arg":
            args[at] = {**args[at], self.instruction_key: value}
        else:
            kwargs[at] = {**kwargs[at], self.instruction_key: value}
        return args, kwargs

    def _doubled_call(self, where: tuple[str, Any], args: tuple, kwargs: dict, b: int, both: Any) -> tuple[list, dict]:
        """The call's arguments with every batch of B doubled and ``both`` (cond and null
        instructions) as the instruction."""
        kind, at = where
        if kind == "arg" and len(args) == 1 and not kwargs:  # the common call: policy(obs)
            return [self._double_dict(args[0], b, both)], {}
        d_args = [
            self._double_dict(a, b, both) if kind == "arg" and i == at else self._double(a, b)
            for i, a in enumerate(args)
        ]
        d_kwargs = {}
        for k, v in kwargs.items():
            if k == at and kind != "arg":
                d_kwargs[k] = both if kind == "kw" else self._double_dict(v, b, both)
            else:
                d_kwargs[k] = self._double(v, b)
        return d_args, d_kwargs

    def _double_dict(self, d: Mapping, b: int, both: Any) -> Mapping:
        key, out = self.instruction_key, {}
        for k, v in d.items():
            if k == key:
                out[k] = both
            elif type(v) is torch.Tensor and v.dim() > 0 and v.shape[0] == b:  # the common entry, inline
                out[k] = torch.cat([v, v])
            else:
                out[k] = self._double(v, b)
        return out if type(d) is dict else type(d)(out)

    @staticmethod
    def _double(x: Any, b: int) -> Any:
        """``x`` with every batch of B in it (a tensor, an array, a list or tuple of B items)
        stacked on itself; anything else (a scalar argument, a tensor of another batch) as it is."""

        def batch_list(v: Any) -> bool:
            return type(v) in (list, tuple) and len(v) == b

        def double(_, v: Any) -> Any:
            if batch_list(v) or (isinstance(v, torch.Tensor | np.ndarray) and v.ndim > 0 and v.shape[0] == b):
                return _cat(v, v)
            return v

        return tree_map(double, x, is_leaf=batch_list)

    def _null_of(self, instruction: Any) -> Any:
        if type(instruction) is list and type(self.null) is str:  # the common case: a list of strings
            return [self.null] * len(instruction)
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
        return null_batch(self.null, torch.as_tensor(instruction))


def _cat(first: Any, second: Any) -> Any:
    """Two batches as one: the rows of ``first``, then those of ``second`` (tensors, arrays, lists
    or tuples; a namedtuple's fields are no batch)."""
    if type(first) is list and type(second) is list:
        return first + second
    if isinstance(first, torch.Tensor):
        return torch.cat([first, torch.as_tensor(second).to(first)])
    if isinstance(first, np.ndarray):
        return np.concatenate([first, second])
    if isinstance(first, tuple) and not hasattr(first, "_fields"):
        return type(first)(list(first) + list(second))
    return list(first) + list(second)
