"""The configs that ship with rss-gym, by name: ``rss-gym benchmark --config NAME``.

Two kinds, each the quick preset with a few keys changed: the *regimes* (``regimes/``: one action
head and null convention each, Table 1 as the quick preset runs it; see
:mod:`rss_gym.benchmark.regimes`) and the paper's *other tables* (``tables/``: Table 4, Table 6
and the denoising-steps ablation, each alone at the quick recipe's scale).
"""

from __future__ import annotations

from pathlib import Path

from rss_gym.benchmark.regimes import REGIME_DIR

TABLE_DIR = Path(__file__).with_name("tables")


def tables() -> list[str]:
    """The names of the packaged configs of the paper's other tables."""
    return sorted(p.stem for p in TABLE_DIR.glob("*.yaml"))


def packaged_configs() -> list[str]:
    """Every packaged config's name, regimes and tables."""
    return sorted(p.stem for folder in (REGIME_DIR, TABLE_DIR) for p in folder.glob("*.yaml"))


def packaged_config(name: str) -> Path:
    """The packaged config called ``name``, or an error naming every valid one."""
    for folder in (REGIME_DIR, TABLE_DIR):
        if (path := folder / f"{name}.yaml").is_file():
            return path
    raise ValueError(f"no config file or packaged config {name!r}; packaged configs: {packaged_configs()}")
