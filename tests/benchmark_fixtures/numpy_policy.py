"""A user's torch module that answers numpy, for `rss-gym eval --policy benchmark_fixtures.numpy_policy:make`.

Its action is a function of the instruction alone, in exact binary fractions, so that a test can
compute the steered actions by hand to the bit: x = 1/16 per word (at most 4), y = 1/16 always,
z = 1/8 when the instruction names "left" or "right".
"""

import numpy as np
import torch
from torch import nn


def action_of(instruction: str) -> np.ndarray:
    words = min(len(instruction.split()), 4)
    side = 0.125 if ("left" in instruction or "right" in instruction) else 0.0
    return np.array([words / 16, 1 / 16, side, 0.0], dtype=np.float32)


class NumpyAnswers(nn.Module):
    def __init__(self):
        super().__init__()
        self.scale = nn.Parameter(torch.ones(()))  # a parameter, so that the module has a device

    def forward(self, obs):
        assert all(isinstance(v, torch.Tensor) for k, v in obs.items() if k != "instruction"), obs
        return {"actions": np.stack([action_of(t) for t in obs["instruction"]])}


def make():
    return NumpyAnswers()
