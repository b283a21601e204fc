"""The one walk over a policy's inputs and outputs that steering needs.

A tree is a container of trees or a leaf. Containers are mappings (their type kept), lists,
tuples and namedtuples, and the torch distributions steering combines (``Normal``,
``Categorical``, ``Independent``, ``TransformedDistribution``), whose children are their
parameters, named in a leaf's path by :class:`Param`. Everything else is a leaf: torch tensors
and numpy arrays alike, and any other value, for the function applied to decide about (steering's
combination refuses what it cannot combine; doubling a batch passes a scalar argument on as it is).

Every structural operation of steering is one of the two functions here: :func:`tree_map` (split
a batch of 2B, combine cond and null, double the inputs) and :func:`leaves` (the first floating
output, its batch size).

>>> import numpy as np, torch
>>> tree_map(lambda path, x: x * 2, {"actions": np.ones(2), "extra": (torch.ones(1),)})
{'actions': array([2., 2.]), 'extra': (tensor([2.]),)}
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch.distributions import Categorical, Distribution, Independent, Normal, TransformedDistribution


@dataclass(frozen=True)
class Param:
    """A distribution's parameter in a leaf's path: ``Param("loc")``, ``"scale"``, ``"logits"``, ``"base_dist"``."""

    name: str


Path = tuple[Any, ...]


def role(path: Path) -> str | None:
    """The distribution parameter a leaf is (``"loc"``, ``"scale"``, ``"logits"``), or None."""
    return path[-1].name if path and type(path[-1]) is Param else None


def is_floating(x: Any) -> bool:
    """Whether ``x`` is a floating torch tensor or numpy array."""
    if isinstance(x, torch.Tensor):
        return x.is_floating_point()
    return isinstance(x, np.ndarray) and np.issubdtype(x.dtype, np.floating)


def _node(x: Any) -> tuple[list, list, Callable[[list], Any]] | None:
    """``(keys, children, rebuild)`` of a container, None for a leaf."""
    if isinstance(x, Mapping):
        keys = list(x)
        if type(x) is dict:
            return keys, [x[k] for k in keys], lambda v: dict(zip(keys, v, strict=True))
        return keys, [x[k] for k in keys], lambda v: type(x)(dict(zip(keys, v, strict=True)))
    if isinstance(x, list):
        return list(range(len(x))), x, list
    if isinstance(x, tuple):
        rebuild = (lambda v: type(x)(*v)) if hasattr(x, "_fields") else tuple
        return list(range(len(x))), list(x), rebuild
    if isinstance(x, Distribution):
        return _distribution_node(x)
    return None


def _distribution_node(d: Distribution) -> tuple[list, list, Callable[[list], Any]] | None:
    if isinstance(d, Independent):
        k = d.reinterpreted_batch_ndims

        def independent(v: list) -> Independent:
            (base,) = v
            if type(d) is Independent:
                return rebuilt(d, base.batch_shape[: len(base.batch_shape) - k], base_dist=base)
            return Independent(base, k, validate_args=False)

        return [Param("base_dist")], [d.base_dist], independent
    if isinstance(d, TransformedDistribution):
        return (
            [Param("base_dist")],
            [d.base_dist],
            lambda v: TransformedDistribution(v[0], d.transforms, validate_args=False),
        )
    if isinstance(d, Normal):

        def normal(v: list) -> Normal:
            loc, scale = v
            return rebuilt(d, loc.shape, loc=loc, scale=scale) if type(d) is Normal else Normal(loc, scale, False)

        return [Param("loc"), Param("scale")], [d.loc, d.scale], normal
    if isinstance(d, Categorical):
        return [Param("logits")], [d.logits], lambda v: Categorical(logits=v[0], validate_args=False)
    return None  # a distribution steering cannot take apart: a leaf, for the function to refuse


def tree_map(
    fn: Callable[..., Any], tree: Any, *others: Any, is_leaf: Callable[[Any], bool] | None = None, path: Path = ()
) -> Any:
    """``tree`` with every leaf replaced by ``fn(path, leaf, *other_leaves)``; ``others`` are trees
    of the same structure (a ``ValueError`` names where they differ). ``is_leaf`` marks more leaves."""
    if (type(tree) is torch.Tensor or type(tree) is np.ndarray) or (is_leaf is not None and is_leaf(tree)):
        return fn(path, tree, *others)
    node = _node(tree)
    if node is None:
        return fn(path, tree, *others)
    keys, children, rebuild = node
    if not others:  # one tree: the split and the steered halves of one output, every call
        return rebuild(
            [tree_map(fn, child, is_leaf=is_leaf, path=(*path, key)) for key, child in zip(keys, children, strict=True)]
        )
    rest = [_children_like(o, tree, keys, path) for o in others]
    return rebuild(
        [
            tree_map(fn, child, *(r[i] for r in rest), is_leaf=is_leaf, path=(*path, key))
            for i, (key, child) in enumerate(zip(keys, children, strict=True))
        ]
    )


def _children_like(other: Any, tree: Any, keys: list, path: Path) -> list:
    node = _node(other)
    if node is None or type(other) is not type(tree) or node[0] != keys:
        got = type(other).__name__ if node is None else f"{type(other).__name__} with {node[0]}"
        where = "/".join(str(getattr(p, "name", p)) for p in path) or "the top"
        raise ValueError(
            f"the two outputs differ in structure at {where}: {type(tree).__name__} with {keys} against {got}"
        )
    return node[1]


def leaves(tree: Any, path: Path = ()) -> Iterator[tuple[Path, Any]]:
    """``(path, leaf)`` of every leaf of ``tree``, in order."""
    node = None if type(tree) is torch.Tensor or type(tree) is np.ndarray else _node(tree)
    if node is None:
        yield path, tree
        return
    for key, child in zip(node[0], node[1], strict=True):
        yield from leaves(child, (*path, key))


def first_floating(tree: Any) -> torch.Tensor | None:
    """The first floating leaf of ``tree`` as a torch tensor (a numpy array's shares its memory):
    a distribution's mean or logits, a sampler's velocity, a server's actions; None without one."""
    if type(tree) is torch.Tensor:  # the common output, without the walk
        return tree if tree.is_floating_point() else None
    for _, x in leaves(tree):
        if is_floating(x):
            return torch.from_numpy(np.ascontiguousarray(x)) if isinstance(x, np.ndarray) else x
    return None


def rebuilt(dist: Distribution, batch_shape: torch.Size, **params: Any) -> Distribution:
    """A copy of a Normal or Independent with new parameters, without ``__init__``: built as
    torch's own ``expand`` builds one, since ``__init__``'s broadcasting and argument checks cost
    more than the steering arithmetic at batch 1. Only for those exact types, which hold nothing
    but their parameters and shapes; the new parameters must already have matching shapes."""
    new = object.__new__(type(dist))
    new.__dict__.update(dist.__dict__)
    new.__dict__.update(params)
    new._batch_shape = batch_shape
    new._validate_args = False
    return new
