"""Combining a policy's conditional and null outputs: ``null + gamma * (cond - null)``.

Works on tensors, nested dicts / tuples / lists of tensors, and torch distributions: a Normal
or Independent(Normal) by its mean (pre-squash for a TransformedDistribution), keeping the
conditional scale unless ``log_std`` asks to combine log-scales; a Categorical by its
log-probabilities. Anything else is returned as the conditional output.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import torch
from torch.distributions import Categorical, Distribution, Independent, Normal, TransformedDistribution

FORMULATIONS = ("null", "cond")

# gamma_for(x, category_dim) -> a gamma broadcastable to x
GammaFn = Callable[[torch.Tensor, bool], torch.Tensor | float]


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


def _steer_tree(
    cond: Any, null: Any, b: int | None, gamma_for: GammaFn, formulation: str, rescale: float, log_std: bool
) -> Any:
    """Walk an output and build the steered one; with ``b``, ``cond`` is ONE output of batch 2B
    whose first B rows are cond and the rest null (``null`` is then unused)."""

    def leaves(c: torch.Tensor, n: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        if b is None:
            return c, n
        if c.dim() == 0 or c.shape[0] != 2 * b:
            raise TypeError(f"output of shape {tuple(c.shape)} has no batch of {2 * b}")
        return c[:b], c[b:]

    def lin(c, n, categorical: bool = False, rescale_: float = rescale) -> torch.Tensor:
        c, n = leaves(c, n)
        return linear(c, n, gamma_for(c, categorical), formulation, rescale_)

    def part(n, name):
        return None if n is None else getattr(n, name)

    def rec(c, n):
        if isinstance(c, torch.Tensor):
            return lin(c, n) if c.is_floating_point() else leaves(c, n)[0]
        if isinstance(c, Independent):
            return Independent(rec(c.base_dist, part(n, "base_dist")), c.reinterpreted_batch_ndims, validate_args=False)
        if isinstance(c, TransformedDistribution):
            return TransformedDistribution(rec(c.base_dist, part(n, "base_dist")), c.transforms, validate_args=False)
        if isinstance(c, Normal):
            if log_std:
                scale = lin(c.scale.log(), None if n is None else n.scale.log(), rescale_=0.0).exp()
            else:
                scale = leaves(c.scale, part(n, "scale"))[0]
            return Normal(lin(c.loc, part(n, "loc")), scale, validate_args=False)
        if isinstance(c, Categorical):
            return Categorical(
                logits=lin(c.logits, part(n, "logits"), categorical=True, rescale_=0.0), validate_args=False
            )
        if isinstance(c, Distribution):
            raise TypeError(
                f"cannot steer a {type(c).__name__}; supported: Normal, Independent, Categorical, TransformedDistribution"
            )
        if isinstance(c, Mapping):
            return type(c)({k: rec(v, None if n is None else n[k]) for k, v in c.items()})
        if isinstance(c, tuple | list):
            items = [
                rec(v, None if n is None else w)
                for v, w in zip(c, n if n is not None else [None] * len(c), strict=True)
            ]
            if isinstance(c, list):
                return items
            return type(c)(*items) if hasattr(c, "_fields") else tuple(items)
        if b is not None:
            raise TypeError(f"cannot split an output of type {type(c).__name__}")
        return c

    return rec(cond, null)


def combine(
    cond: Any, null: Any, gamma_for: GammaFn, formulation: str = "null", rescale: float = 0.0, log_std: bool = False
) -> Any:
    """The steered output; ``gamma_for(x, is_categorical)`` gives the gamma for a leaf tensor ``x``."""
    return _steer_tree(cond, null, None, gamma_for, formulation, rescale, log_std)


def combine_halves(
    out: Any, b: int, gamma_for: GammaFn, formulation: str = "null", rescale: float = 0.0, log_std: bool = False
) -> Any:
    """Like :func:`combine`, on ONE output of batch 2B whose first B rows are cond, the rest null.

    Builds only the steered result (no intermediate cond / null distributions): the fast path.
    """
    return _steer_tree(out, None, b, gamma_for, formulation, rescale, log_std)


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
        if out.dim() == 0 or out.shape[0] != 2 * b:
            raise TypeError(f"output of shape {tuple(out.shape)} has no batch of {2 * b}")
        return out[:b], out[b:]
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
