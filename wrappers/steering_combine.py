"""Steering's pure combination: how a conditional and a null output become the steered output.

:class:`SteeringRule` holds the knobs, after diffusers' guiders (gamma, formulation, rescale,
the start / stop interval and schedule of a sampler, the adaptive mode) and combines
``null + gamma * (cond - null)`` given either both outputs (:meth:`SteeringRule.combine`) or
one output of batch 2B whose first B rows are cond and the rest null
(:meth:`SteeringRule.combine_halves`). It works on torch tensors and numpy arrays alike, nested
dicts / tuples / lists of them, and torch distributions (one walk over the structure,
:mod:`~rss_gym.wrappers.output_tree`): a Normal or Independent(Normal) by its mean (pre-squash for a
TransformedDistribution), keeping the conditional scale unless ``log_std`` asks to combine
log-scales; a Categorical by its log-probabilities. Non-floating tensors are taken from cond;
any other value raises a ``TypeError`` naming its type (nothing is passed through unsteered).

Nothing here calls a policy: finding the instruction, building the null and running the two
branches is the call adapters' job (``ResidualSteering`` for torch policies, ``SB3Steering``
for stable-baselines3 models).

>>> import torch
>>> SteeringRule(gamma=2.0).combine(torch.tensor([3.0]), torch.tensor([1.0]))
tensor([5.])
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from rss_gym.wrappers.output_tree import Path, first_floating, is_floating, role, tree_map

FORMULATIONS = ("null", "cond")
SCHEDULES = ("constant", "linear_decay", "linear_rise")


def mean_progress(t: Any) -> float:
    """A sampler's time as progress in [0, 1]: the mean of ``t`` (the default ``progress``)."""
    return float(torch.as_tensor(t, dtype=torch.float32).mean())


def linear(cond: torch.Tensor, null: torch.Tensor, gamma, formulation: str, rescale: float) -> torch.Tensor:
    """``null + gamma * (cond - null)`` (``"null"``) or ``cond + gamma * (cond - null)`` (``"cond"``),
    then the guidance rescale ``rescale`` toward cond's per-sample standard deviation."""
    if rescale == 0 and isinstance(gamma, float):  # one fused op: null + w * (cond - null)
        return torch.lerp(null, cond, gamma if formulation == "null" else 1.0 + gamma)
    delta = cond - null
    out = (null if formulation == "null" else cond) + gamma * delta
    if rescale > 0 and out.dim() > 1:
        dims = tuple(range(1, out.dim()))
        ratio = cond.std(dim=dims, keepdim=True) / out.std(dim=dims, keepdim=True).clamp(min=1e-8)
        out = rescale * (out * ratio) + (1 - rescale) * out
    return out


@dataclass
class SteeringOutput:
    """One steered call: both branches, the result, and ||cond - null|| per sample (of the first
    floating tensor of the output: a distribution's mean or logits)."""

    cond: Any
    null: Any
    guided: Any
    delta_norm: torch.Tensor | None

    @classmethod
    def of(cls, cond: Any, null: Any, guided: Any) -> SteeringOutput:
        return cls(cond, null, guided, delta_norm(cond, null))


def null_batch(null: Any, instruction: torch.Tensor) -> torch.Tensor:
    """A tensor null instruction (token ids or an embedding) as a batch like ``instruction``:
    as it is when it already is one, else broadcast over the batch."""
    null = torch.as_tensor(null).to(instruction)
    if null.shape == instruction.shape:
        return null
    if null.shape != instruction.shape[1:]:
        raise ValueError(
            f"null of shape {tuple(null.shape)} does not fit instructions of shape {tuple(instruction.shape)}"
        )
    return null.expand_as(instruction)


def delta_norm(cond: Any, null: Any) -> torch.Tensor | None:
    """||cond - null|| per sample, of the outputs' first floating tensors (None without one)."""
    c, n = first_floating(cond), first_floating(null)
    return (c - n).flatten(1).norm(dim=1) if c is not None and n is not None and c.dim() > 0 else None


class SteeringRule:
    """The steering rule: its knobs, and the combination of a conditional and a null output.

    ``formulation`` ``"null"`` (null + gamma*delta) or ``"cond"`` (cond + gamma*delta); ``gamma``
    a float or a per-dimension tensor (over the last dimension, or the action dimension of a
    Categorical's logits); ``rescale`` (guidance rescale phi, in [0, 1]); for samplers,
    ``start`` / ``stop`` (the share of the denoising process where steering acts), ``schedule``
    (``constant``, ``linear_decay``, ``linear_rise`` or a callable ``progress -> gamma``) and
    ``progress`` (maps the sampler's t to [0, 1]; default: its mean). ``adaptive=tau`` falls back
    toward the conditional output when ||delta|| / ||cond|| is under tau, i.e. when the
    instruction carries no signal; ``guard=tau`` does the opposite, steering less as the share
    grows and not at all from tau on (gamma_eff = 1 + (gamma - 1) * clamp(1 - share / tau, 0, 1)):
    RAS hurts most where a corrupted instruction moves the output far from the null
    (docs/results/findings.md; the rule's pre-registration: docs/research/regimes.md). With gamma at its identity value (1 for ``"null"``, 0 for
    ``"cond"``) the output is cond: :meth:`is_identity` tells a call adapter it needs no null.
    """

    def __init__(
        self,
        gamma: float | torch.Tensor = 1.5,
        *,
        formulation: str = "null",
        rescale: float = 0.0,
        start: float = 0.0,
        stop: float = 1.0,
        schedule: str | Callable[[float], float] = "constant",
        progress: Callable[[Any], float] | None = None,
        adaptive: float | None = None,
        guard: float | None = None,
        log_std: bool = False,
    ):
        if formulation not in FORMULATIONS:
            raise ValueError(f"unknown formulation {formulation!r}; valid formulations: {list(FORMULATIONS)}")
        if not callable(schedule) and schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {schedule!r}; valid schedules: {list(SCHEDULES)} or a callable")
        if not 0.0 <= start <= stop <= 1.0:
            raise ValueError(f"need 0 <= start <= stop <= 1, got start={start}, stop={stop}")
        if not 0.0 <= rescale <= 1.0:
            raise ValueError(f"rescale must be in [0, 1], got {rescale}")
        for name, tau in (("adaptive", adaptive), ("guard", guard)):
            if tau is not None and not tau > 0:
                raise ValueError(f"{name} must be a positive threshold, got {tau}")
        if adaptive is not None and guard is not None:
            raise ValueError(f"adaptive ({adaptive}) and guard ({guard}) weigh steering opposite ways: give one")
        self.formulation, self.rescale, self.log_std, self.adaptive = formulation, rescale, log_std, adaptive
        self.guard = guard
        self.start, self.stop, self.schedule = start, stop, schedule
        self.progress = progress or mean_progress
        self.identity = 1.0 if formulation == "null" else 0.0
        self.gamma = gamma

    @property
    def gamma(self) -> float | torch.Tensor:
        return self._gamma

    @gamma.setter
    def gamma(self, gamma: float | torch.Tensor) -> None:
        self._gamma = gamma if isinstance(gamma, torch.Tensor) else float(gamma)
        self._combination = Combination(self._gamma, self.formulation, self.rescale, self.log_std)

    def __repr__(self) -> str:
        return f"SteeringRule(gamma={self.gamma}, formulation={self.formulation!r})"

    @property
    def constant(self) -> bool:
        """Whether every step of a sampler is steered with :attr:`gamma` (no interval, no schedule)."""
        return self.schedule == "constant" and self.start == 0.0 and self.stop == 1.0

    def is_identity(self, gamma: float | torch.Tensor | None = None) -> bool:
        """Whether ``gamma`` (default: :attr:`gamma`) leaves the conditional output as it is."""
        gamma = self._gamma if gamma is None else gamma
        return not isinstance(gamma, torch.Tensor) and gamma == self.identity

    def gamma_at(self, progress: float) -> float | torch.Tensor:
        """The gamma the schedule gives at ``progress`` in [0, 1] of a sampler's run."""
        if callable(self.schedule):
            return self.schedule(progress)
        span = max(self.stop - self.start, 1e-8)
        frac = min(max((progress - self.start) / span, 0.0), 1.0)
        weight = {"constant": 1.0, "linear_decay": 1.0 - frac, "linear_rise": frac}[self.schedule]
        return self.identity + (self._gamma - self.identity) * weight

    def step_gamma(self, t: Any) -> float | torch.Tensor | None:
        """The gamma of a sampler's step at time ``t``; None where the step is not steered (outside
        ``start`` / ``stop``, or gamma at its identity value there)."""
        if self.constant:
            return None if self.is_identity() else self._gamma
        p = self.progress(t)
        gamma = self.gamma_at(p)
        return None if not self.start <= p <= self.stop or self.is_identity(gamma) else gamma

    @property
    def weighs_samples(self) -> bool:
        """Whether each sample's steering depends on its own instruction share (adaptive, guard),
        so that a call needs both branches apart to combine them."""
        return self.adaptive is not None or self.guard is not None

    def combination(self, gamma: Any = None, cond: Any = None, null: Any = None) -> Combination:
        """The rule of one call with ``gamma`` (default: :attr:`gamma`); in the adaptive and guard
        modes it needs both branches, to weigh each sample."""
        weight = None
        if self.weighs_samples and cond is not None:
            ratio = instruction_share([(first_floating(cond), first_floating(null))])
            if ratio is not None:
                raw = ratio / self.adaptive if self.adaptive is not None else 1.0 - ratio / self.guard
                weight = raw.clamp(0.0, 1.0)
        if weight is None and (gamma is None or gamma is self._gamma):
            return self._combination
        gamma = self._gamma if gamma is None else gamma
        return Combination(gamma, self.formulation, self.rescale, self.log_std, weight)

    def combine(self, cond: Any, null: Any, gamma: Any = None) -> Any:
        """The steered output from the conditional and the null output."""
        return self.combination(gamma, cond, null).pair(cond, null)

    def combine_halves(self, out: Any, b: int, gamma: Any = None) -> Any:
        """The steered output from one output of batch 2B: its first B rows cond, the rest null."""
        if self.weighs_samples:
            cond, null = split(out, b)
            return self.combine(cond, null, gamma)
        return self.combination(gamma).halves(out, b)


class Combination:
    """``null + gamma * (cond - null)`` with fixed parameters, applied to every leaf of an output.

    ``gamma`` is a float or a per-dimension tensor; ``weight`` (B,) in [0, 1], if given, scales
    each sample's steering toward the identity (the adaptive and guard modes).
    """

    def __init__(
        self,
        gamma: float | torch.Tensor,
        formulation: str = "null",
        rescale: float = 0.0,
        log_std: bool = False,
        weight: torch.Tensor | None = None,
    ):
        self.gamma, self.formulation, self.rescale = gamma, formulation, rescale
        self.log_std, self.weight = log_std, weight
        self.identity = 1.0 if formulation == "null" else 0.0
        self._uniform = isinstance(gamma, float) and weight is None  # the same gamma for every leaf
        #: w when the rule on a floating tensor is one ``lerp(null, cond, w)`` (a float gamma, no
        #: weight, no rescale), else None
        self.lerp_weight = (gamma if formulation == "null" else 1.0 + gamma) if self._uniform and rescale == 0 else None

    def pair(self, cond: Any, null: Any) -> Any:
        """The steered output from the conditional and the null output."""
        return self._walk(cond, null, None)

    def halves(self, out: Any, b: int) -> Any:
        """The steered output from ONE output of batch 2B whose first B rows are cond, the rest null.

        Builds only the steered result (no intermediate cond / null distributions): the fast path.
        """
        w = self.lerp_weight
        plain_tensor = type(out) is torch.Tensor and out.is_floating_point() and out.dim() and out.shape[0] == 2 * b
        if w is not None and plain_tensor:  # a sampler's velocity, at every step: the walk's one lerp
            return torch.lerp(out[b:], out[:b], w)
        return self._walk(out, None, b)

    # ---- the walk -------------------------------------------------------------------------

    def _gamma_for(self, x: torch.Tensor, categorical: bool):
        g = self.gamma
        if isinstance(g, torch.Tensor) and g.dim() > 0:
            g = g.to(x)
            if categorical:
                g = g[..., None]
        if self.weight is not None:
            w = self.weight.to(x).reshape(-1, *([1] * (x.dim() - 1)))
            g = self.identity + (g - self.identity) * w
        return g

    def _lin(self, c: torch.Tensor, n: torch.Tensor, categorical: bool = False, rescale: float | None = None):
        g = self.gamma if self._uniform else self._gamma_for(c, categorical)
        return linear(c, n, g, self.formulation, self.rescale if rescale is None else rescale)

    def _walk(self, c: Any, n: Any, b: int | None) -> Any:
        """Combine every leaf: of ``c`` and ``n``, or of the two halves of ``c`` (batch 2B) when ``b``."""
        if b is None:
            return tree_map(self._leaf, c, n)
        return tree_map(lambda path, x: self._half_leaf(path, x, b), c)

    def _half_leaf(self, path: Path, x: Any, b: int) -> Any:
        """:meth:`_leaf` of the two halves of a leaf of batch 2B, slicing only the half it keeps
        where it keeps one (a scale, a non-floating leaf)."""
        if not is_floating(x) or (role(path) == "scale" and not self.log_std):
            return _halves(x, b)[0] if x is not None else None
        return self._leaf(path, *_halves(x, b))

    def _leaf(self, path: Path, c: Any, n: Any) -> Any:
        """One leaf of the steered output: floating torch tensors and numpy arrays are combined (a
        distribution's scale is kept from cond, or its log combined with ``log_std``; logits take a
        per-dimension gamma over the action dimension), the rest taken from cond."""
        if c is None and n is None:
            return None
        if isinstance(c, np.ndarray) and isinstance(n, np.ndarray):
            if not np.issubdtype(c.dtype, np.floating):
                return c
            return self._leaf(path, torch.as_tensor(c), torch.as_tensor(n)).numpy()
        if not (isinstance(c, torch.Tensor) and isinstance(n, torch.Tensor)):
            raise TypeError(
                f"cannot steer an output of type {type(c).__name__}"
                + (f" (at {'/'.join(str(getattr(p, 'name', p)) for p in path)})" if path else "")
                + f" against {type(n).__name__}; steering combines torch tensors and numpy arrays, mappings, lists "
                "and tuples of them, and Normal, Independent, Categorical and TransformedDistribution"
            )
        if not c.is_floating_point():
            return c
        kind = role(path)
        if kind == "scale":
            return self._lin(c.log(), n.log(), rescale=0.0).exp() if self.log_std else c
        if kind == "logits":
            return self._lin(c, n, categorical=True, rescale=0.0)
        return self._lin(c, n)


def _halves(x: Any, b: int) -> tuple[Any, Any]:
    """The first and last B rows of a leaf of batch 2B (torch or numpy)."""
    if not isinstance(x, torch.Tensor | np.ndarray):
        raise TypeError(f"cannot split an output of type {type(x).__name__} into its cond and null halves")
    if x.ndim == 0 or x.shape[0] != 2 * b:
        raise TypeError(f"output of shape {tuple(x.shape)} has no batch of {2 * b}")
    return x[:b], x[b:]


def split_first(out: Any, b: int) -> tuple[torch.Tensor | None, torch.Tensor | None]:
    """The cond and null halves of the first floating tensor of an output of batch 2B (views)."""
    t = first_floating(out)
    if t is None or t.dim() == 0 or t.shape[0] != 2 * b:
        return None, None
    return t[:b], t[b:]


def instruction_share(branches: list[tuple[torch.Tensor | None, torch.Tensor | None]]) -> torch.Tensor | None:
    """Per sample, ``||cond - null|| / ||cond||`` averaged over the steps of one call (each step's
    pair of first floating tensors, as :func:`split_first` gives them); None without any."""
    pairs = [(c, n) for c, n in branches if c is not None and n is not None and c.dim() > 0]
    if not pairs or any(c.shape != pairs[0][0].shape for c, _ in pairs):
        return None
    if len(pairs) == 1:  # one step (a Gaussian's call): no stacking
        cond, null = (x.detach().reshape(x.shape[0], -1) for x in pairs[0])
        return (cond - null).norm(dim=1) / cond.norm(dim=1).clamp(min=1e-8)
    cond = torch.stack([c for c, _ in pairs]).detach().flatten(2)  # (steps, B, D)
    null = torch.stack([n for _, n in pairs]).detach().flatten(2)
    return ((cond - null).norm(dim=2) / cond.norm(dim=2).clamp(min=1e-8)).mean(0)


def batch_size(x: Any) -> int | None:
    """The batch size of an output: the first dimension of its first floating tensor."""
    t = first_floating(x)
    return None if t is None or t.dim() == 0 else t.shape[0]


def split(out: Any, b: int) -> tuple[Any, Any]:
    """Split a batched output of 2B rows (torch or numpy leaves) into its first and second B rows.

    The halves of a distribution are rebuilt without argument validation: the whole was valid.
    """
    return tree_map(lambda _, x: _halves(x, b)[0], out), tree_map(lambda _, x: _halves(x, b)[1], out)
