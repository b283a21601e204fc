"""The demonstration cache: one file per collection's arguments, reused only when what the file
records of its collection (suite, episodes, noise, seed, observations and the experts' revision)
is what is asked for.

``rss-gym benchmark`` and ``examples/train_bc.py`` share it (``runs/demos/`` by default), so the
same demonstrations are collected once for both.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

from rss_gym.demos.collect import collect_demos
from rss_gym.demos.hdf5 import env_args, recorded_state_layout
from rss_gym.envs.scripted_expert import EXPERT_REVISION
from rss_gym.envs.tabletop.env import state_layout
from rss_gym.tasks import suite as get_suite


def cache_path(
    folder: str | Path, suite: str, episodes_per_task: int, noise: float, seed: int, obs_mode: str = "state",
    image_size: int = 128, env_kwargs: Mapping[str, Any] | None = None, wrist_camera: bool = False,
    expert_revision: int = EXPERT_REVISION,
) -> Path:  # fmt: skip
    """The cache's file for these collection arguments (the experts' revision in its name too; an
    env's ``env_kwargs`` by a digest of them)."""
    pixels = f"_{obs_mode.replace('+', '_')}{image_size}" if "pixels" in obs_mode else ""
    pixels += "_wrist" if pixels and wrist_camera else ""
    made = f"_env{zlib.crc32(json.dumps(env_kwargs, sort_keys=True).encode()):08x}" if env_kwargs else ""
    name = f"{suite}_{episodes_per_task}demos{pixels}{made}_noise{noise:g}_seed{seed}_expert{expert_revision}.hdf5"
    return Path(folder) / name


def check_cached(path: str | Path, layout: dict[str, slice] | None = None, **asked) -> None:
    """Raise ``ValueError`` if the demonstrations in ``path`` were collected with other arguments
    than ``asked`` (or by other experts than this rss-gym's), or with states laid out otherwise
    than ``layout`` (default: this rss-gym's Tabletop state). A file that does not record an
    argument (written before it was recorded) is known by its name for it."""
    recorded = env_args(path)
    asked = {"expert_revision": EXPERT_REVISION, **asked}
    if "pixels" not in asked.get("obs_mode", "state"):
        asked.pop("image_size", None)  # state observations do not depend on it
    differs = {k: (recorded[k], v) for k, v in asked.items() if k in recorded and recorded[k] != v}
    if differs:
        told = ", ".join(f"{k} {r!r} (asked for {a!r})" for k, (r, a) in differs.items())
        raise ValueError(f"{path} holds demonstrations collected with {told}; move it away or choose another cache")
    recorded_layout, current = recorded_state_layout(path), layout or state_layout()
    if recorded_layout is not None and recorded_layout != current:
        size = lambda lay: max(s.stop for s in lay.values())  # noqa: E731
        raise ValueError(
            f"{path} holds states of another layout ({size(recorded_layout)} entries; this rss-gym's "
            f"{'Tabletop state' if layout is None else 'state of that env'} has "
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
    env_id: str | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    wrist_camera: bool = False,
) -> Path:
    """The suite's demonstrations from the cache in ``folder``: collected there first if missing.
    ``env_id`` (with ``env_kwargs``) names another env of rss-gym's (a LIBERO suite's), whose
    demonstrations are collected as :func:`collect_demos` collects them; ``suite`` is then its name.
    A Tabletop suite's env is made with ``env_kwargs`` too (``{"object_states": False}``: the
    robot's own state, as a VLA reads it beside its cameras)."""
    wrist_camera = bool(wrist_camera and "pixels" in obs_mode)
    path, asked, layout = _collection(
        suite, folder, episodes_per_task, noise, seed, obs_mode, image_size, env_id, env_kwargs, wrist_camera
    )
    if path.exists():
        check_cached(path, layout, **asked)
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    collect_demos(
        None if env_id else suite, path, episodes_per_task, noise=noise, seed=seed, obs_mode=obs_mode,
        image_size=image_size, workers=workers, progress=progress, env_id=env_id, env_kwargs=env_kwargs,
        wrist_camera=wrist_camera,
    )  # fmt: skip
    return path


def demos_in_cache(suite: str, folder: str | Path, episodes_per_task: int, **collection) -> bool:
    """Whether :func:`cached_demos` with these arguments (its keywords but ``workers`` and
    ``progress``) would find its file in ``folder`` and collect nothing. Makes no env."""
    return _cache_file(suite, folder, episodes_per_task, **collection).exists()


def _cache_file(
    suite: str, folder: str | Path, episodes_per_task: int, noise: float = 0.1, seed: int = 0,
    obs_mode: str = "state", image_size: int = 128, env_id: str | None = None,
    env_kwargs: Mapping[str, Any] | None = None, wrist_camera: bool = False,
) -> Path:  # fmt: skip
    """The cache's file of a collection (``wrist_camera`` counts only with pixels)."""
    wrist_camera = bool(wrist_camera and "pixels" in obs_mode)
    revision = EXPERT_REVISION if env_id is None else _expert_revision(env_id)
    return cache_path(
        folder, suite, episodes_per_task, noise, seed, obs_mode, image_size, env_kwargs, wrist_camera, revision
    )


def _expert_revision(env_id: str) -> int:
    """The revision of a registered env's expert, read off its class (LIBERO's expert has its own)."""
    entry = gym.spec(env_id).entry_point
    env_class = load_env_creator(entry) if isinstance(entry, str) else entry
    return getattr(env_class, "expert_revision", EXPERT_REVISION)


def _collection(
    suite: str, folder: str | Path, episodes_per_task: int, noise: float, seed: int, obs_mode: str, image_size: int,
    env_id: str | None, env_kwargs: Mapping[str, Any] | None, wrist_camera: bool,
) -> tuple[Path, dict[str, Any], dict[str, slice] | None]:  # fmt: skip
    """The cache file of a collection, what its file must record of it, and its env's state layout
    (None: the Tabletop state's)."""
    path = _cache_file(
        suite, folder, episodes_per_task, noise, seed, obs_mode, image_size, env_id, env_kwargs, wrist_camera
    )
    if env_id is None:
        asked = dict(suite=suite, noise=noise, seed=seed, episodes_per_task=episodes_per_task, obs_mode=obs_mode,
                     image_size=image_size)  # fmt: skip
        if "pixels" in obs_mode:
            asked["wrist_camera"] = wrist_camera
        layout = None
        if env_kwargs:
            asked["env_kwargs"] = dict(env_kwargs)
            env = gym.make(get_suite(suite).env_id, **dict(env_kwargs))
            layout = env.unwrapped.state_layout
            env.close()
    else:
        asked = dict(env_id=env_id, noise=noise, seed=seed, episodes_per_task=episodes_per_task,
                     env_kwargs=dict(env_kwargs or {}), expert_revision=_expert_revision(env_id))  # fmt: skip
        env = gym.make(env_id, **dict(env_kwargs or {}))
        layout = getattr(env.unwrapped, "state_layout", None)
        env.close()
    return path, asked, layout
