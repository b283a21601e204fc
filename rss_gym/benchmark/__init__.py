"""The benchmark: the paper's robustness experiments for any policy, resumable, local or on Ray."""

from rss_gym.benchmark.config import PERTURBATION_LABELS, load_config
from rss_gym.benchmark.pipeline import run_benchmark

__all__ = ["PERTURBATION_LABELS", "load_config", "run_benchmark"]
