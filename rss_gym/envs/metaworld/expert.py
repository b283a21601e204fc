"""The Meta-World MT10 language env's expert: Meta-World's own scripted policies."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from rss_gym.envs.scripted_expert import ScriptedExpert

if TYPE_CHECKING:
    from rss_gym.envs.metaworld.env import MetaWorldMT10LangEnv


class MetaWorldExpert(ScriptedExpert):
    """Meta-World's own scripted policy for the current task."""

    def __init__(self, env: MetaWorldMT10LangEnv, noise: float = 0.0, seed: int | None = None):
        self.env = env
        self._policies: dict[str, Any] = {}  # Meta-World's policies are stateless: one per task
        super().__init__(noise, seed)

    def act(self, obs) -> np.ndarray:
        from metaworld.policies import ENV_POLICY_MAP

        name = self.env.task_name
        if name not in self._policies:
            self._policies[name] = ENV_POLICY_MAP[name]()
        state = np.array(obs["state"], dtype=np.float64)
        state[-3:] = self.env.sawyer()._target_pos  # the goal, as the scripted policies expect it
        return self.noisy(np.asarray(self._policies[name].get_action(state), dtype=np.float32))
