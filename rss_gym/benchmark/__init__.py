"""The benchmark: the paper's robustness experiments for any policy, resumable, local or on Ray."""

from rss_gym.benchmark.config import BenchmarkConfig, load_config
from rss_gym.benchmark.eval_run import EvalRun, run_eval
from rss_gym.benchmark.pipeline import run_benchmark
from rss_gym.evaluation.labels import PERTURBATION_LABELS

__all__ = ["PERTURBATION_LABELS", "BenchmarkConfig", "EvalRun", "load_config", "run_benchmark", "run_eval"]
