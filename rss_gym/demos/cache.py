"""The demonstration cache: one file per collection's arguments, reused only when what the file
records of its collection (suite, episodes, noise, seed, observations and the experts' revision)
is what is asked for.

``rss-gym benchmark`` and ``examples/train_bc.py`` share it (``runs/demos/`` by default), so the
same demonstrations are collected once for both.
"""

from __future__ import annotations

from pathlib import Path

from rss_gym.demos.collect import collect_demos
from rss_gym.demos.hdf5 import env_args, recorded_state_layout
from rss_gym.envs.scripted_expert import EXPERT_REVISION
from rss_gym.envs.tabletop.env import state_layout


def cache_path(
    folder: str | Path, suite: str, episodes_per_task: int, noise: float, seed: int, obs_mode: str = "state",
    image_size: int = 128,
) -> Path:  # fmt: skip
    """The cache's file for these collection arguments (the experts' revision in its name too)."""
    pixels = f"_{obs_mode.replace('+', '_')}{image_size}" if "pixels" in obs_mode else ""
    name = f"{suite}_{episodes_per_task}demos{pixels}_noise{noise:g}_seed{seed}_expert{EXPERT_REVISION}.hdf5"
    return Path(folder) / name


def check_cached(path: str | Path, **asked) -> None:
    """Raise ``ValueError`` if the demonstrations in ``path`` were collected with other arguments
    than ``asked`` (or by other experts than this rss-gym's), or with states laid out otherwise
    than this rss-gym's Tabletop state. A file that does not record an argument (written before
    it was recorded) is known by its name for it."""
    recorded = env_args(path)
    asked = {**asked, "expert_revision": EXPERT_REVISION}
    if "pixels" not in asked.get("obs_mode", "state"):
        asked.pop("image_size", None)  # state observations do not depend on it
    differs = {k: (recorded[k], v) for k, v in asked.items() if k in recorded and recorded[k] != v}
    if differs:
        told = ", ".join(f"{k} {r!r} (asked for {a!r})" for k, (r, a) in differs.items())
        raise ValueError(f"{path} holds demonstrations collected with {told}; move it away or choose another cache")
    layout, current = recorded_state_layout(path), state_layout()
    if layout is not None and layout != current:
        size = lambda lay: max(s.stop for s in lay.values())  # noqa: E731
        raise ValueError(
            f"{path} holds states of another layout ({size(layout)} entries; this rss-gym's Tabletop state has "
            f"{size(current)}: another version of rss-gym wrote it); move it away or choose another cache"
        )


def cached_demos(
    suite: str,
    folder: str | Path,
    episodes_per_task: int,
    noise: float = 0.1,
    seed: int = 0,
    obs_mode: str = "state",
    image_size: int = 128,
    workers: int | None = None,
    progress: bool = True,
) -> Path:
    """The suite's demonstrations from the cache in ``folder``: collected there first if missing."""
    path = cache_path(folder, suite, episodes_per_task, noise, seed, obs_mode, image_size)
    asked = dict(suite=suite, noise=noise, seed=seed, episodes_per_task=episodes_per_task, obs_mode=obs_mode,
                 image_size=image_size)  # fmt: skip
    if path.exists():
        check_cached(path, **asked)
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    collect_demos(
        suite, path, episodes_per_task, noise=noise, seed=seed, obs_mode=obs_mode, image_size=image_size,
        workers=workers, progress=progress,
    )  # fmt: skip
    return path
