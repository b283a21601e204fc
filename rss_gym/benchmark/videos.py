"""Side-by-side videos of one episode run twice: the policy unsteered (left) and steered (right)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from rss_gym.evaluation.rollouts import ActFn, Episode
from rss_gym.tasks import suite as get_suite
from rss_gym.video import VideoWriter, caption
from rss_gym.wrappers import InstructionNoise


def record(act: ActFn, spec: Episode, size: int = 256) -> tuple[list[np.ndarray], bool, str]:
    """Frames of one episode (the same reset as in the benchmark), its success and its instruction;
    ``act`` as the lockstep runner takes it (actions or chunks, with or without measures)."""
    env = InstructionNoise(
        gym.make(get_suite(spec.suite).env_id, render_mode="rgb_array", render_size=(size, size)), spec.perturbation
    )
    obs, info = env.reset(seed=spec.seed, options={"task": spec.task, "init_state": spec.init_state})
    frames, done, success, queue = [env.render()], False, False, []
    while not done:
        if not queue:  # as the lockstep runner: a chunk is executed before the policy is asked again
            out = act({k: (v[None] if k != "instruction" else [v]) for k, v in obs.items()})
            actions = np.asarray(out[0] if isinstance(out, tuple) else out)[0]
            queue = list(actions) if actions.ndim == 2 else [actions]
        obs, _, terminated, truncated, info = env.step(queue.pop(0))
        frames.append(env.render())
        done, success = terminated or truncated, bool(info["is_success"])
    env.close()
    return frames, success, obs["instruction"]


def side_by_side(
    path: str | Path, left: tuple[str, ActFn], right: tuple[str, ActFn], spec: Episode, size: int = 256
) -> dict:
    """Write ``path``: the episode under ``left`` and ``right`` (name, act), captioned; returns outcomes."""
    runs = [(name, *record(act, spec, size)) for name, act in (left, right)]
    length = max(len(frames) for _, frames, _, _ in runs)
    with VideoWriter(path) as video:
        for t in range(length + 12):  # hold the last frames for half a second
            panels = []
            for name, frames, success, instruction in runs:
                frame = frames[min(t, len(frames) - 1)]
                status = (" - success" if success else " - failure") if t >= len(frames) - 1 else ""
                panels.append(caption(frame, f"{name}{status}: {instruction}"))
            video.write(np.concatenate(panels, axis=1))
    return {"path": str(path), **{name: success for name, _, success, _ in runs}}
