"""What a VLA sees on the Tabletop suites: two cameras, the robot's own state, the instruction, and
no object or zone coordinates; demonstrations of it, a pixel policy trained and evaluated on it."""

import gymnasium as gym
import h5py
import mujoco
import numpy as np
import pytest
import torch

import rss_gym
from rss_gym.demos import DemoDataset, collect_demos
from rss_gym.envs.tabletop.env import PROPRIO_LAYOUT, STATE_OBJECTS, STATE_ZONES
from rss_gym.evaluation import evaluate
from rss_gym.policies import PolicyConfig, TrainConfig, build_policy, load_policy, save_policy, train_bc
from rss_gym.policies.obs_encoders import random_shift

VLA = {"obs_mode": "state+pixels", "wrist_camera": True, "object_states": False}


def test_the_vla_observation_holds_no_object_coordinates():
    env = gym.make("rss_gym/TabletopGoal-v0", image_size=32, **VLA)
    obs, _ = env.reset(seed=0, options={"task": 0, "init_state": 0})
    assert set(obs) == {"instruction", "state", "image", "wrist_image"}
    assert obs["image"].shape == obs["wrist_image"].shape == (32, 32, 3)
    layout = env.unwrapped.state_layout
    assert layout == PROPRIO_LAYOUT and obs["state"].shape == (12,)
    names = [*STATE_OBJECTS, *STATE_ZONES]
    assert not [k for k in layout if any(n in k for n in names)]
    # Moving every object leaves the state as it was (the cameras see it): no coordinate leaks in.
    u = env.unwrapped
    before = u._obs()
    for name in u.object_names:
        joint = mujoco.mj_name2id(u.model, mujoco.mjtObj.mjOBJ_JOINT, f"{name}:joint")
        if joint >= 0:
            u.data.qpos[u.model.jnt_qposadr[joint] : u.model.jnt_qposadr[joint] + 2] += 0.05
    mujoco.mj_forward(u.model, u.data)
    after = u._obs()
    assert np.array_equal(before["state"], after["state"])
    assert not np.array_equal(before["image"], after["image"])
    with pytest.raises(ValueError, match="no entities"):
        u.state_slots()
    with pytest.raises(ValueError, match="object_states must be True or False"):
        gym.make("rss_gym/TabletopGoal-v0", object_states="no")
    env.close()


def test_random_shift_moves_each_image_by_its_own_offset():
    torch.manual_seed(0)
    images = torch.arange(2 * 8 * 8, dtype=torch.float32).view(2, 1, 8, 8)
    shifted = random_shift(images, 2, torch.Generator().manual_seed(3))
    assert shifted.shape == images.shape
    padded = torch.nn.functional.pad(images, (2, 2, 2, 2), mode="replicate")
    for b in range(2):  # each output is a crop of its own padded image
        crops = [padded[b, 0, i : i + 8, j : j + 8] for i in range(5) for j in range(5)]
        assert any(torch.equal(shifted[b, 0], c) for c in crops)
    again = random_shift(images, 2, torch.Generator().manual_seed(3))
    assert torch.equal(shifted, again)


def test_a_pixel_policy_trains_and_evaluates_on_the_vla_observation(tmp_path):
    path = tmp_path / "goal_vla.hdf5"
    collect_demos(
        "goal", path, 1, tasks=[0, 1], workers=1, progress=False, obs_mode="state+pixels", image_size=32,
        wrist_camera=True, env_kwargs={"object_states": False},
    )  # fmt: skip
    with h5py.File(path) as f:
        obs = f["data/demo_0/obs"]
        assert {"agentview_image", "robot0_eye_in_hand_image", "state"} <= set(obs)
        assert {"robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "robot0_gripper_qvel"} <= set(obs)
        assert obs["state"].shape[1] == 12 and obs["agentview_image"].shape[1:] == (32, 32, 3)
    config = PolicyConfig(
        head="tokens", state_dim=12, image_size=(32, 32), cameras=["image", "wrist_image"], hidden=32, text_dim=16,
        env_kwargs={"object_states": False},
    )  # fmt: skip
    policy = build_policy(config)
    assert policy.obs_keys == ("state", "image", "wrist_image")
    data = DemoDataset(path, obs_keys=policy.obs_keys)
    before = {k: v.clone() for k, v in policy.state_dict().items()}
    policy, history = train_bc(policy, data, TrainConfig(steps=30, batch_size=16, log_every=1), progress=False)
    assert history[-1]["loss"] < history[0]["loss"]
    grads_reached = [k for k, v in policy.state_dict().items() if k.startswith("camera_encoders.wrist_image.convs")]
    assert grads_reached and any(not torch.equal(before[k], policy.state_dict()[k]) for k in grads_reached)
    save_policy(policy, tmp_path / "policy")
    loaded = load_policy(tmp_path / "policy")
    assert loaded.config.cameras == ["image", "wrist_image"] and loaded.config.env_kwargs == {"object_states": False}
    rows = evaluate(loaded, "goal", tasks=[0], episodes_per_task=1, num_envs=1)
    assert len(rows) == 1 and rows[0].error is None
    # the instruction reaches the visual features (FiLM inside the CNN): two instructions, two outputs
    obs = {k: torch.as_tensor(np.asarray(data.demos[0].obs[k][:1])) for k in policy.obs_keys}
    a = loaded.camera_encoders["image"](obs["image"], loaded.encode_text(["put the red cube on the plate"]))
    b = loaded.camera_encoders["image"](obs["image"], loaded.encode_text(["press the button"]))
    assert not torch.equal(a, b)


def test_cameras_are_checked():
    with pytest.raises(ValueError, match="valid are"):
        PolicyConfig(image_size=(32, 32), cameras=["image", "side"])
    with pytest.raises(ValueError, match="need an image_size"):
        PolicyConfig(state_dim=12, cameras=["image"])
    assert rss_gym  # the envs are registered by the import


def test_the_benchmark_runs_on_the_vla_observation(tmp_path):
    """Its policies read both cameras and the robot's state, and its evaluation's envs give them."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    from rss_gym.evaluation.results import read_rows

    config = Path(__file__).parent / "benchmark_fixtures" / "tiny_vla.yaml"
    out = subprocess.run(
        [sys.executable, "-m", "rss_gym.cli", "benchmark", "--config", str(config), "--name", "vla", "--runs", str(tmp_path)],
        capture_output=True, text=True, timeout=900, env={**os.environ, "MUJOCO_GL": "egl"},
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    assert "estimate on this machine" in out.stdout
    run = tmp_path / "vla"
    for name in ("base", "mcsi"):
        saved = json.loads((run / "policies" / "all" / name / "config.json").read_text())["policy"]
        assert saved["cameras"] == ["image", "wrist_image"] and saved["image_size"] == [32, 32]
        assert saved["env_kwargs"] == {"object_states": False} and saved["state_dim"] == 12 and saved["slots"] is None
    rows = read_rows(run / "results.jsonl")
    assert len(rows) == 10 * 2 * 4 and all(r.error is None for r in rows)  # tasks x columns x methods
    with pytest.raises(ValueError, match="pointer"):
        from rss_gym.benchmark import load_config

        load_config(policy={"observation": "vla"})
