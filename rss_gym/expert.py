"""``rss_gym.expert(env)``: the scripted expert of any rss-gym env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class ScriptedExpert:
    """What every scripted expert shares: a seeded ``reset`` and DART-style motion noise.

    Subclasses implement ``restart()`` (start the task over) and ``act(obs)``, ending it with
    ``return self.noisy(action)``.
    """

    def __init__(self, noise: float = 0.0, seed: int | None = None):
        self.noise = float(noise)
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.restart()

    def restart(self) -> None:
        """Start the task over."""

    def noisy(self, action: np.ndarray) -> np.ndarray:
        """The action to send: Gaussian noise of scale ``noise`` on the three motion dimensions.

        The noise widens the states the demonstrations visit, while ``clean_action`` keeps the
        expert's own command there, which is what a cloned policy should learn.
        """
        self.clean_action = np.clip(action, -1.0, 1.0).astype(np.float32)
        if self.noise > 0:
            action = np.array(action)
            action[:3] += self.rng.normal(0.0, self.noise, 3)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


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
