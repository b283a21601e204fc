"""Demonstrations as a LeRobotDataset (format v3.0, lerobot 0.4), written with pyarrow.

The layout lerobot documents for its dataset v3.0::

    meta/info.json                       codebase_version, fps, features, totals, path templates
    meta/stats.json                      per feature: min, max, mean, std, count
    meta/tasks.parquet                   the task strings (the index) and their task_index
    meta/episodes/chunk-000/file-000.parquet
                                         per episode: its tasks, length, where its rows and frames are
    data/chunk-000/file-000.parquet      per frame: observation.state, action, timestamp,
                                         frame_index, episode_index, index, task_index, next.reward, next.done
    videos/observation.images.<camera>/chunk-000/file-000.mp4
                                         the camera's frames of every episode, one after the other (H.264)

Each frame's task is its demonstration's instruction, so ``LeRobotDataset(...)[i]["task"]`` is the
instruction a language-conditioned policy trains on. lerobot itself is not needed to write it.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from rss_gym.atomic_files import atomic_text
from rss_gym.demos.hdf5 import env_args, read_demos, recorded_state_layout
from rss_gym.video import VideoWriter

CODEBASE_VERSION = "v3.0"
CHUNK = "chunk-000/file-000"
ACTION_NAMES = ["dx", "dy", "dz", "gripper"]


def _stats(values: np.ndarray) -> dict:
    values = values.reshape(len(values), -1) if values.ndim > 1 else values[:, None]
    return {
        "min": values.min(0).tolist(),
        "max": values.max(0).tolist(),
        "mean": values.mean(0).tolist(),
        "std": values.std(0).tolist(),
        "count": [len(values)],
    }


def _state_names(path: Path, dim: int) -> list[str] | None:
    layout = recorded_state_layout(path)
    if layout is None:
        return None
    names = [""] * dim
    for key, entries in layout.items():
        for i in range(entries.start, entries.stop):
            names[i] = f"{key}.{i - entries.start}"
    return names


DATASET_ENTRIES = ("meta", "data", "videos")  # what an export writes under its root, and all it ever removes


def _clear_earlier_export(out: Path, overwrite: bool) -> None:
    """Make room in ``out`` for a dataset: refuse if it already holds one (or anything of that name)
    unless ``overwrite``, and then remove only an earlier dataset's own folders, nothing else of ``out``."""
    present = [out / name for name in DATASET_ENTRIES if (out / name).exists()]
    if not present:
        return
    if not overwrite:
        raise FileExistsError(
            f"{present[0]} exists; pass --overwrite to replace the LeRobotDataset in {out}, or choose another --out"
        )
    if not (out / "meta" / "info.json").is_file():
        raise FileExistsError(
            f"{present[0]} exists but {out} holds no LeRobotDataset (no meta/info.json): not removing it"
        )
    for path in present:
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()


def export_lerobot(
    demos: str | Path, out: str | Path, fps: int = 25, robot_type: str = "fetch", overwrite: bool = False
) -> dict:
    """Write the demonstrations of the HDF5 file ``demos`` as a LeRobotDataset in ``out``; returns a
    summary. ``fps`` is the envs' control rate (25 Hz for the Tabletop suites). Only ``meta/``,
    ``data/`` and ``videos/`` of ``out`` are written; an earlier dataset there is replaced only with
    ``overwrite`` (anything else in ``out`` is left alone)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError("writing a LeRobotDataset needs pyarrow: pip install 'rss-gym[lerobot]'") from e

    demos, out = Path(demos), Path(out)
    episodes = read_demos(demos)
    if not episodes:
        raise ValueError(f"{demos} holds no demonstrations")
    camera = env_args(demos).get("camera", "agentview")
    _clear_earlier_export(out, overwrite)
    (out / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    (out / "data" / "chunk-000").mkdir(parents=True)

    tasks = list(dict.fromkeys(d.instruction for d in episodes))
    task_index = {t: i for i, t in enumerate(tasks)}
    lengths = [len(d.actions) for d in episodes]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(int)
    frame_index = np.concatenate([np.arange(n) for n in lengths])
    state = np.concatenate([d.obs["state"] for d in episodes]).astype(np.float32)
    action = np.concatenate([d.actions[:, 0] if d.actions.ndim == 3 else d.actions for d in episodes])
    action = action.astype(np.float32)
    columns = {
        "observation.state": state,
        "action": action,
        "timestamp": (frame_index / fps).astype(np.float32),
        "frame_index": frame_index.astype(np.int64),
        "episode_index": np.repeat(np.arange(len(episodes)), lengths).astype(np.int64),
        "index": np.arange(len(frame_index), dtype=np.int64),
        "task_index": np.repeat([task_index[d.instruction] for d in episodes], lengths).astype(np.int64),
        "next.reward": np.concatenate([d.rewards for d in episodes]).astype(np.float32),
        "next.done": np.concatenate([d.dones for d in episodes]).astype(bool),
    }

    def arrow(values: np.ndarray) -> pa.Array:
        if values.ndim == 1:
            return pa.array(values)
        return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])

    pq.write_table(pa.table({k: arrow(v) for k, v in columns.items()}), out / "data" / f"{CHUNK}.parquet")

    features = {
        "observation.state": {
            "dtype": "float32",
            "shape": [state.shape[1]],
            "names": _state_names(demos, state.shape[1]),
        },
        "action": {"dtype": "float32", "shape": [action.shape[1]], "names": ACTION_NAMES[: action.shape[1]]},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
        "next.reward": {"dtype": "float32", "shape": [1], "names": None},
        "next.done": {"dtype": "bool", "shape": [1], "names": None},
    }
    stats = {k: _stats(v.astype(np.float64)) for k, v in columns.items()}
    episode_columns: dict[str, list] = {
        "episode_index": list(range(len(episodes))),
        "tasks": [[d.instruction] for d in episodes],
        "length": lengths,
        "data/chunk_index": [0] * len(episodes),
        "data/file_index": [0] * len(episodes),
        "dataset_from_index": starts.tolist(),
        "dataset_to_index": (starts + np.asarray(lengths)).tolist(),
        "meta/episodes/chunk_index": [0] * len(episodes),
        "meta/episodes/file_index": [0] * len(episodes),
    }
    videos = {key: f"observation.images.{name}" for key, name in (("image", camera), ("wrist_image", "wrist"))}
    for obs_key, video_key in videos.items():
        if obs_key not in episodes[0].obs:
            continue
        path = out / "videos" / video_key / f"{CHUNK}.mp4"
        with VideoWriter(path, fps=fps) as video:
            for d in episodes:
                for frame in d.obs[obs_key]:
                    video.write(frame)
        h, w = episodes[0].obs[obs_key].shape[1:3]
        features[video_key] = {
            "dtype": "video",
            "shape": [h, w, 3],
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": h + h % 2,
                "video.width": w + w % 2,
                "video.codec": "h264",
                "video.pix_fmt": "yuv420p",
                "video.is_depth_map": False,
                "video.fps": fps,
                "video.channels": 3,
                "has_audio": False,
            },
        }
        pixels = np.concatenate([d.obs[obs_key] for d in episodes]).astype(np.float64) / 255.0
        per_channel = _stats(pixels.reshape(-1, 3))
        stats[video_key] = {k: [[[v]] for v in vals] if k != "count" else vals for k, vals in per_channel.items()}
        episode_columns[f"videos/{video_key}/chunk_index"] = [0] * len(episodes)
        episode_columns[f"videos/{video_key}/file_index"] = [0] * len(episodes)
        episode_columns[f"videos/{video_key}/from_timestamp"] = (starts / fps).tolist()
        episode_columns[f"videos/{video_key}/to_timestamp"] = ((starts + np.asarray(lengths)) / fps).tolist()
    pq.write_table(pa.table(episode_columns), out / "meta" / "episodes" / f"{CHUNK}.parquet")

    # tasks.parquet: lerobot reads it with pandas, the task string as the index
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "rss-gym"},
        "pandas_version": "2.0.0",
    }
    pq.write_table(
        table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()}), out / "meta" / "tasks.parquet"
    )

    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "total_episodes": len(episodes),
        "total_frames": int(sum(lengths)),
        "total_tasks": len(tasks),
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": fps,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
        if any(v in features for v in videos.values())
        else None,
        "features": features,
    }
    atomic_text(out / "meta" / "stats.json", json.dumps(stats, indent=2) + "\n")
    atomic_text(out / "meta" / "info.json", json.dumps(info, indent=2) + "\n")  # last: it marks the dataset done
    return {"path": str(out), "episodes": len(episodes), "frames": int(sum(lengths)), "tasks": len(tasks)}
