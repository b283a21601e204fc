import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    # built from a copy: pip builds in the tree it is given (build/, *.egg-info), and the source
    # tree may be in use by another install (.ci/run installs the Meta-World venv meanwhile)
    source = tmp_path_factory.mktemp("source") / "rss-gym"
    skip = shutil.ignore_patterns(".*", "build", "*.egg-info", "runs", "__pycache__")
    shutil.copytree(ROOT, source, ignore=skip)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(source)],
        check=True,
        capture_output=True,
    )
    (path,) = out.glob("rss_gym-*.whl")
    return path


def test_wheel_maps_wrappers_and_policies_into_rss_gym(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert "rss_gym/wrappers/__init__.py" in names and "rss_gym/policies/__init__.py" in names
    assert not any(n.startswith(("wrappers/", "policies/", "tests/")) for n in names)
    assert "rss_gym/tasks/suites.yaml" in names and "rss_gym/envs/tabletop/objects.yaml" in names
    for data in ROOT.glob("rss_gym/**/*.yaml"):
        assert data.relative_to(ROOT).as_posix() in names
    # every package of the source tree is in the wheel (pyproject lists them by hand)
    for init in ROOT.glob("rss_gym/**/__init__.py"):
        assert init.relative_to(ROOT).as_posix() in names


def test_wheel_imports_all_three_packages(wheel, tmp_path):
    zipfile.ZipFile(wheel).extractall(tmp_path)
    code = (
        "import rss_gym, rss_gym.wrappers, rss_gym.policies, gymnasium as gym;"
        f"assert rss_gym.__file__.startswith({str(tmp_path)!r});"
        "from rss_gym.language import perturb;"
        "print(gym.make('rss_gym/TabletopGoal-v0', task=7).reset(seed=0)[0]['instruction']);"
        "print(perturb('r2', 'press the button', seed=0))"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["press the button", "press the small red knob that clicks when pushed down"]


def test_console_script_runs():
    exe = Path(sys.executable).parent / "rss-gym"
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "collect" in out.stdout and "demo" in out.stdout


def test_wheel_carries_license_and_type_marker(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    for package in ("rss_gym", "rss_gym/wrappers", "rss_gym/policies"):
        assert f"{package}/py.typed" in names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    metadata = next(n for n in names if n.endswith(".dist-info/METADATA"))
    import rss_gym

    assert f"Version: {rss_gym.__version__}" in zipfile.ZipFile(wheel).read(metadata).decode()


def test_python_m_and_version_flag():
    import rss_gym

    out = subprocess.run([sys.executable, "-m", "rss_gym", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"rss-gym, version {rss_gym.__version__}"
