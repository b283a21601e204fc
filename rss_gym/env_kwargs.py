"""What an env is made with besides its obs mode (a policy's ``env_kwargs``), in a hashable form."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def frozen_env_kwargs(env_kwargs: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    """``env_kwargs`` as sorted ``(name, value)`` pairs, lists as tuples: hashable, for pool keys and
    frozen dataclasses (``dict(pairs)`` makes the env with them)."""
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in (env_kwargs or {}).items()))
