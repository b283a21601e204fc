"""An env made of another env and wrappers around it, registered as one env class.

Registering a factory that returns a wrapper chain confuses Gymnasium's spec bookkeeping (it
would record our inner wrappers as if the user had added them); an Env that owns the chain
does not.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym


class ComposedEnv(gym.Env):
    """Delegates to ``chain`` (wrappers over ``core``); ``core`` is the third-party env itself."""

    def __init__(self, chain: gym.Env, core: gym.Env):
        self.chain, self.core = chain, core
        self.observation_space, self.action_space = chain.observation_space, chain.action_space
        self.metadata = {**type(self).metadata, **getattr(core, "metadata", {})}
        self.render_mode = getattr(core, "render_mode", None)

    @property
    def task_description(self) -> str:
        """The current episode's instruction, as a string."""
        return self.chain.get_wrapper_attr("task_description")

    @property
    def task_names(self) -> list[str]:
        """The tasks ``reset(options={"task": i})`` chooses from."""
        return self.chain.get_wrapper_attr("task_names")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        return self.chain.reset(seed=seed, options=options)

    def step(self, action):
        return self.chain.step(action)

    def render(self):
        return self.chain.render()

    def close(self):
        self.chain.close()
