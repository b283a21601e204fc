"""The benchmark end to end on a tiny config: plan, rows, report, videos, kill -9 and resume, eval of any policy."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml

import rss_gym
from rss_gym.benchmark import load_config
from rss_gym.benchmark.config import Eval
from rss_gym.benchmark.plan import build_units, policy_jobs
from rss_gym.evaluation.results import EpisodeRow, ResultsLog, read_rows

HERE = Path(__file__).parent
TINY = HERE / "benchmark_fixtures" / "tiny.yaml"


def cli(*args: str, **kwargs) -> subprocess.Popen:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(HERE)}
    return subprocess.Popen(
        [sys.executable, "-m", "rss_gym.cli", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        **kwargs,
    )


def finish(p: subprocess.Popen, timeout: float = 600) -> str:
    out = p.communicate(timeout=timeout)[0].decode()
    assert p.returncode == 0, out
    return out


def run_eval(policy: str, out: Path, perturbations: str, gammas: str) -> list[EpisodeRow]:
    """`rss-gym eval` of ``policy`` on Goal, one episode per task and cell, in one process; its rows."""
    args = ["--suites", "goal", "--perturbations", perturbations, "--gammas", gammas, "--episodes", "1"]
    finish(cli("eval", "--policy", policy, *args, "--out", str(out), "--workers", "1"))
    return read_rows(out / "results.jsonl")


def comparable(rows: list[EpisodeRow]) -> list[EpisodeRow]:
    return sorted((dataclasses.replace(r, wall_time=0.0) for r in rows), key=lambda r: r.key)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    runs = tmp_path_factory.mktemp("runs")
    out = finish(cli("benchmark", "--config", str(TINY), "--name", "tiny", "--runs", str(runs)))
    (runs / "tiny.out").write_text(out)
    return runs / "tiny"


def test_the_run_prints_its_plan_and_estimate_first_and_records_it_beside_the_stage_times(tiny_run):
    printed = (tiny_run.parent / "tiny.out").read_text()
    assert printed.index("estimate on this machine") < printed.index("demos ready")
    timings = json.loads((tiny_run / "timings.json").read_text())
    estimate = timings["estimate"]
    rows = read_rows(tiny_run / "results.jsonl")
    assert estimate["episodes"] == len(rows) and estimate["policies"] == len(policy_jobs(load_config(TINY)))
    assert estimate["demos"] == 20 and estimate["train_steps"] == sum(j.steps for j in policy_jobs(load_config(TINY)))
    # the tiny run's untrained policies fail, so every episode runs to its limit: the high end applies
    assert all(not r.success for r in rows)
    actual = sum(timings[k] for k in ("demos", "train", "eval", "videos"))
    assert 0.5 <= actual / estimate["total_high"] <= 2.0, (actual, estimate["seconds"])
    # the videos it wrote, relative to the run folder (a copied run, as docs/results/benchmark_quick, stays true)
    assert [v["path"] for v in timings["videos_written"]] == [
        str(p.relative_to(tiny_run)) for p in tiny_run.glob("videos/*.mp4")
    ]


def test_config_names_bad_keys_and_values(tmp_path):
    with pytest.raises(ValueError, match=r"unknown config key 'eval.gama'.*'gamma'"):
        load_config(eval={"gama": 2.0})
    with pytest.raises(ValueError, match=r"unknown perturbation 'M5'.*'M4'"):
        load_config(experiments={"destructive": {"perturbations": ["M5"]}})
    with pytest.raises(ValueError, match=r"unknown preset 'huge'.*'quick', 'full'"):
        load_config(preset="huge")
    with pytest.raises(ValueError, match="eval.gamma must be > 1"):
        load_config(eval={"gamma": 1.0})
    path = tmp_path / "c.yaml"
    path.write_text("preset: full\neval: {gamma: 2.0}\n")
    c = load_config(path)
    assert c.eval == Eval(episodes_per_task=50, gamma=2.0, batch=40)
    assert load_config().eval.episodes_per_task == 5  # the quick preset is the default
    with pytest.raises(ValueError, match=r"config key 'eval.gamma' must be a number, got 'fast'"):
        load_config(eval={"gamma": "fast"})
    with pytest.raises(ValueError, match=r"config key 'experiments.gamma.gammas\[1\]' must be a number, got 'x'"):
        load_config(experiments={"gamma": {"gammas": [1.0, "x"]}})
    with pytest.raises(ValueError, match=r"config key 'experiments.ood' needs \['adapt_steps', 'adapt_demos'"):
        load_config(experiments={"ood": {"suite": "goal"}})  # switched on over the quick preset's null
    with pytest.raises(ValueError, match=r"unknown experiments.gamma.trainings \['plain'\]; valid: \['base', 'mcsi'\]"):
        load_config(experiments={"gamma": {"trainings": ["plain"]}})
    with pytest.raises(ValueError, match=r"config key 'train.steps' must be a whole number, got None"):
        load_config(train={"steps": None})


def test_plan_shares_episodes_between_experiments_and_is_deterministic():
    config = load_config(TINY)
    units = build_units(config, "/p")
    assert [u.id for u in units] == [u.id for u in build_units(config, "/p")]
    keys = [e.key for u in units for e in u.episodes]
    assert len(keys) == len(set(keys))  # each episode once
    assert all(len(u.episodes) <= config.eval.batch for u in units)
    membership = {k: ex for u in units for k, ex in u.experiments.items()}
    # Table 1's base / Origin episode on Goal is also the gamma ablation's gamma = 1 episode
    assert set(membership["goal/base/gamma1/origin/task0/init0"]) == {"destructive", "gamma"}
    assert membership["goal/base/gamma2/origin/task0/init0"] == ("gamma",)
    counts = Counter(e for ex in membership.values() for e in ex)
    assert counts == {
        "destructive": 2 * 4 * 10,
        "obfuscated": 4 * 10,
        "gamma": 2 * 2 * 10,
        "flow_steps": 2 * 10,
        "ood": 4 * 2,
        "teacher": 2 * 3 * 2 * 10,  # sources x methods x perturbations x tasks (the grammar's R1: Table 2's)
        "mcsi_teachers": 2 * 10,  # teachers x tasks
    }
    assert set(membership["goal/base/gamma1/r1/task0/init0"]) == {"obfuscated", "teacher"}
    handwritten = [u for u in units if any("source=handwritten" in e.episode.perturbation for e in u.episodes)]
    assert handwritten and all(set(u.rewrites) == {"handwritten"} for u in handwritten)
    assert all(not u.rewrites for u in units if u not in handwritten)  # a table only where it is drawn on
    jobs = {j.name: j for j in policy_jobs(config)}
    # the main tables' base and MCSI policies are each one policy for all the suites
    assert jobs["base"].suite == jobs["mcsi"].suite == "all" and jobs["base"].trains_on == ("goal",)
    assert all(u.source.endswith("/all/" + u.policy) for u in units if u.policy in ("base", "mcsi"))
    assert jobs["ood-base"].split == "train" and jobs["ood-base-10"].init_from == "ood-base"
    assert jobs["ood-mcsi-10"].split == "heldout" and jobs["ood-mcsi-10"].training == "mcsi"
    assert jobs["mcsi-handwritten"].teacher == "handwritten" and jobs["mcsi-handwritten"].suite == "goal"


def test_tiny_benchmark_writes_rows_report_plots_and_video(tiny_run):
    rows = read_rows(tiny_run / "results.jsonl")
    assert len(rows) == len({r.key for r in rows}) == 168 + 90 + 20  # + the teacher tables' own episodes
    assert all(r.error is None for r in rows)
    assert all(len(r.actions_digest) == 16 for r in rows)  # what the policy did, so row comparisons can fail
    assert {r.method for r in rows} == {"base", "+RAS", "+MCSI", "+RAS & MCSI"}
    m4 = [r for r in rows if r.perturbation == "M4"]
    assert all(r.perturbation_params == {"p": 0.4} for r in m4)
    assert any("<MASK>" in r.instruction for r in m4)
    # base and steered see the same perturbed instruction in the same episode
    by = {(r.policy, r.gamma, r.perturbation, r.task): r.instruction for r in rows}
    assert by[("base", 1.0, "M4", 3)] == by[("base", 1.5, "M4", 3)] == by[("mcsi", 1.5, "M4", 3)]
    ood = [r for r in rows if "ood" in r.experiments]
    assert {r.task for r in ood} == {8, 9} and {r.adapt_steps for r in ood} == {10}
    assert {r.flow_steps for r in rows if r.head == "flow"} == {2}
    meta = json.loads((tiny_run / "run.json").read_text())
    assert meta["seed"] == 0 and "torch" in meta["versions"] and meta["config"]["train"]["steps"] == 30
    report = (tiny_run / "report.md").read_text()
    for heading in ("Origin", "M4", "R1", "10-steps", "+RAS & MCSI"):
        assert heading in report
    assert "- Null instruction: learned: a dedicated learned null token, trained by condition dropout" in report
    assert "- Regime: tokens, learned null" in report  # the run's head and null convention, stated
    share = report.split("## The instruction's share of the output")[1].split("\n## ")[0]
    assert "| +RAS | goal |" in share and "| +RAS & MCSI | goal |" in share
    assert "as its null does: none." in share  # the learned token: no text reaches it
    assert "## Table 5" in report and "### Source `handwritten`" in report and "| Drift `handwritten` |" in report
    assert "`grammar` -> `handwritten`" in report  # the Findings line per method
    assert "## Table 6" in report and "| grammar |" in report and "| handwritten |" in report
    teacher_rows = [r for r in rows if "teacher" in r.experiments and "source=handwritten" in r.perturbation_spec]
    table = yaml.safe_load((Path(rss_gym.__file__).parent / "language/rewrites/goal_handwritten.yaml").read_text())
    assert all(r.instruction in table[r.instruction_original][r.perturbation.lower()] for r in teacher_rows)
    assert "- **M4** (Each word replaced by" in report and "removes or changes what the task is" in report
    assert "Half-width of the pooled 95% interval of each method's difference from base: +RAS ±" in report
    assert (tiny_run / "plots" / "training_loss.png").stat().st_size > 5_000  # every trained policy's loss
    assert json.loads((tiny_run / "policies" / "all" / "mcsi" / "config.json").read_text())["history"]
    video = next((tiny_run / "videos").glob("*.mp4"))
    assert video.stat().st_size > 10_000


def test_rebuilding_the_report_from_results(tiny_run, tmp_path):
    before = (tiny_run / "report.md").read_text()
    (tiny_run / "report.md").unlink()
    finish(cli("report", str(tiny_run)))
    assert (tiny_run / "report.md").read_text() == before


def test_kill_9_then_resume_equals_an_uninterrupted_run(tiny_run, tmp_path):
    p = cli("benchmark", "--config", str(TINY), "--name", "killed", "--runs", str(tmp_path))
    results = tmp_path / "killed" / "results.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and (not results.exists() or len(results.read_bytes().splitlines()) < 30):
        time.sleep(0.05)
    workers = _children(p.pid, "spawn_main")
    p.send_signal(signal.SIGKILL)
    p.wait()
    deadline = time.time() + 15
    while time.time() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
        time.sleep(0.1)
    assert workers and not any(Path(f"/proc/{w}").exists() for w in workers), "pool workers outlived the driver"
    partial = read_rows(results)
    assert 30 <= len(partial) < 278, "the kill should land mid-evaluation"
    # without --resume the run refuses to touch the directory; with another config it refuses too
    again = cli("benchmark", "--config", str(TINY), "--name", "killed", "--runs", str(tmp_path))
    assert again.wait() != 0 and b"--resume" in again.stdout.read()
    changed = tmp_path / "changed.yaml"
    changed.write_text(yaml.safe_dump({**yaml.safe_load(TINY.read_text()), "seed": 1}))
    other = cli("benchmark", "--config", str(changed), "--name", "killed", "--runs", str(tmp_path), "--resume")
    assert other.wait() != 0 and b"another config" in other.stdout.read()
    finish(cli("benchmark", "--config", str(TINY), "--name", "killed", "--runs", str(tmp_path), "--resume"))
    lines = results.read_text().splitlines()
    assert len(lines) == 168 + 90 + 20  # nothing duplicated
    resumed = read_rows(results)
    assert comparable(resumed) == comparable(read_rows(tiny_run / "results.jsonl"))  # actions' digests included
    assert comparable([r for r in resumed if r.key in {q.key for q in partial}]) == comparable(partial)
    # the policies of the resumed run are those of the uninterrupted one, to the byte
    trained = sorted(p.relative_to(tiny_run) for p in (tiny_run / "policies").glob("*/*/model.safetensors"))
    assert len(trained) == len(policy_jobs(load_config(TINY)))
    for path in trained:
        assert (tmp_path / "killed" / path).read_bytes() == (tiny_run / path).read_bytes(), path


def test_eval_of_a_user_module_and_of_a_failing_policy(tmp_path):
    out = tmp_path / "user"
    rows = run_eval("benchmark_fixtures.user_policy:make", out, "Origin,Rand,R1", "1.0,2.0")
    assert len(rows) == 3 * 2 * 10 and all(r.error is None for r in rows)
    assert {r.perturbation: r.experiments for r in rows} == {
        "Origin": ["destructive"], "Rand": ["destructive"], "R1": ["obfuscated"]
    }  # fmt: skip
    assert json.loads((out / "run.json").read_text())["columns"] == {
        "destructive": ["Origin", "Rand"],
        "obfuscated": ["R1"],
    }
    assert "## Table 2" in (out / "report.md").read_text()
    rows = run_eval("benchmark_fixtures.user_policy:broken", tmp_path / "bad", "Origin", "1.0")
    assert len(rows) == 10  # every episode recorded, none silently dropped
    assert all(not r.success and "this policy always fails" in r.error for r in rows)


def test_eval_of_a_stable_baselines3_model(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import PPO

    from rss_gym.wrappers.sb3 import InstructionEncoding, LanguageFeaturesExtractor

    env = InstructionEncoding(gym.make("rss_gym/TabletopGoal-v0"), encoding="tokens", null_prob=0.1, seed=0)
    model = PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"features_extractor_class": LanguageFeaturesExtractor})  # fmt: skip
    model.learn(64)
    model.save(tmp_path / "ppo.zip")
    rows = run_eval(f"sb3:{tmp_path / 'ppo.zip'}", tmp_path / "sb3", "M4", "1.0,1.5")
    assert len(rows) == 20 and all(r.error is None for r in rows)
    assert {r.method for r in rows} == {"base", "+RAS"}


def _children(parent: int, title: str) -> list[int]:
    """Live child processes of ``parent`` whose command line holds ``title``."""
    out = []
    for pid in _pids_running(title):
        try:
            if Path(f"/proc/{pid}/stat").read_text().split()[3] == str(parent):
                out.append(pid)
        except OSError:  # it ended meanwhile
            pass
    return out


def _pids_running(title: str) -> list[int]:
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                if title in (proc / "cmdline").read_bytes().decode(errors="replace"):
                    pids.append(int(proc.name))
            except OSError:
                pass
    return pids


def run_and_kill_a_worker(tiny_run: Path, tmp_path: Path, policies: tuple[str, ...], find_worker, **backend) -> None:
    """Run the tiny plan's units of ``policies`` with ``backend``, SIGKILL the first worker that
    ``find_worker()`` names, and check the rows equal the uninterrupted run's, none duplicated."""
    import threading

    from rss_gym.evaluation.execution import execute

    units = [u for u in build_units(load_config(TINY), str(tiny_run / "policies")) if u.policy in policies]
    keys = {e.key for u in units for e in u.episodes}
    expected = comparable([r for r in read_rows(tiny_run / "results.jsonl") if r.key in keys])
    log = ResultsLog(tmp_path / "results.jsonl")
    errors = []

    def run():
        try:
            execute(units, log, progress=False, **backend)
        except Exception as e:  # noqa: BLE001 - reported by the assertion below
            errors.append(e)

    thread = threading.Thread(target=run)
    thread.start()
    killed = None
    while thread.is_alive() and killed is None:
        killed = find_worker(log)
        if killed is not None:
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.02)
    thread.join(timeout=600)
    log.close()
    assert not errors, errors
    assert killed is not None, "no worker was killed"
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == len(keys)
    assert comparable(read_rows(tmp_path / "results.jsonl")) == expected


def test_ray_backend_reruns_the_units_of_a_killed_worker(tiny_run, ray_cluster, tmp_path):
    def ray_worker_in_a_unit(log):
        return next(iter(_pids_running("ray::run_unit")), None)

    run_and_kill_a_worker(
        tiny_run, tmp_path, ("base", "mcsi"), ray_worker_in_a_unit, backend="ray", address=ray_cluster
    )


def test_local_pool_reruns_the_units_of_a_killed_worker(tiny_run, tmp_path):
    def pool_worker(log):
        if len(log.keys) < 10:  # let a unit finish first, so that some rows exist before the kill
            return None
        ours = [
            p
            for p in _pids_running("multiprocessing.spawn")
            if Path(f"/proc/{p}/stat").read_text().split()[3] == str(os.getpid())
        ]
        return ours[0] if ours else None

    run_and_kill_a_worker(tiny_run, tmp_path, ("base",), pool_worker, workers=2)


def test_the_full_preset_plans_the_papers_protocol():
    config = load_config(preset="full")
    units = build_units(config, "/p")
    eps = [e for u in units for e in u.episodes]
    table1 = [e for u in units for e in u.episodes if "destructive" in u.experiments[e.key]]
    assert len(table1) == 4 * 10 * 4 * 10 * 50  # suites x perturbations (Swap too) x methods x tasks x 50 episodes
    assert {e.episode.init_state for e in eps} == set(range(50))
    assert len({e.key for e in eps}) == len(eps)
    # Table 6: one MCSI policy per teacher, each on R1-R4 from both sources
    table6 = [e for u in units for e in u.episodes if "mcsi_teachers" in u.experiments[e.key]]
    assert len(table6) == 2 * 2 * 4 * 10 * 50 and {e.policy for e in table6} == {"mcsi-grammar", "mcsi-handwritten"}
    table5 = [e for u in units for e in u.episodes if "teacher" in u.experiments[e.key]]
    assert len(table5) == 2 * 3 * 4 * 10 * 50


def test_a_policy_trains_to_the_same_weights_whatever_ran_before(tmp_path):
    """A resumed run trains only the policies that are missing; each must come out as in a full run."""
    import torch

    from rss_gym.benchmark.pipeline import demos_for, train_policy

    config = load_config(TINY)
    demos = demos_for("goal", config, tmp_path, workers=1, progress=False)
    job = next(j for j in policy_jobs(config) if j.name == "base")
    first = train_policy(job, [demos], tmp_path / "a", config, progress=False)
    torch.rand(1000)  # whatever drew random numbers before
    second = train_policy(job, [demos], tmp_path / "b", config, progress=False)
    assert (first / "model.safetensors").read_bytes() == (second / "model.safetensors").read_bytes()


def test_training_waves_put_independent_policies_side_by_side_and_adapted_ones_after_their_parents():
    from rss_gym.benchmark.config import Dagger
    from rss_gym.benchmark.plan import training_waves

    quick = load_config(None)
    waves = training_waves(quick, workers=2, cores=2)
    assert [([j.name for j in w], t) for w, t in waves] == [(["base", "mcsi"], 1)]
    assert [t for _, t in training_waves(quick, workers=2, cores=4)] == [2]
    assert [([j.name for j in w], t) for w, t in training_waves(quick, workers=1, cores=2)] == [
        (["base"], 2),
        (["mcsi"], 2),
    ]
    with_dagger = dataclasses.replace(quick, dagger=Dagger(1, 1, 10, "retrain", 0.5, 0.5))
    assert [len(w) for w, _ in training_waves(with_dagger, workers=2, cores=2)] == [1, 1], (
        "DAgger's rollouts take the workers"
    )

    tiny = load_config(TINY)
    waves = training_waves(tiny, workers=2, cores=2)
    place = {(j.suite, j.name): i for i, (w, _) in enumerate(waves) for j in w}
    assert sorted(place) == sorted((j.suite, j.name) for j in policy_jobs(tiny))
    adapted = [j for j in policy_jobs(tiny) if j.init_from]
    assert adapted and all(place[(j.suite, j.name)] > place[(j.suite, j.init_from)] for j in adapted)
    # with DAgger, only the shared policies (which run it) train alone; a suite's own still side by side
    dagger_waves = training_waves(dataclasses.replace(tiny, dagger=Dagger(1, 1, 10, "retrain", 0.5, 0.5)), 2, 2)
    assert all(len(w) == 1 and t == 2 for w, t in dagger_waves if any(j.suite == "all" for j in w))
    assert any(len(w) > 1 and t == 1 for w, t in dagger_waves)


def test_a_policy_of_a_wave_trained_again_alone_comes_out_to_the_same_bytes(tmp_path):
    """A resumed run trains only the policies missing from a wave, in the driver: each must get the
    weights it got side by side with the others in a spawned process."""
    from rss_gym.benchmark.pipeline import demos_for, train_policies

    config = load_config(TINY)
    demos = {"goal": demos_for("goal", config, tmp_path, workers=1, progress=False)}
    policies = tmp_path / "policies"
    said = []
    train_policies(config, demos, policies, workers=2, progress=False, log=said.append)
    assert any("side by side" in m for m in said), said
    weights = {p: p.read_bytes() for p in policies.glob("*/*/model.safetensors")}
    assert len(weights) == len(policy_jobs(config))
    again = next(p for p in weights if p.parent.name == "mcsi")
    shutil.rmtree(again.parent)
    said.clear()
    train_policies(config, demos, policies, workers=2, progress=False, log=said.append)
    assert not any("side by side" in m for m in said), "only the missing policy is trained"
    assert again.read_bytes() == weights[again]
    assert {p: p.read_bytes() for p in policies.glob("*/*/model.safetensors")} == weights


def test_evaluate_and_rss_gym_eval_run_the_same_episodes(tmp_path):
    """The Python API and the CLI seed an episode by its full spec: the same rows, parameters included."""
    from benchmark_fixtures.user_policy import make

    from rss_gym.evaluation import evaluate

    rows = run_eval("benchmark_fixtures.user_policy:make", tmp_path / "cli", "Origin,M2,M6", "1.0")
    policy = make()

    def act(batch):
        import torch

        obs = {"state": torch.as_tensor(np.asarray(batch["state"])).float(), "instruction": list(batch["instruction"])}
        return policy(obs).numpy()

    for label, name, params in (("Origin", "origin", None), ("M2", "mask", {"p": 0.2}), ("M6", "mask", {"p": 0.6})):
        api = evaluate(act, "goal", episodes_per_task=1, perturbation=name, perturbation_params=params, num_envs=5)
        cli_rows = sorted((r for r in rows if r.perturbation == label), key=lambda r: r.task)
        assert [(e.task, e.seed, e.instruction, e.success, e.steps, e.actions_digest) for e in api] == [
            (r.task, r.seed, r.instruction, r.success, r.steps, r.actions_digest) for r in cli_rows
        ]
    m2, m6 = (sorted(r.seed for r in rows if r.perturbation == p) for p in ("M2", "M6"))
    assert m2 != m6  # parameters are part of the episode's identity


def test_evaluate_raises_the_policys_error_rather_than_count_it_a_failure():
    """A policy that raises (say, trained on states of another layout) is not a policy at 0%."""
    from rss_gym.evaluation import evaluate

    calls = []

    def act(batch):
        calls.append(len(batch["instruction"]))
        if len(calls) > 3:
            raise ValueError("size of tensor a (184) must match the size of tensor b (248)")
        return np.zeros((len(batch["instruction"]), 4), dtype=np.float32)

    with pytest.raises(
        RuntimeError,
        match=r"2 of 2 episodes raised; the first, goal/policy/gamma1/origin/task0/init0: ValueError: size of tensor a \(184\)",
    ):
        evaluate(act, "goal", tasks=[0], episodes_per_task=2, num_envs=2)
    assert evaluate(lambda b: np.zeros((len(b["instruction"]), 4)), "goal", tasks=[0], episodes_per_task=1)


def test_flow_steps_reach_the_call_and_leave_the_cached_policy_as_it_is():
    import torch

    from rss_gym.evaluation.policy_source import Actor
    from rss_gym.policies import PolicyConfig, build_policy

    policy = build_policy(PolicyConfig(head="flow", state_dim=184, horizon=4, hidden=32, flow_steps=10)).eval()
    actor = Actor(policy)
    batch = {"state": np.random.default_rng(0).normal(size=(3, 184)).astype(np.float32), "instruction": ["a", "b", "c"]}
    counted = []
    velocity = policy.velocity
    policy.velocity = lambda *a, **k: counted.append(1) or velocity(*a, **k)
    for steps in (2, 5):
        counted.clear()
        torch.manual_seed(0)
        actor.act_fn(1.0, flow_steps=steps)(batch)
        assert len(counted) == steps
    assert policy.config.flow_steps == 10  # a worker's cached policy is not changed
    counted.clear()
    actor.act_fn(1.5, flow_steps=3)(batch)  # steered: one doubled velocity call per step
    assert len(counted) == 3 and policy.config.flow_steps == 10
    with pytest.raises(ValueError, match="needs a flow policy"):
        Actor(build_policy(PolicyConfig(head="gaussian", state_dim=184, hidden=32))).act_fn(1.0, flow_steps=2)


def test_evaluate_rss_gym_eval_and_the_benchmark_give_the_same_rows(tiny_run, tmp_path):
    """One episode, one seed, one row: the Python API, the CLI and the benchmark run the same
    episodes (parameterised perturbations included) and record the same outcomes."""
    from rss_gym.evaluation import evaluate
    from rss_gym.evaluation.policy_source import load_actor

    ckpt = tiny_run / "policies" / "all" / "base"
    bench = [
        r
        for r in read_rows(tiny_run / "results.jsonl")
        if r.policy == "base" and r.perturbation in ("Origin", "M4") and r.gamma in (1.0, 1.5)
    ]
    cli_rows = run_eval(str(ckpt), tmp_path / "cli", "Origin,M4", "1.0,1.5")
    actor = load_actor(str(ckpt))
    api = [
        (row, gamma)
        for gamma in (1.0, 1.5)
        for name, params in (("origin", None), ("mask", {"p": 0.4}))
        for row in evaluate(actor.act_fn(gamma), "goal", episodes_per_task=1, perturbation=name,
                            perturbation_params=params, num_envs=10)
    ]  # fmt: skip

    def outcome(r, gamma=None):
        g = r.gamma if gamma is None else gamma
        return (r.suite, r.task, r.init_state, r.perturbation_spec, g, r.seed, r.instruction, r.success, r.steps)

    assert len(bench) == 40 and {r.perturbation_spec for r in bench} == {"origin", "mask:p=0.4"}
    assert sorted(map(outcome, bench)) == sorted(map(outcome, cli_rows)) == sorted(outcome(r, g) for r, g in api)
    # the actions to the bit where the lockstep batches hold the same episodes (the CLI's batch of 10
    # is one cell; a policy's float results depend on its batch, so the benchmark's units may differ)
    assert sorted((*outcome(r), r.actions_digest) for r in cli_rows) == sorted(
        (*outcome(r, g), r.actions_digest) for r, g in api
    )
    assert len({r.seed for r in bench}) == 20  # the seed is the episode's: the same at every gamma
    # the digests tell the steered path from the plain one: a wrong steering path cannot pass (the
    # quick preset's tokens head executes the most likely bin, which steering need not move in every
    # episode; a path that did not steer would move it in none)
    digest = {(r.task, r.perturbation_spec, r.gamma): r.actions_digest for r in bench}
    changed = [digest[(t, p, 1.0)] != digest[(t, p, 1.5)] for t, p, g in digest if g == 1.0]
    assert sum(changed) >= len(changed) // 2, changed


def test_the_report_of_rss_gym_eval_shows_every_gamma_its_rows_hold(tmp_path):
    run_eval("benchmark_fixtures.user_policy:make", tmp_path / "g", "Origin", "1.0,1.5,2.0")
    report = (tmp_path / "g" / "report.md").read_text()
    section = report.split("\n## Steering-coefficient ablation\n")[1].split("\n## ")[0]
    assert "Not run" not in section
    assert all(f"| {g} |" in section for g in ("1.0 (no steering)", "1.5", "2.0"))


def test_estimate_prints_the_plan_and_runs_nothing(tmp_path):
    out = finish(cli("benchmark", "--config", str(TINY), "--name", "planned", "--runs", str(tmp_path), "--estimate"))
    assert "plan: 20 demonstrations, 9 policies (230 optimizer steps), 278 episodes" in out
    assert "estimate on this machine, 2 worker(s)" in out and "in the cache)" not in out
    assert list(tmp_path.iterdir()) == []


def test_the_estimate_of_a_run_whose_demos_are_on_disk_counts_no_time_for_them(tiny_run):
    # the tiny run kept its demos in its own folder: the same plan there collects nothing
    again = finish(
        cli("benchmark", "--config", str(TINY), "--name", "tiny", "--runs", str(tiny_run.parent), "--estimate")
    )
    assert "plan: 20 demonstrations, 9 policies (230 optimizer steps), 278 episodes" in again
    assert "demos 0 s (goal in the cache)," in again


def test_eval_with_a_guard_runs_guarded_ras_as_its_own_method_of_the_checkpoints_training(tiny_run, tmp_path):
    """``rss-gym eval --guard`` (guarded RAS as a method of its own): an MCSI checkpoint's steered rows
    are "+guarded RAS & MCSI", keyed apart from plain RAS, steered differently from it, and
    ``rss-gym compare --against`` measures them from the benchmark run's base on the same cells."""
    from rss_gym.benchmark.compare import Run, render_comparison

    ckpt = str(tiny_run / "policies" / "all" / "mcsi")
    args = ["--suites", "goal", "--perturbations", "M4", "--gammas", "1.0,1.5", "--episodes", "1", "--workers", "1"]
    guarded_dir, plain_dir = tmp_path / "guarded", tmp_path / "plain"
    finish(cli("eval", "--policy", ckpt, *args, "--guard", "0.05", "--out", str(guarded_dir)))
    guarded, plain = read_rows(guarded_dir / "results.jsonl"), run_eval(ckpt, plain_dir, "M4", "1.0,1.5")
    assert {r.method for r in guarded} == {"+MCSI", "+guarded RAS & MCSI"}
    assert {r.method for r in plain} == {"+MCSI", "+RAS & MCSI"}
    steered = sorted((r for r in guarded if r.gamma == 1.5), key=lambda r: r.task)
    assert len(steered) == 10 and all(r.guard == 0.05 and "/guard0.05/" in r.key for r in steered)
    assert all(r.guard is None for r in guarded if r.gamma == 1.0)
    assert json.loads((guarded_dir / "run.json").read_text())["config"]["guard"] == 0.05
    # the guard reaches the steering: the actions differ from plain RAS's (in some episodes: the
    # tokens head executes the most likely bin, which a guard need not move; a guard that did not
    # reach the steering would move it in none), while the unsteered episodes are the same
    # episodes to the bit
    ras = {r.task: r.actions_digest for r in plain if r.gamma == 1.5}
    assert any(r.actions_digest != ras[r.task] for r in steered)
    unsteered = lambda rows: sorted((r.task, r.actions_digest) for r in rows if r.gamma == 1.0)  # noqa: E731
    assert unsteered(guarded) == unsteered(plain)
    # the benchmark's MCSI rows are this checkpoint's: compare measures the guarded rows from its base
    text = render_comparison([Run(guarded_dir)], against=Run(tiny_run))
    pooled = text.split("### Table 1, all suites pooled")[1].split("###")[0]
    header, _, row = pooled.strip().splitlines()
    assert header.endswith("| +guarded RAS & MCSI |") and "(+0.0 [" in row.split(" | ")[-1]  # both fail everywhere
    assert "+guarded RAS" not in render_comparison([Run(tiny_run)])  # no column where no run has it
    # a resume with another guard is refused, naming it
    p = cli("eval", "--policy", ckpt, *args, "--guard", "0.1", "--resume", "--out", str(guarded_dir))
    out = p.communicate(timeout=120)[0].decode()
    assert p.returncode != 0 and "config.guard" in out


def test_a_resume_refuses_a_run_started_with_other_experts(tmp_path):
    """The experts' revision is part of a run's plan: a run started before a change to the scripted
    experts holds demonstrations and policies of the old ones, and resuming it would mix the two."""
    from rss_gym.benchmark.pipeline import prepare_run
    from rss_gym.envs.scripted_expert import EXPERT_REVISION

    config, run = load_config(TINY), tmp_path / "run"
    meta = prepare_run(run, config, resume=False)
    assert meta["expert_revision"] == EXPERT_REVISION
    assert prepare_run(run, config, resume=True) == meta
    for older, revision in (
        ({**meta, "expert_revision": EXPERT_REVISION - 1}, EXPERT_REVISION - 1),
        ({k: v for k, v in meta.items() if k != "expert_revision"}, 1),
    ):
        (run / "run.json").write_text(json.dumps(older))
        with pytest.raises(
            ValueError, match=f"experts' revision {revision}, and this rss-gym's are revision {EXPERT_REVISION}"
        ):
            prepare_run(run, config, resume=True)
