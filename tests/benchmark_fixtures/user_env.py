"""A user's own env, for `rss-gym eval --env benchmark_fixtures.user_env:make` (tests/ on PYTHONPATH)."""

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rss_gym.wrappers import LanguageConditioned


class Point(gym.Env):
    """A point in the plane moved by the first two of four action entries; done when x > 0.5."""

    observation_space = spaces.Box(-10.0, 10.0, (2,), np.float64)
    action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.xy = self.np_random.uniform(-0.2, 0.2, 2)
        return self.xy.copy(), {}

    def step(self, action):
        self.xy = self.xy + 0.1 * np.asarray(action, dtype=np.float64)[:2]
        done = bool(self.xy[0] > 0.5)
        return self.xy.copy(), float(done), done, False, {"is_success": done}


def make():
    return LanguageConditioned(gym.wrappers.TimeLimit(Point(), 30), instruction=["move right", "go to the right"])
