"""A torch Dataset over demonstration files: (observation, action chunk, instruction) samples."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rss_gym.demos.hdf5 import Demo, read_demos
from rss_gym.demos.heap import large_arrays_on_mmap, release_freed_memory


class DemoDataset:
    """Every step of every demo in ``path`` (a file, or several: e.g. one per suite) as a sample.

    A sample is ``{"state": float32 tensor, ["image": uint8 tensor HxWx3], "actions": (H, 4)
    float32 tensor of the next ``action_horizon`` actions (the last one repeated past the end),
    "instruction": str, "task_index": int}``; torch's default collate batches it, with the
    instructions as a list of strings.

    ``obs[key]`` holds every step of every demo, in order, as one array (what training samples
    from), and each demo's ``obs[key]`` is a view into it: the images are held once.
    """

    def __init__(
        self,
        path: str | Path | Sequence[str | Path],
        split: str | None = None,
        obs_keys: tuple[str, ...] = ("state",),
        action_horizon: int = 1,
        tasks: set[int] | None = None,
        max_per_task: int | None = None,
    ):
        if action_horizon < 1:
            raise ValueError(f"action_horizon must be >= 1, got {action_horizon}")
        paths = [path] if isinstance(path, (str, Path)) else list(path)
        with large_arrays_on_mmap():  # each demo's arrays, once copied into obs below, go back to the OS
            self.demos = [
                d for p in paths for d in read_demos(p, split, obs_keys) if tasks is None or d.task_index in tasks
            ]
            if max_per_task is not None:  # the first demos of each task, e.g. for few-shot adaptation
                counts: dict[str, int] = {}
                kept = []
                for d in self.demos:
                    counts[d.task_id] = counts.get(d.task_id, 0) + 1
                    if counts[d.task_id] <= max_per_task:
                        kept.append(d)
                self.demos = kept
            if not self.demos:
                raise ValueError(f"no demos in {path} for split={split!r}, tasks={tasks}")
            self.obs_keys, self.horizon = obs_keys, action_horizon
            self.obs = {k: _stack(self.demos, k) for k in obs_keys}
            release_freed_memory()
        self.index = np.array([(i, t) for i, d in enumerate(self.demos) for t in range(len(d.actions))])

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        import torch

        d_i, t = self.index[i]
        demo = self.demos[d_i]
        steps = np.minimum(np.arange(t, t + self.horizon), len(demo.actions) - 1)
        sample = {k: torch.as_tensor(demo.obs[k][t]) for k in self.obs_keys}
        sample["actions"] = torch.as_tensor(demo.actions[steps])
        sample["instruction"] = demo.instruction
        sample["task_index"] = demo.task_index
        return sample


def _stack(demos: list[Demo], key: str) -> np.ndarray:
    """``key``'s steps of every demo as one array; each demo's ``obs[key]`` becomes a view into it
    (its own array, freed as the next is copied, so the stacking needs little more than the result)."""
    first = demos[0].obs[key]
    out = np.empty((sum(len(d.obs[key]) for d in demos), *first.shape[1:]), dtype=first.dtype)
    start = 0
    for d in demos:
        stop = start + len(d.obs[key])
        out[start:stop] = d.obs[key]
        d.obs[key] = out[start:stop]
        start = stop
    return out


def demo_loader(path: str | Path, batch_size: int = 256, shuffle: bool = True, seed: int = 0, **dataset_kwargs):
    """A ``torch.utils.data.DataLoader`` over :class:`DemoDataset` (seeded shuffling)."""
    import torch

    ds = DemoDataset(path, **dataset_kwargs)
    gen = torch.Generator().manual_seed(seed)
    return torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=shuffle, generator=gen)
