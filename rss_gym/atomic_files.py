"""Writing a file atomically (a temporary file beside it, then a rename), with the permissions the
user's umask gives a new file, and refusing to replace an output unless told to.

``tempfile.mkstemp`` creates its file 0600 whatever the umask says; a demonstration file or a
checkpoint written that way is unreadable to the rest of a shared cluster, so every writer of the
library goes through :func:`atomic_path`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


def umask_mode() -> int:
    """The mode a new regular file gets under the current umask (0644 under umask 022)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path beside ``path`` to write into; on success it replaces ``path`` (with the
    umask's permissions), on an error it is removed and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, umask_mode())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically: a reader sees the old file or the new one, never half."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def refuse_existing(path: str | Path, overwrite: bool, flag: str = "--overwrite") -> None:
    """Raise ``FileExistsError`` naming ``path`` if it exists and ``overwrite`` is false."""
    if Path(path).exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass {flag} to replace it, or choose another path")
