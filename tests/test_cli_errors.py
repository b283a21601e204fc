"""Every user error of the CLI is a short message naming the value, a non-zero exit, no traceback."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from click.testing import CliRunner

from rss_gym.cli import main


def run(args, env=None):
    result = CliRunner(env=env).invoke(main, args)
    return result.exit_code, result.stderr


def test_the_suite_error_is_one_line(tmp_path):
    code, err = run(["experts", "--suites", "kitchen"])
    assert code == 1
    assert err.splitlines()[0].startswith("error: unknown suite 'kitchen'") and "valid" in err
    assert "Traceback (" not in err and len(err.splitlines()) == 1


CASES = [
    (["perturb", "put the bowl on the plate", "--name", "mask", "--param", "p=abc"], "p must be a number, got 'abc'"),
    (["paraphrase", "--suite", "goal", "--teacher", "http", "--out", "{tmp}/p.json"], "needs a base_url (--base-url)"),
    (["paraphrase", "--suite", "goal", "--teacher", "file", "--out", "{tmp}/p.json"], "needs a path (--path)"),
    (["collect", "--suite", "goal", "--tasks", "a,b", "--out", "{tmp}/d.hdf5"], "'a' in 'a,b' is not a task index"),
    (["eval", "--policy", "x:y", "--gammas", "1,x", "--out", "{tmp}/e"], "'x' in '1,x' is not a number"),
    (
        ["eval", "--policy", "sb3:/nonexistent.zip", "--out", "{tmp}/e"],
        "no stable-baselines3 model file /nonexistent.zip",
    ),
    (["eval", "--policy", "sb3:{tmp}/fake.zip", "--out", "{tmp}/e"], "is no stable-baselines3 model"),
    (["eval", "--policy", "mypkg.nope:make", "--out", "{tmp}/e"], "cannot import 'mypkg.nope'"),
    (["eval", "--policy", "json:nope", "--out", "{tmp}/e"], "module 'json' has no 'nope'"),
    (["eval", "--policy", "{tmp}", "--out", "{tmp}/e"], "no rss-gym checkpoint (no config.json)"),
    (["collect", "--suite", "goal", "--episodes-per-task", "0", "--out", "{tmp}/d.hdf5"], "0 is not in the range x>=1"),
    (["eval", "--policy", "x:y", "--episodes", "0", "--out", "{tmp}/e"], "0 is not in the range x>=1"),
    (["paraphrase", "--suite", "goal", "-k", "0", "--out", "{tmp}/p.json"], "0 is not in the range x>=1"),
    (["benchmark", "--config", "{tmp}/bad.yaml"], "config key 'eval.gamma' must be a number, got 'fast'"),
    (["benchmark", "--config", "{tmp}/typo.yaml"], "unknown config key 'eval.gama'"),
    (["report", "{tmp}"], "results.jsonl not found"),
    (["collect", "--suites", "goal,nope", "--out", "{tmp}/d.hdf5"], "unknown suite 'nope'"),
    (["collect", "--out", "{tmp}/d.hdf5"], "give --suites or --env"),
    (["eval", "--policy", "x:y", "--resume", "--overwrite", "--out", "{tmp}/e"], "--resume or --overwrite, not both"),
    (["eval", "--policy", "x:y", "--guard", "0", "--out", "{tmp}/e"], "0.0 is not in the range 0<x<inf"),
    (["eval", "--policy", "x:y", "--guard", "0.2", "--gammas", "1", "--out", "{tmp}/e"], "--gammas [1.0] has none"),
    (
        ["eval", "--policy", "x:y", "--env", "goal,nope", "--out", "{tmp}/e"],
        "unknown env 'nope'; give a Tabletop suite",
    ),
    (
        ["eval", "--policy", "x:y", "--env", "CartPole-v1", "--out", "{tmp}/e"],
        "has no 'instruction' in its observation",
    ),
    (["eval", "--policy", "x:y", "--device", "tpu", "--out", "{tmp}/e"], "unknown device 'tpu'; valid: 'auto'"),
    (["eval", "--policy", "openpi://h:notaport", "--out", "{tmp}/e"], "bad openpi source 'openpi://h:notaport'"),
    (["experts", "--tasks", "1"], "--tasks picks tasks of the --env envs; give --env"),
]


@pytest.mark.parametrize(("args", "message"), CASES, ids=[" ".join(a[:3]) for a, _ in CASES])
def test_user_errors_are_short_messages(tmp_path, args, message):
    (tmp_path / "bad.yaml").write_text("eval: {gamma: fast}\n")
    (tmp_path / "typo.yaml").write_text("eval: {gama: 2.0}\n")
    (tmp_path / "fake.zip").write_text("not a zip")
    code, err = run([a.replace("{tmp}", str(tmp_path)) for a in args])
    assert code != 0, err
    assert message in err, err
    assert "Traceback (most recent call last)" not in err
    assert code == 1 and len(err.splitlines()) == 1 and err.startswith("error: "), err  # one line, as the README says
    assert not (tmp_path / "d.hdf5").exists(), "a refused collect must not write a file"


def test_debug_shows_the_traceback_and_the_console_script_exits_non_zero(tmp_path):
    exe = Path(sys.executable).parent / "rss-gym"
    out = subprocess.run([str(exe), "report", str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 1 and out.stderr.startswith("error: ") and "Traceback (" not in out.stderr
    assert len(out.stderr.splitlines()) == 1
    out = subprocess.run([str(exe), "--debug", "report", str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 1 and "Traceback" in out.stderr and "FileNotFoundError" in out.stderr
    env = {**os.environ, "RSS_GYM_DEBUG": "1"}
    out = subprocess.run([str(exe), "report", str(tmp_path)], capture_output=True, text=True, env=env)
    assert "Traceback" in out.stderr


def test_the_sb3_error_is_not_a_zipfile_traceback(tmp_path):
    path = tmp_path / "model.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("other", "x")
    code, err = run(["eval", "--policy", f"sb3:{path}", "--out", str(tmp_path / "e")])
    assert code == 1 and "Traceback (" not in err and f"{path} is no stable-baselines3 model" in err


def test_help_texts():
    collect = CliRunner().invoke(main, ["collect", "--help"]).output
    assert "TASK INDICES" in collect and "INDEXS" not in collect and "--suites" in collect and "'all'" in collect
    evaluation = CliRunner().invoke(main, ["eval", "--help"]).output
    resume = evaluation.split("--resume")[1].split("\n  --")[0]
    assert "interrupted run" in resume and "run.json" in resume
    assert "--overwrite" in evaluation


def test_load_config_refuses_counts_below_one():
    from rss_gym.benchmark import load_config

    for key, override in (("train.steps", {"train": {"steps": 0}}), ("demos.episodes_per_task", {"demos": {"episodes_per_task": -1}}),
                          ("experiments.flow_steps.steps", {"experiments": {"flow_steps": {"suite": "goal", "steps": [0, 2]}}})):  # fmt: skip
        with pytest.raises(ValueError, match=f"'{key}' must be >= 1"):
            load_config(**override)
    assert load_config(videos={"count": 0}).videos.count == 0  # 0 videos is a choice, not a count error


def test_minilm_shows_no_loading_bar_and_unclosed_pixel_envs_exit_quietly(tmp_path):
    script = tmp_path / "s.py"
    script.write_text(
        "import gymnasium as gym\nimport rss_gym\nfrom rss_gym.text_encoders import MiniLMEncoder\n"
        "MiniLMEncoder()\n"
        "env = gym.make('rss_gym/TabletopGoal-v0', obs_mode='pixels', image_size=32)\nenv.reset(seed=0)\n"
        "fetch = gym.make('rss_gym/FetchReachLang-v0', obs_mode='pixels', image_size=32)\nfetch.reset(seed=0)\n"
    )
    out = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"}
    )
    assert out.returncode == 0, out.stderr
    assert "Loading weights" not in out.stderr and "Exception ignored" not in out.stderr, out.stderr
