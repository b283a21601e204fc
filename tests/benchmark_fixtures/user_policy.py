"""A policy written outside rss-gym, for `rss-gym eval --policy benchmark_fixtures.user_policy:make` (tests/ on PYTHONPATH)."""

import torch
from torch import nn


class SteerMe(nn.Module):
    """Moves along -x when the instruction says "left", along +x otherwise (deterministic)."""

    def forward(self, obs):
        b = obs["state"].shape[0]
        sign = torch.tensor([-1.0 if "left" in t else 1.0 for t in obs["instruction"]])
        out = torch.zeros(b, 4)
        out[:, 0] = 0.3 * sign
        return out


def make():
    return SteerMe()


def broken(obs):
    raise RuntimeError("this policy always fails")
