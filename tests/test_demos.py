import h5py
import numpy as np
import torch
from click.testing import CliRunner

from rss_gym.cli import main
from rss_gym.demos import DemoDataset, collect_demos, demo_loader, read_demos


def test_collect_cli_writes_robomimic_layout(tmp_path):
    out = tmp_path / "demos.hdf5"
    result = CliRunner().invoke(
        main, ["collect", "--suite", "goal", "--episodes-per-task", "2", "--tasks", "0,7,8", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert str(out) in result.output
    with h5py.File(out) as f:
        assert sorted(f["data"].keys()) == [f"demo_{i}" for i in range(6)]
        g = f["data/demo_0"]
        n = g.attrs["num_samples"]
        assert g["obs/state"].shape == (n, 184) and g["actions"].shape == (n, 4)
        assert g["executed_actions"].shape == (n, 4) and (g["executed_actions"][()] != g["actions"][()]).any()
        assert g["rewards"].shape == (n,) and g["dones"][-1] and not g["dones"][:-1].any()
        assert g["rewards"][-1] == 1.0
        assert g.attrs["instruction"] == "put the red cube on the plate" and g.attrs["task_id"] == "goal_00"
        assert f["data"].attrs["total"] == sum(f["data"][k].attrs["num_samples"] for k in f["data"])
        assert len(f["mask/heldout"]) == 2 and len(f["mask/train"]) == 4


def test_collection_is_deterministic_across_worker_counts(tmp_path):
    a = collect_demos("spatial", tmp_path / "a.hdf5", 2, tasks=[1, 4], workers=1, progress=False)
    b = collect_demos("spatial", tmp_path / "b.hdf5", 2, tasks=[1, 4], workers=2, progress=False)
    assert a["demos"] == b["demos"] == 4
    da, db = read_demos(tmp_path / "a.hdf5"), read_demos(tmp_path / "b.hdf5")
    for x, y in zip(da, db, strict=True):
        assert x.instruction == y.instruction
        np.testing.assert_array_equal(x.actions, y.actions)
        np.testing.assert_array_equal(x.obs["state"], y.obs["state"])


def test_loader_yields_torch_batches(tmp_path):
    path = tmp_path / "d.hdf5"
    collect_demos("object", path, 1, tasks=[0, 4], workers=1, progress=False)
    ds = DemoDataset(path, action_horizon=5)
    sample = ds[len(ds) - 1]
    assert sample["actions"].shape == (5, 4)
    assert torch.equal(sample["actions"][0], sample["actions"][-1])  # padded with the last action
    batch = next(iter(demo_loader(path, batch_size=16, action_horizon=5)))
    assert batch["state"].shape == (16, 184) and batch["state"].dtype == torch.float32
    assert batch["actions"].shape == (16, 5, 4)
    assert isinstance(batch["instruction"], list) and len(batch["instruction"]) == 16
    heldout = DemoDataset(path, split="heldout")
    assert {d.task_index for d in heldout.demos} == {4}
    # every step held once: the dataset's array is the file's demos in order, each demo a view into it
    np.testing.assert_array_equal(ds.obs["state"], np.concatenate([d.obs["state"] for d in read_demos(path)]))
    assert all(np.shares_memory(d.obs["state"], ds.obs["state"]) for d in ds.demos)


def test_the_cache_reuses_a_file_only_if_its_experts_and_arguments_are_the_ones_asked_for(tmp_path):
    import json

    import pytest

    from rss_gym.demos import cached_demos
    from rss_gym.envs.scripted_expert import EXPERT_REVISION

    path = cached_demos("goal", tmp_path, 1, noise=0.1, seed=3, workers=1, progress=False)
    first = path.read_bytes()
    assert cached_demos("goal", tmp_path, 1, noise=0.1, seed=3, workers=1, progress=False) == path
    assert path.read_bytes() == first, "reused as it is, not collected again"
    assert cached_demos("goal", tmp_path, 1, noise=0.1, seed=4, workers=1, progress=False) != path  # its own file

    # the same name, written by other experts (say, a file copied from an older install): refused, kept
    with h5py.File(path, "r+") as f:
        recorded = json.loads(f["data"].attrs["env_args"])
        f["data"].attrs["env_args"] = json.dumps({**recorded, "expert_revision": EXPERT_REVISION - 1})
    changed = path.read_bytes()
    with pytest.raises(ValueError, match=f"expert_revision {EXPERT_REVISION - 1} \\(asked for {EXPERT_REVISION}\\)"):
        cached_demos("goal", tmp_path, 1, noise=0.1, seed=3, workers=1, progress=False)
    assert path.read_bytes() == changed, "nothing the cache did not write is replaced"

    # by these experts, but with states of another layout (a version whose state had other
    # entries): refused before anything trains on states the envs no longer give
    with h5py.File(path, "r+") as f:
        f["data"].attrs["env_args"] = json.dumps(recorded)
        layout = json.loads(f["data"].attrs["state_layout"])
        f["data"].attrs["state_layout"] = json.dumps({**layout, "extra": [184, 248]})
    with pytest.raises(
        ValueError, match=r"states of another layout \(248 entries; this rss-gym's Tabletop state has 184"
    ):
        cached_demos("goal", tmp_path, 1, noise=0.1, seed=3, workers=1, progress=False)
