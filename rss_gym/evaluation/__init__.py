"""Evaluating policies on the suites, under instruction perturbations."""

from rss_gym.evaluation.rollouts import EpisodeResult, evaluate

__all__ = ["EpisodeResult", "evaluate"]
