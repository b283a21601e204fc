"""Registers the rss-gym env ids with Gymnasium."""

from __future__ import annotations

import gymnasium as gym

from rss_gym.tasks import suite, suites


def register_envs() -> None:
    """Register ``rss_gym/Tabletop{Spatial,Object,Goal,Long}-v0`` (idempotent)."""
    for name in suites():
        s = suite(name)
        if s.env_id in gym.registry:
            continue
        gym.register(
            id=s.env_id,
            entry_point="rss_gym.envs.tabletop.env:TabletopEnv",
            kwargs={"suite": name},
            max_episode_steps=s.max_episode_steps,
        )
