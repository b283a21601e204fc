"""Objects named ``module:attr`` on the command line: a user's policy or env factory."""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any


def _import_from_current_folder() -> None:
    """Let ``module:attr`` name a module of the current folder, as ``python -m`` does (a
    console script such as ``rss-gym`` puts only its own folder on ``sys.path``)."""
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)


def import_attr(spec: str, what: str) -> Any:
    """The object ``module:attr`` names; ``what`` (e.g. ``"policy"``) says what it is for, in the errors."""
    module, sep, attr = spec.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"{what} {spec!r} is not of the form module:attr")
    _import_from_current_folder()
    try:
        return getattr(importlib.import_module(module), attr)
    except ImportError as e:
        raise ValueError(
            f"cannot import {module!r} for the {what} {spec!r}: {e} (looked in the current folder "
            f"{os.getcwd()} and on sys.path; put the module there or on PYTHONPATH)"
        ) from None
    except AttributeError:
        raise ValueError(f"module {module!r} has no {attr!r} (the {what} {spec!r})") from None
