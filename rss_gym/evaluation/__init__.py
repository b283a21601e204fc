"""Evaluating policies on the suites, under instruction perturbations: episodes, lockstep rollouts,
work units and the executor that runs them, result rows, and policies named by a source string."""

from rss_gym.evaluation.execution import evaluate, execute
from rss_gym.evaluation.rollouts import Episode, EpisodeResult, episode

__all__ = ["Episode", "EpisodeResult", "episode", "evaluate", "execute"]
