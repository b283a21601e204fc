"""The files that describe a run, written atomically: ``run.json``, ``config.yaml``, ``timings.json``."""

from __future__ import annotations

import contextlib
import json
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

from rss_gym.atomic_files import atomic_text

PACKAGES = ("rss-gym", "torch", "mujoco", "gymnasium", "gymnasium-robotics", "numpy", "stable-baselines3", "ray")


def versions() -> dict[str, str]:
    """The versions of Python and of the packages a run's numbers depend on."""
    out = {"python": platform.python_version()}
    for p in PACKAGES:
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[p] = metadata.version(p)
    return out


def atomic_json(path: Path, data: Any) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    atomic_text(path, json.dumps(data, indent=2) + "\n")
