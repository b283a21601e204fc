"""The observation space of an instruction, shared by every language-conditioned env of rss-gym."""

from __future__ import annotations

import string
import unicodedata
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import shared_memory as _shm

#: Letters, digits, punctuation (which holds the ``<``, ``>`` and ``_`` of ``<MASK>``) and space.
INSTRUCTION_CHARSET = string.ascii_letters + string.digits + string.punctuation + " "
INSTRUCTION_MAX_LENGTH = 512


class InstructionText(spaces.Text):
    """``spaces.Text`` over :data:`INSTRUCTION_CHARSET` that survives async vector envs.

    Gymnasium's shared-memory reader decodes a Text observation once, when the vector env is
    built, so every later step returned the first text. This space's reader returns a view that
    decodes the shared buffer whenever it is read or copied.
    """

    def __init__(
        self,
        max_length: int = INSTRUCTION_MAX_LENGTH,
        *,
        min_length: int = 0,
        charset: str = INSTRUCTION_CHARSET,
        seed: Any = None,
    ):
        super().__init__(max_length, min_length=min_length, charset=charset, seed=seed)


def instruction_space(max_length: int = INSTRUCTION_MAX_LENGTH) -> InstructionText:
    """The ``"instruction"`` observation space."""
    return InstructionText(max_length)


def sanitize(text: str, charset: str = INSTRUCTION_CHARSET, max_length: int = INSTRUCTION_MAX_LENGTH) -> str:
    """``text`` as an instruction: folded to ASCII ("plaît" -> "plait"), whitespace collapsed, cut to
    the charset and to ``max_length``. The one folding of every path (envs, perturbations, teachers)."""
    text = unicodedata.normalize("NFKD", str(text))
    allowed = set(charset)
    out = " ".join("".join(c if c in allowed else (" " if c.isspace() else "") for c in text).split())
    return out[:max_length].rstrip() if len(out) > max_length else out


def sanitize_instruction(text: str, space: spaces.Text) -> str:
    """``text`` folded into ``space`` (its charset and max length): see :func:`sanitize`."""
    return sanitize(text, "".join(sorted(space.character_set)), space.max_length)


class _SharedTextView:
    """A tuple-like view of n texts held in a shared int32 buffer, decoded on each read."""

    def __init__(self, space: spaces.Text, buffer: Any, n: int):
        self._space, self._buffer, self._n = space, buffer, n

    def _decode(self) -> tuple[str, ...]:
        data = np.frombuffer(self._buffer.get_obj(), dtype=np.int32).reshape(self._n, self._space.max_length)
        chars, k = self._space.character_list, len(self._space.character_set)
        return tuple("".join(chars[v] for v in row if v < k) for row in data)

    def __getitem__(self, i):
        return self._decode()[i]

    def __len__(self) -> int:
        return self._n

    def __iter__(self):
        return iter(self._decode())

    def __eq__(self, other) -> bool:
        return self._decode() == tuple(other)

    def __repr__(self) -> str:
        return repr(self._decode())

    def __deepcopy__(self, memo) -> tuple[str, ...]:
        return self._decode()


@_shm.read_from_shared_memory.register(InstructionText)
def _read_instruction_from_shared_memory(space: InstructionText, shared_memory: Any, n: int = 1):
    return _SharedTextView(space, shared_memory, n)
