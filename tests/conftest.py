import os

os.environ.setdefault("MUJOCO_GL", "egl")
# Ray's single-machine mode, read when Ray is imported: this driver reaches the tests' Ray cluster
# on 127.0.0.1 as that cluster listens there (see the _ray_head fixture).
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"

import contextlib  # noqa: E402
import shutil  # noqa: E402
import signal  # noqa: E402
import socket  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pids_using(directory: str) -> list[int]:
    """Live processes other than this one with a file open under ``directory``."""
    prefix, pids = directory.rstrip("/") + "/", []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit() and int(proc.name) != os.getpid():
            with contextlib.suppress(OSError):  # ended meanwhile, or not ours
                for fd in (proc / "fd").iterdir():
                    with contextlib.suppress(OSError):
                        if os.readlink(fd).startswith(prefix):
                            pids.append(int(proc.name))
                            break
    return pids


def _kill(pids_of, timeout: float = 10.0) -> None:
    """SIGKILL the processes ``pids_of()`` names (as `ray stop --force` does, to these only) till none is left."""
    deadline = time.monotonic() + timeout
    while (pids := pids_of()) and time.monotonic() < deadline:
        for pid in pids:
            with contextlib.suppress(OSError):  # ended meanwhile
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.05)


@pytest.fixture(scope="session")
def _ray_head():
    """A real Ray cluster on this machine, started with `ray start --head` as a user would: its
    address and temp dir.

    It listens, advertises itself and is reached on 127.0.0.1 only. `--node-ip-address=127.0.0.1`
    alone does not do it: Ray replaces a loopback node address with the machine's reachable one,
    unless in its single-machine mode (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, as on macOS and
    Windows), set for the cluster and for this driver. Its dashboard is off and its client server
    listens on 127.0.0.1, on a free port. It keeps its sessions in a temp dir of its own, so a
    plain ``ray.init()`` elsewhere on this machine does not join it, and its processes are the
    ones with files open there: those are stopped at the end, by id, and other Ray clusters on
    this machine live on.
    """
    pytest.importorskip("ray")
    from ray._private import ray_constants

    assert not ray_constants.ENABLE_RAY_CLUSTER, "Ray was imported before conftest.py set its single-machine mode"
    port, client_port = _free_port(), _free_port()
    temp_dir = tempfile.mkdtemp(prefix="ray-")  # short: Ray's Unix socket paths live under it
    ray_cli = str(Path(sys.executable).parent / "ray")
    import secrets

    # Ray clusters authenticate their drivers by token: the cluster and this driver share one.
    token = {"RAY_AUTH_TOKEN": secrets.token_hex(16), "RAY_USAGE_STATS_ENABLED": "0"}
    saved = {k: os.environ.get(k) for k in token}
    os.environ.update(token)
    env = {**os.environ, "MUJOCO_GL": "egl", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    start = [
        ray_cli, "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1", "--num-cpus=2",
        "--include-dashboard=false", f"--ray-client-server-port={client_port}", f"--temp-dir={temp_dir}",
    ]  # fmt: skip
    done = subprocess.run(start, env=env, capture_output=True, text=True)
    try:
        assert done.returncode == 0, done.stdout + done.stderr
        yield f"127.0.0.1:{port}", temp_dir
    finally:
        import ray

        ray.shutdown()
        _kill(lambda: pids_using(temp_dir))
        shutil.rmtree(temp_dir, ignore_errors=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="session")
def ray_cluster(_ray_head) -> str:
    """The address of the tests' Ray cluster (``_ray_head``), on 127.0.0.1."""
    return _ray_head[0]


@pytest.fixture(scope="session")
def ray_cluster_pids(_ray_head):
    """A function giving the pids of the live processes of the tests' Ray cluster (not this driver)."""
    return lambda: pids_using(_ray_head[1])
