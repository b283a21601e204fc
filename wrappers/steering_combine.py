"""Combining a policy's conditional and null outputs: ``null + gamma * (cond - null)``.

Works on tensors, nested dicts / tuples / lists of tensors, and torch distributions: a Normal
or Independent(Normal) by its mean (pre-squash for a TransformedDistribution), keeping the
conditional scale unless ``log_std`` asks to combine log-scales; a Categorical by its
log-probabilities. Anything else is returned as the conditional output.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch.distributions import Categorical, Distribution, Independent, Normal, TransformedDistribution

FORMULATIONS = ("null", "cond")


def linear(cond: torch.Tensor, null: torch.Tensor, gamma, formulation: str, rescale: float) -> torch.Tensor:
    if rescale == 0 and isinstance(gamma, float):  # one fused op: null + w * (cond - null)
        return torch.lerp(null, cond, gamma if formulation == "null" else 1.0 + gamma)
    delta = cond - null
    out = (null if formulation == "null" else cond) + gamma * delta
    if rescale > 0 and out.dim() > 1:
        dims = tuple(range(1, out.dim()))
        ratio = cond.std(dim=dims, keepdim=True) / out.std(dim=dims, keepdim=True).clamp(min=1e-8)
        out = rescale * (out * ratio) + (1 - rescale) * out
    return out


class Combination:
    """The steering rule of one call, applied to every leaf of an output.

    ``gamma`` is a float or a per-dimension tensor (over the last dimension, or the action
    dimension of a Categorical's logits); ``weight`` (B,) in [0, 1], if given, scales each
    sample's steering toward the identity (the adaptive mode).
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
        self._plain = isinstance(gamma, float) and weight is None  # the same gamma for every leaf

    def pair(self, cond: Any, null: Any) -> Any:
        """The steered output from the conditional and the null output."""
        return self._walk(cond, null, None)

    def halves(self, out: Any, b: int) -> Any:
        """The steered output from ONE output of batch 2B whose first B rows are cond, the rest null.

        Builds only the steered result (no intermediate cond / null distributions): the fast path.
        """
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

    def _lin(self, c: torch.Tensor, n: torch.Tensor | None, b: int | None, categorical=False, rescale=None):
        if b is not None:
            c, n = _halves(c, b)
        g = self.gamma if self._plain else self._gamma_for(c, categorical)
        return linear(c, n, g, self.formulation, self.rescale if rescale is None else rescale)

    def _walk(self, c: Any, n: Any, b: int | None) -> Any:
        if isinstance(c, torch.Tensor):
            if c.is_floating_point():
                return self._lin(c, n, b)
            return c if b is None else _halves(c, b)[0]
        if isinstance(c, Distribution):
            return self._distribution(c, n, b)
        if isinstance(c, Mapping):
            return type(c)({k: self._walk(v, None if n is None else n[k], b) for k, v in c.items()})
        if isinstance(c, tuple | list):
            others = n if n is not None else [None] * len(c)
            items = [self._walk(v, w, b) for v, w in zip(c, others, strict=True)]
            if isinstance(c, list):
                return items
            return type(c)(*items) if hasattr(c, "_fields") else tuple(items)
        if b is not None:
            raise TypeError(f"cannot split an output of type {type(c).__name__}")
        return c

    def _distribution(self, c: Distribution, n: Distribution | None, b: int | None) -> Distribution:
        def part(name):
            return None if n is None else getattr(n, name)

        if isinstance(c, Normal):
            loc = self._lin(c.loc, part("loc"), b)
            if self.log_std:
                scale = self._lin(c.scale.log(), None if n is None else n.scale.log(), b, rescale=0.0).exp()
            else:
                scale = c.scale if b is None else _halves(c.scale, b)[0]
            if type(c) is Normal:
                return _rebuilt(c, loc.shape, loc=loc, scale=scale)
            return Normal(loc, scale, validate_args=False)
        if isinstance(c, Independent):
            base = self._distribution(c.base_dist, part("base_dist"), b)
            k = c.reinterpreted_batch_ndims
            if type(c) is Independent:
                return _rebuilt(c, base.batch_shape[: len(base.batch_shape) - k], base_dist=base)
            return Independent(base, k, validate_args=False)
        if isinstance(c, TransformedDistribution):
            base = self._distribution(c.base_dist, part("base_dist"), b)
            return TransformedDistribution(base, c.transforms, validate_args=False)
        if isinstance(c, Categorical):
            logits = self._lin(c.logits, part("logits"), b, categorical=True, rescale=0.0)
            return Categorical(logits=logits, validate_args=False)
        raise TypeError(
            f"cannot steer a {type(c).__name__}; supported: Normal, Independent, Categorical, TransformedDistribution"
        )


def _halves(x: torch.Tensor, b: int) -> tuple[torch.Tensor, torch.Tensor]:
    if x.dim() == 0 or x.shape[0] != 2 * b:
        raise TypeError(f"output of shape {tuple(x.shape)} has no batch of {2 * b}")
    return x[:b], x[b:]


def _rebuilt(dist: Distribution, batch_shape: torch.Size, **params: Any) -> Distribution:
    """A copy of a Normal or Independent with new parameters, without ``__init__``: built as
    torch's own ``expand`` builds one, since ``__init__``'s broadcasting and argument checks cost
    more than the steering arithmetic at batch 1. Only for those exact types, which hold nothing
    but their parameters and shapes; the new parameters already have matching shapes."""
    new = object.__new__(type(dist))
    new.__dict__.update(dist.__dict__)
    new.__dict__.update(params)
    new._batch_shape = batch_shape
    new._validate_args = False
    return new


def first_tensor(x: Any) -> torch.Tensor | None:
    """The first floating tensor in an output (a distribution's mean or logits), for diagnostics."""
    if isinstance(x, torch.Tensor):
        return x if x.is_floating_point() else None
    if isinstance(x, Independent | TransformedDistribution):
        return first_tensor(x.base_dist)
    if isinstance(x, Normal):
        return x.loc
    if isinstance(x, Categorical):
        return x.logits
    if isinstance(x, Mapping):
        x = list(x.values())
    if isinstance(x, list | tuple):
        for v in x:
            t = first_tensor(v)
            if t is not None:
                return t
    return None


def split(out: Any, b: int) -> tuple[Any, Any]:
    """Split a batched output of 2B rows into its first and second B rows.

    The halves of a distribution are rebuilt without argument validation: the whole was valid.
    """
    if isinstance(out, torch.Tensor):
        return _halves(out, b)
    if isinstance(out, Independent):
        c, n = split(out.base_dist, b)
        k = out.reinterpreted_batch_ndims
        return Independent(c, k, validate_args=False), Independent(n, k, validate_args=False)
    if isinstance(out, TransformedDistribution):
        c, n = split(out.base_dist, b)
        t = out.transforms
        return TransformedDistribution(c, t, validate_args=False), TransformedDistribution(n, t, validate_args=False)
    if isinstance(out, Normal):
        (lc, ln), (sc, sn) = split(out.loc, b), split(out.scale, b)
        return Normal(lc, sc, validate_args=False), Normal(ln, sn, validate_args=False)
    if isinstance(out, Categorical):
        c, n = split(out.logits, b)
        return Categorical(logits=c, validate_args=False), Categorical(logits=n, validate_args=False)
    if isinstance(out, Mapping):
        pairs = {k: split(v, b) for k, v in out.items()}
        return type(out)({k: p[0] for k, p in pairs.items()}), type(out)({k: p[1] for k, p in pairs.items()})
    if isinstance(out, tuple | list):
        pairs = [split(v, b) for v in out]
        first, second = [p[0] for p in pairs], [p[1] for p in pairs]
        if hasattr(out, "_fields"):
            return type(out)(*first), type(out)(*second)
        return type(out)(first), type(out)(second)
    raise TypeError(f"cannot split an output of type {type(out).__name__}")
