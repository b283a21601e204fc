"""The LeRobotDataset export, read back with `datasets` (what LeRobotDataset is built on) and PyAV."""

import json

import av
import datasets
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from rss_gym.cli import main
from rss_gym.demos import read_demos


@pytest.fixture(scope="module")
def export(camera_demos, tmp_path_factory):
    out = tmp_path_factory.mktemp("lerobot") / "ds"
    result = CliRunner().invoke(main, ["export-lerobot", str(camera_demos), "--out", str(out)])
    assert result.exit_code == 0, result.output
    return camera_demos, out


def test_info_and_the_frames_match_the_format_and_the_demos(export):
    demos, ds = export
    source = read_demos(demos)
    info = json.loads((ds / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 25
    assert info["total_episodes"] == 4 and info["total_tasks"] == 2
    assert info["total_frames"] == sum(len(d.actions) for d in source)
    frames = datasets.load_dataset("parquet", data_files=str(ds / "data/*/*.parquet"), split="train")
    assert len(frames) == info["total_frames"]
    for key, feature in info["features"].items():  # every non-video feature is a column of its shape
        if feature["dtype"] == "video":
            continue
        column = np.asarray(frames[key])
        shape = () if feature["shape"] == [1] else tuple(feature["shape"])
        assert column.shape == (len(frames), *shape), key
    assert info["features"]["observation.state"]["names"][:3] == ["grip_pos.0", "grip_pos.1", "grip_pos.2"]
    np.testing.assert_array_equal(
        np.asarray(frames["observation.state"]), np.concatenate([d.obs["state"] for d in source])
    )
    np.testing.assert_array_equal(np.asarray(frames["action"]), np.concatenate([d.actions for d in source]))
    assert np.asarray(frames["index"]).tolist() == list(range(len(frames)))
    np.testing.assert_allclose(np.asarray(frames["timestamp"]), np.asarray(frames["frame_index"]) / 25, atol=1e-6)


def test_tasks_episodes_stats_and_video(export):
    demos, ds = export
    source = read_demos(demos)
    tasks = pd.read_parquet(ds / "meta/tasks.parquet")  # as lerobot reads it: the task string is the index
    assert list(tasks.index) == ["put the red cube on the plate", "press the button"]
    assert tasks["task_index"].tolist() == [0, 1]
    frames = datasets.load_dataset("parquet", data_files=str(ds / "data/*/*.parquet"), split="train")
    per_frame = [tasks.index[i] for i in frames["task_index"]]
    assert per_frame == [d.instruction for d in source for _ in d.actions]  # each frame's task string
    episodes = datasets.load_dataset("parquet", data_files=str(ds / "meta/episodes/*/*.parquet"), split="train")
    key = "observation.images.agentview"
    assert episodes["length"] == [len(d.actions) for d in source]
    assert episodes["tasks"] == [[d.instruction] for d in source]
    assert (
        episodes["dataset_to_index"][-1] == len(frames) and episodes["dataset_from_index"][1] == episodes["length"][0]
    )
    assert episodes[f"videos/{key}/from_timestamp"][1] == pytest.approx(episodes["length"][0] / 25)
    stats = json.loads((ds / "meta/stats.json").read_text())
    assert len(stats["observation.state"]["mean"]) == 184 and stats["action"]["count"] == [len(frames)]
    assert np.asarray(stats[key]["mean"]).shape == (3, 1, 1)
    with av.open(str(ds / "videos" / key / "chunk-000/file-000.mp4")) as video:
        stream = video.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.average_rate == 25
        decoded = [f.to_ndarray(format="rgb24") for f in video.decode(stream)]
    images = np.concatenate([d.obs["image"] for d in source])
    assert len(decoded) == len(images)
    start = episodes["dataset_from_index"][2]  # the third episode's first frame, where its from_timestamp says
    assert np.abs(decoded[start].astype(int) - images[start]).mean() < 12
    info = json.loads((ds / "meta/info.json").read_text())
    assert {k for k, f in info["features"].items() if f["dtype"] == "video"} == {key, "observation.images.wrist"}
    assert (ds / "videos/observation.images.wrist/chunk-000/file-000.mp4").stat().st_size > 1000


def test_envs_give_the_task_as_a_string():
    import gymnasium as gym

    import rss_gym  # noqa: F401

    env = gym.make("rss_gym/TabletopGoal-v0", task=7)
    env.reset(seed=0)
    assert env.unwrapped.task_description == "press the button"
    vec = gym.make_vec("rss_gym/TabletopGoal-v0", num_envs=2, vectorization_mode="sync")
    vec.reset(seed=0)
    assert all(isinstance(t, str) for t in vec.call("task_description"))
    fetch = gym.make("rss_gym/FetchReachLang-v0")
    obs, _ = fetch.reset(seed=0)
    assert fetch.unwrapped.task_description == obs["instruction"]
