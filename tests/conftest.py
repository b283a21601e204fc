import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def camera_demos(tmp_path_factory):
    """Two Goal tasks, two demonstrations each, with state, agentview and wrist images (32 px)."""
    from rss_gym.demos import collect_demos

    path = tmp_path_factory.mktemp("camera_demos") / "goal.hdf5"
    collect_demos(
        "goal", path, 2, tasks=[0, 7], workers=1, obs_mode="state+pixels", image_size=32, progress=False,
        wrist_camera=True,
    )  # fmt: skip
    return path
