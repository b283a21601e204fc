"""Scripted-expert demonstrations: collection, the HDF5 format, and a torch loader."""

from rss_gym.demos.cache import cache_path, cached_demos, check_cached, demos_in_cache
from rss_gym.demos.collect import collect_demos
from rss_gym.demos.dataset import DemoDataset, demo_loader
from rss_gym.demos.hdf5 import Demo, env_args, read_demos, write_demos

__all__ = [
    "Demo",
    "DemoDataset",
    "cache_path",
    "cached_demos",
    "check_cached",
    "collect_demos",
    "demos_in_cache",
    "demo_loader",
    "env_args",
    "read_demos",
    "write_demos",
]
