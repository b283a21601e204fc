"""Every command writes only its own files, replaces them only when told (--overwrite, or --resume
where it applies), refuses in one line naming the path otherwise; files follow the umask."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from rss_gym.atomic_files import atomic_text
from rss_gym.benchmark import load_config
from rss_gym.cli import main
from rss_gym.evaluation.results import read_rows

HERE = Path(__file__).parent
TINY = HERE / "benchmark_fixtures" / "tiny.yaml"
USER = "benchmark_fixtures.user_policy:make"
EVAL = ["eval", "--policy", USER, "--suites", "goal", "--episodes", "1", "--workers", "1"]


def run(*args: str):
    return CliRunner().invoke(main, list(args))


def refused(result, path: Path | str) -> str:
    """The result of a refused command: exit status 1 and one line on stderr naming ``path``."""
    assert result.exit_code == 1, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(path) in lines[0], lines
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def umask_002():
    old = os.umask(0o002)
    yield 0o664
    os.umask(old)


# collect, export-lerobot, experts, demo, paraphrase, report


def test_collect_refuses_an_existing_file_and_takes_suites_or_all(tmp_path, umask_002):
    out = tmp_path / "d.hdf5"
    args = ["collect", "--suites", "all", "--tasks", "0", "--episodes-per-task", "1", "--workers", "1"]
    result = run(*args, "--out", str(out))
    assert result.exit_code == 0, result.output
    files = {name: tmp_path / f"d_{name}.hdf5" for name in ("spatial", "object", "goal", "long")}
    assert all(f.is_file() for f in files.values())
    assert all(f.stat().st_mode & 0o777 == umask_002 for f in files.values())  # not mkstemp's 0600
    before = snapshot(tmp_path)
    refused(run(*args, "--out", str(out)), files["spatial"])
    assert snapshot(tmp_path) == before
    (tmp_path / "mine.hdf5").write_text("a user's file")
    refused(run("collect", "--suite", "goal", "--tasks", "0", "--episodes-per-task", "1", "--out", str(tmp_path / "mine.hdf5")), tmp_path / "mine.hdf5")  # fmt: skip
    assert (tmp_path / "mine.hdf5").read_text() == "a user's file"
    result = run("collect", "--suites", "goal", "--tasks", "0", "--episodes-per-task", "1", "--workers", "1",
                 "--out", str(tmp_path / "mine.hdf5"), "--overwrite")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert (tmp_path / "mine.hdf5").read_bytes()[:4] == b"\x89HDF"
    refused(run("collect", "--suites", "nosuch", "--out", str(tmp_path / "x.hdf5")), "nosuch")


def test_export_lerobot_never_removes_what_it_did_not_write(camera_demos, tmp_path):
    out = tmp_path / "here"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "src").mkdir()
    assert run("export-lerobot", str(camera_demos), "--out", str(out)).exit_code == 0
    assert (out / "notes.txt").read_text() == "mine" and (out / "src").is_dir()
    assert (out / "meta" / "info.json").is_file()
    before = snapshot(out)
    refused(run("export-lerobot", str(camera_demos), "--out", str(out)), out / "meta")
    assert snapshot(out) == before
    result = run("export-lerobot", str(camera_demos), "--out", str(out), "--overwrite")
    assert result.exit_code == 0, result.output
    assert (out / "notes.txt").read_text() == "mine" and (out / "src").is_dir()
    # a folder named data/ that is no dataset of ours is not removed, even with --overwrite
    other = tmp_path / "other"
    (other / "data").mkdir(parents=True)
    (other / "data" / "keep.csv").write_text("1,2")
    refused(run("export-lerobot", str(camera_demos), "--out", str(other), "--overwrite"), other / "data")
    assert (other / "data" / "keep.csv").read_text() == "1,2"


def test_experts_demo_and_paraphrase_refuse_existing_outputs(tmp_path):
    table = tmp_path / "experts.md"
    table.write_text("mine")
    refused(run("experts", "--suites", "goal", "--episodes", "1", "--out", str(table)), table)
    assert table.read_text() == "mine"
    (tmp_path / "demo").mkdir()
    (tmp_path / "demo" / "goal.mp4").write_text("mine")
    refused(run("demo", "--suites", "goal", "--out", str(tmp_path / "demo")), tmp_path / "demo" / "goal.mp4")
    assert (tmp_path / "demo" / "goal.mp4").read_text() == "mine"
    out = tmp_path / "n.json"
    out.write_text("mine")
    refused(run("paraphrase", "--suite", "goal", "-k", "2", "--out", str(out)), out)
    assert out.read_text() == "mine"
    assert run("paraphrase", "--suite", "goal", "-k", "2", "--out", str(out), "--overwrite").exit_code == 0
    assert len(json.loads(out.read_text())) == 10


# eval, report, benchmark


def test_eval_refuses_reruns_overwrites_on_request_and_resumes_only_the_same_run(tmp_path):
    out = tmp_path / "R"
    first = run(*EVAL, "--perturbations", "Origin,M4", "--gammas", "1", "--out", str(out))
    assert first.exit_code == 0, first.output
    assert len(read_rows(out / "results.jsonl")) == 20
    before = snapshot(out)
    refused(run(*EVAL, "--perturbations", "Origin,M4", "--gammas", "1", "--out", str(out)), out / "results.jsonl")
    # a resume with other arguments names the keys that differ and changes no file
    line = refused(run(*EVAL, "--perturbations", "Origin,Blank", "--gammas", "1", "--out", str(out), "--resume"), out)
    assert "config.perturbations" in line and "config.gammas" not in line
    line = refused(run(*EVAL, "--perturbations", "Origin,M4", "--gammas", "1", "--seed", "3", "--out", str(out), "--resume"), out)  # fmt: skip
    assert "'seed'" in line
    assert snapshot(out) == before
    # the same arguments resume (nothing left to run); the report is replaced by the run's own
    again = run(*EVAL, "--perturbations", "Origin,M4", "--gammas", "1", "--out", str(out), "--resume")
    assert again.exit_code == 0, again.output
    assert (out / "results.jsonl").read_bytes() == before["results.jsonl"]
    # --overwrite replaces the run's own files only
    (out / "mine.txt").write_text("mine")
    third = run(*EVAL, "--perturbations", "Blank", "--gammas", "1", "--out", str(out), "--overwrite")
    assert third.exit_code == 0, third.output
    assert {r.perturbation for r in read_rows(out / "results.jsonl")} == {"Blank"}
    assert (out / "mine.txt").read_text() == "mine"
    # report: rebuilt only when told
    refused(run("report", str(out)), out / "report.md")
    assert run("report", str(out), "--overwrite").exit_code == 0


def test_eval_prints_success_per_perturbation_and_gamma_errors_and_the_report(tmp_path):
    result = run(*EVAL, "--perturbations", "Origin,M4", "--gammas", "1,1.5", "--out", str(tmp_path / "R"))
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    header = next(line for line in lines if line.startswith("perturbation"))
    assert "gamma 1" in header and "gamma 1.5" in header
    rows = read_rows(tmp_path / "R" / "results.jsonl")
    for label in ("Origin", "M4"):
        line = next(line for line in lines if line.startswith(label + " "))
        for gamma in (1.0, 1.5):
            cell = [r for r in rows if r.perturbation == label and r.gamma == gamma]
            assert f"({sum(r.success for r in cell)}/{len(cell)})" in line
    assert "40 episodes, 0 ended in an error" in result.stdout
    assert lines[-1] == f"report: {tmp_path / 'R' / 'report.md'}"
    broken = run(*EVAL[:2], "benchmark_fixtures.user_policy:broken", *EVAL[3:], "--perturbations", "Origin",
                 "--gammas", "1", "--out", str(tmp_path / "B"))  # fmt: skip
    assert "10 episodes, 10 ended in an error" in broken.stdout and "0% (0/10)" in broken.stdout


def test_benchmark_refuses_another_runs_folder_and_a_resume_with_another_config(tmp_path):
    run_dir = tmp_path / "x"
    run_dir.mkdir()
    (run_dir / "results.jsonl").write_text("")  # e.g. an rss-gym eval run
    refused(run("benchmark", "--config", str(TINY), "--name", "x", "--runs", str(tmp_path)), run_dir / "results.jsonl")
    saved = tmp_path / "y"
    saved.mkdir()
    (saved / "config.yaml").write_text(yaml.safe_dump({**load_config(TINY).to_dict(), "seed": 1}))
    (saved / "run.json").write_text("{}")
    before = snapshot(saved)
    line = refused(run("benchmark", "--config", str(TINY), "--name", "y", "--runs", str(tmp_path), "--resume"), saved)
    assert "['seed']" in line
    refused(run("benchmark", "--config", str(TINY), "--name", "y", "--runs", str(tmp_path)), saved)
    assert snapshot(saved) == before


# the examples


@pytest.mark.parametrize("script", ["train_bc.py", "train_sb3.py"])
def test_the_examples_refuse_to_replace_an_earlier_output(tmp_path, script):
    earlier = {"train_bc.py": "config.json", "train_sb3.py": "ppo_fetch_reach_lang.zip"}[script]
    (tmp_path / earlier).write_text("mine")
    p = subprocess.run(
        [sys.executable, str(HERE.parent / "examples" / script), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )
    assert p.returncode == 1 and str(tmp_path / earlier) in p.stderr and "--overwrite" in p.stderr, p.stderr
    assert (tmp_path / earlier).read_text() == "mine"


def test_train_bc_does_not_reuse_demonstrations_of_older_experts(tmp_path):
    """examples/train_bc.py caches its demonstrations under runs/demos/; a file cached before a
    change to the experts (one named without their revision, as the example used to) is not
    read: it shares the benchmark's cache, whose names carry the experts' revision and seed."""
    from rss_gym.demos import cache_path, env_args

    stale = tmp_path / "runs" / "demos" / "goal_1.hdf5"
    stale.parent.mkdir(parents=True)
    stale.write_text("demonstrations of older experts")
    args = ["--suite", "goal", "--episodes-per-task", "1", "--steps", "1", "--batch-size", "8", "--eval-episodes", "1"]
    p = subprocess.run(
        [sys.executable, str(HERE.parent / "examples" / "train_bc.py"), *args, "--text-encoder", "hashing", "--out", "run"],
        cwd=tmp_path, capture_output=True, text=True, timeout=600, env={**os.environ, "MUJOCO_GL": "egl"},
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    cached = cache_path(tmp_path / "runs" / "demos", "goal", 1, noise=0.1, seed=0)
    assert env_args(cached)["seed"] == 0 and env_args(cached)["episodes_per_task"] == 1
    assert stale.read_text() == "demonstrations of older experts"


# the console script and the current folder


def test_policy_module_of_the_current_folder_through_the_console_script(tmp_path):
    script = Path(sys.executable).with_name("rss-gym")
    if not script.exists():
        pytest.skip("the rss-gym console script is not installed beside this interpreter")
    shutil.copy(HERE / "benchmark_fixtures" / "user_policy.py", tmp_path / "mypolicy.py")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    args = ["eval", "--suites", "goal", "--perturbations", "Origin", "--gammas", "1", "--episodes", "1"]
    p = subprocess.run(
        [str(script), *args, "--policy", "mypolicy:make", "--out", "R", "--workers", "1"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert len(read_rows(tmp_path / "R" / "results.jsonl")) == 10
    p = subprocess.run(
        [str(script), *args, "--policy", "nosuchmodule:make", "--out", "S"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert p.returncode == 1 and "current folder" in p.stderr and str(tmp_path) in p.stderr, p.stderr


# files as the umask says


def test_checkpoints_caches_and_text_files_follow_the_umask(tmp_path, umask_002):
    from rss_gym.policies import PolicyConfig, build_policy, save_policy

    ckpt = save_policy(build_policy(PolicyConfig(head="gaussian", state_dim=8, hidden=8)), tmp_path / "ckpt")
    for name in ("model.safetensors", "config.json"):
        assert (ckpt / name).stat().st_mode & 0o777 == umask_002, name
    atomic_text(tmp_path / "cache" / "a.json", "[]")  # the http teacher's cache and the run files use it
    assert (tmp_path / "cache" / "a.json").stat().st_mode & 0o777 == umask_002
    assert [p.name for p in (tmp_path / "cache").iterdir()] == ["a.json"]  # no temporary file left
