"""Demo files in robomimic's and LIBERO's layout, to the details their loaders read."""

import json

import gymnasium as gym
import h5py
import numpy as np
import pytest

from rss_gym.demos import read_demos

# the robot's state under robosuite's low-dimensional keys, recorded beside the observation
ROBOT = {"robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "robot0_gripper_qvel"}


@pytest.fixture(scope="module")
def collected(camera_demos):
    return camera_demos


def test_the_file_has_robomimics_layout(collected):
    with h5py.File(collected) as f:
        data = f["data"]
        env_args = json.loads(data.attrs["env_args"])
        assert env_args["env_name"] == "rss_gym/TabletopGoal-v0" and env_args["type"] == 2
        assert env_args["env_kwargs"] == {
            "obs_mode": "state+pixels", "image_size": 32, "camera": "agentview", "wrist_camera": True
        }  # fmt: skip
        info = json.loads(data.attrs["problem_info"])
        assert info["language_instruction"] == ["put the red cube on the plate", "press the button"]
        layout = json.loads(data.attrs["state_layout"])
        assert layout["grip_pos"] == [0, 3] and max(stop for _, stop in layout.values()) == 184
        assert data.attrs["total"] == sum(data[d].attrs["num_samples"] for d in data)
        for name in data:
            g = data[name]
            n = g.attrs["num_samples"]
            assert set(g) >= {"obs", "next_obs", "actions", "rewards", "dones", "states"}
            assert (
                set(g["obs"]) == set(g["next_obs"]) == {"state", "agentview_image", "robot0_eye_in_hand_image", *ROBOT}
            )
            assert g["obs/agentview_image"].shape == (n, 32, 32, 3) and g["obs/agentview_image"].dtype == np.uint8
            assert g["actions"].shape == (n, 4) and g["states"].shape[0] == n and g["dones"][-1]
            # next_obs is obs one step on
            assert np.array_equal(g["next_obs/state"][:-1], g["obs/state"][1:])
        assert {m.decode() for m in f["mask/train"][()]} | {m.decode() for m in f["mask/heldout"][()]} == set(data)


def test_a_recorded_state_restores_the_same_observation(collected):
    with h5py.File(collected) as f:
        g = f["data/demo_2"]
        task, init = int(g.attrs["task_index"]), int(g.attrs["init_state"])
        states, observed = g["states"][()], g["obs/state"][()]
    env = gym.make("rss_gym/TabletopGoal-v0")
    for t in (0, len(states) // 2, len(states) - 1):
        env.reset(options={"task": task, "init_state": init})  # the scene's layout
        obs = env.unwrapped.set_state(states[t])
        assert np.array_equal(obs["state"], observed[t]), t
    with pytest.raises(ValueError, match="state has"):
        env.unwrapped.set_state(states[0][:-1])


def test_older_files_still_load(tmp_path, collected):
    old = tmp_path / "old.hdf5"
    with h5py.File(collected) as src, h5py.File(old, "w") as f:
        for name in src["data"]:
            g = src["data"][name]
            for key in ("actions", "rewards", "dones"):
                f.create_dataset(f"data/{name}/{key}", data=g[key][()])
            f.create_dataset(f"data/{name}/obs/state", data=g["obs/state"][()])
            f.create_dataset(f"data/{name}/obs/image", data=g["obs/agentview_image"][()])
            f[f"data/{name}"].attrs.update(dict(g.attrs))
        f["data"].attrs["env_args"] = json.dumps({"suite": "goal", "env_id": "rss_gym/TabletopGoal-v0", "noise": 0.1})
        f["data"].attrs["total"] = src["data"].attrs["total"]
        for split in ("train", "heldout"):
            f.create_dataset(f"mask/{split}", data=src[f"mask/{split}"][()])
    new, before = read_demos(collected), read_demos(old)
    assert [d.instruction for d in new] == [d.instruction for d in before]
    for a, b in zip(new, before, strict=True):
        assert set(a.obs) == {"state", "image", "wrist_image", *ROBOT} and set(b.obs) == {"state", "image"}
        assert np.array_equal(a.obs["image"], b.obs["image"]) and np.array_equal(a.actions, b.actions)


def test_the_wrist_camera_sees_from_the_hand():
    env = gym.make("rss_gym/TabletopGoal-v0", task=0, obs_mode="pixels", image_size=64, wrist_camera=True)
    obs, _ = env.reset(options={"init_state": 0})
    assert set(obs) == {"instruction", "image", "wrist_image"} and obs["wrist_image"].shape == (64, 64, 3)
    assert np.abs(obs["wrist_image"].astype(int) - obs["image"]).mean() > 20  # another viewpoint
    u = env.unwrapped
    cam = u.model.camera("wrist").id
    offset = u.data.cam_xpos[cam] - u.grip_pos()
    for _ in range(8):  # the camera rides on the hand, and its picture changes more than agentview's
        moved, *_ = env.step(np.array([0.5, -0.5, -1.0, 0.0]))
    np.testing.assert_allclose(u.data.cam_xpos[cam] - u.grip_pos(), offset, atol=0.01)  # the hand moved ~20 cm
    assert u.data.cam_xpos[cam][2] < u.grip_pos()[2] + 0.1  # just above the fingertips
    wrist = np.abs(moved["wrist_image"].astype(int) - obs["wrist_image"]).mean()
    agent = np.abs(moved["image"].astype(int) - obs["image"]).mean()
    assert wrist > agent
    assert "wrist_image" not in gym.make("rss_gym/TabletopGoal-v0", obs_mode="pixels").observation_space.spaces
