"""``rss_gym.expert(env)``: the scripted expert of any rss-gym env."""

from __future__ import annotations

import gymnasium as gym


def expert(env: gym.Env, noise: float = 0.0, seed: int | None = None):
    """A scripted expert for ``env`` (wrapped or not), with ``.reset()`` and ``.act(obs) -> action``.

    ``noise`` adds Gaussian noise of that scale to the expert's motion commands, for diverse
    demonstrations; ``seed`` seeds it.
    """
    from rss_gym.envs.tabletop.env import TabletopEnv
    from rss_gym.envs.tabletop.expert import TabletopExpert

    base = env.unwrapped
    if isinstance(base, TabletopEnv):
        return TabletopExpert(base, noise=noise, seed=seed)
    name = type(base).__name__
    if name == "MetaWorldMT10LangEnv":
        from rss_gym.envs.metaworld.env import MetaWorldExpert

        return MetaWorldExpert(base, noise=noise, seed=seed)
    if name == "FetchLangEnv":
        from rss_gym.envs.fetch.expert import FetchExpert

        return FetchExpert(base.core, noise=noise, seed=seed)
    raise TypeError(
        f"no scripted expert for {name}; experts exist for: TabletopEnv, Fetch Reach / Push / PickAndPlace, Meta-World MT10"
    )
