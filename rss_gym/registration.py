"""Registers the rss-gym env ids with Gymnasium."""

from __future__ import annotations

import gymnasium as gym

from rss_gym.tasks import suite, suites

FETCH = ("FetchReach", "FetchPush", "FetchPickAndPlace", "FetchSlide")


def register_envs() -> None:
    """Register the Tabletop suites and the language versions of existing benchmarks (idempotent)."""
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
    for base in FETCH:
        env_id = f"rss_gym/{base}Lang-v0"
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="rss_gym.envs.fetch.env:FetchLangEnv",
                kwargs={"base": base},
                max_episode_steps=50,
            )
    if "rss_gym/FrankaKitchenLang-v0" not in gym.registry:
        gym.register(
            id="rss_gym/FrankaKitchenLang-v0",
            entry_point="rss_gym.envs.kitchen.env:KitchenLangEnv",
            max_episode_steps=280,
        )
    if "rss_gym/MetaWorldMT10Lang-v0" not in gym.registry:
        gym.register(
            id="rss_gym/MetaWorldMT10Lang-v0",
            entry_point="rss_gym.envs.metaworld.env:MetaWorldMT10LangEnv",
            max_episode_steps=500,
        )
