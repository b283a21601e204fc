"""A user's torch module that answers numpy, for `rss-gym eval --policy benchmark_fixtures.numpy_policy:make`.

Its action is a function of the instruction alone, in exact binary fractions, so that a test can
compute the steered actions by hand to the bit: x = 1/16 per word (at most 4), y = 1/16 always,
z = 1/8 when the instruction names "left" or "right". :func:`run_eval` runs `rss-gym eval` on it
and :func:`executed_digest` is what a row's action digest must be.
"""

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

TESTS = Path(__file__).resolve().parents[1]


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


def run_eval(out: Path, *args: str, timeout: float = 900) -> None:
    """`rss-gym eval` of this policy with ``args`` into ``out``, one process, on the CPU."""
    command = [sys.executable, "-m", "rss_gym.cli", "eval", "--policy", "benchmark_fixtures.numpy_policy:make"]
    command += [*args, "--episodes", "1", "--workers", "1", "--device", "cpu", "--out", str(out)]
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(TESTS)}
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stdout + done.stderr


def executed_digest(instruction: str, gamma: float, steps: int) -> str:
    """The action digest of an episode of this policy: ``steps`` times null + gamma (cond - null)."""
    null, cond = action_of(""), action_of(instruction)
    action = np.clip(null + gamma * (cond - null) if gamma != 1.0 else cond, -1, 1).astype(np.float32)
    h = hashlib.sha256()
    for _ in range(steps):
        h.update(action.tobytes())
    return h.hexdigest()[:16]
