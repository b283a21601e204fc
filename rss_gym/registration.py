"""Registers the rss-gym env ids with Gymnasium."""

from __future__ import annotations

import gymnasium as gym

from rss_gym.tasks import suite, suites

FETCH = ("FetchReach", "FetchPush", "FetchPickAndPlace", "FetchSlide")
# LIBERO's suites (optional extra: rss_gym/envs/libero, imported only when one is made): id and
# step limit, the policy steps after the 10 wait steps done in reset. 220 / 280 / 300 / 520 are
# openpi's and OpenVLA's LIBERO evaluations (each over its suite's longest training demonstration:
# 193, 254, 270, 505 steps); LIBERO-90's 400 is openpi's and LeRobot's (longest demonstration 373).
LIBERO_SUITES = {
    "libero_spatial": ("rss_gym/LiberoSpatial-v0", 220),
    "libero_object": ("rss_gym/LiberoObject-v0", 280),
    "libero_goal": ("rss_gym/LiberoGoal-v0", 300),
    "libero_10": ("rss_gym/Libero10-v0", 520),
    "libero_90": ("rss_gym/Libero90-v0", 400),
}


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
    for name, (env_id, limit) in LIBERO_SUITES.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="rss_gym.envs.libero.env:LiberoEnv",
                kwargs={"suite": name},
                max_episode_steps=limit,
            )
