"""``rss_gym.expert(env)``: the scripted expert of any rss-gym env that has one."""

from __future__ import annotations

import gymnasium as gym

from rss_gym.envs.scripted_expert import ScriptedExpert


def expert(env: gym.Env, noise: float = 0.0, seed: int | None = None) -> ScriptedExpert:
    """A scripted expert for ``env`` (wrapped or not), with ``.reset()`` and ``.act(obs) -> action``.

    ``noise`` adds Gaussian noise of that scale to the expert's motion commands, for diverse
    demonstrations; ``seed`` seeds it. The env makes it: ``env.unwrapped.make_expert(noise, seed)``.
    """
    base = env.unwrapped
    make = getattr(base, "make_expert", None)
    if make is None:
        raise TypeError(
            f"no scripted expert for {type(base).__name__}: it has no make_expert(); the envs with one are "
            "the Tabletop suites, Fetch Reach / Push / PickAndPlace, Meta-World MT10 and LIBERO's suites"
        )
    return make(noise=noise, seed=seed)
