import dataclasses
import doctest
import itertools
import json

import pytest

from rss_gym.benchmark import stats
from rss_gym.benchmark.report import render_report, write_report
from rss_gym.benchmark.stats import newcombe_diff, wilson
from rss_gym.evaluation.results import EpisodeRow

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_keys = itertools.count()

METHOD_FIELDS = {  # method: (policy, training, gamma)
    "base": ("base", "base", 1.0),
    "+RAS": ("base", "base", 2.0),
    "+MCSI": ("mcsi", "mcsi", 1.0),
    "+RAS & MCSI": ("mcsi", "mcsi", 2.0),
}


def episodes(successes, n, *, method="base", experiment="destructive", suite="spatial", perturbation="Origin", **extra):
    """``n`` episode rows of one cell, the first ``successes`` of them successful; init_state numbers them."""
    policy, training, gamma = METHOD_FIELDS[method]
    rows = []
    for i in range(n):
        row = {
            "key": f"ep{next(_keys)}",
            "experiments": [experiment],
            "suite": suite,
            "task": 0,
            "task_id": f"{suite}_00",
            "init_state": i,
            "perturbation": perturbation,
            "perturbation_spec": "none",
            "perturbation_params": {},
            "instruction_original": "put the red cube on the plate",
            "instruction": "put the red cube on the plate",
            "policy": policy,
            "training": training,
            "head": "gaussian",
            "adapt_steps": None,
            "gamma": gamma,
            "method": method,
            "flow_steps": None,
            "seed": 0,
            "success": i < successes,
            "steps": 100,
            "wall_time": 0.5,
            "error": None,
            "unit": "unit0",
        }
        rows.append(EpisodeRow(**{**row, **extra}))
    return rows


META = {
    "name": "unit",
    "gamma": 2.0,
    "columns": {"destructive": ["Origin", "Blank"], "obfuscated": ["R0", "R1"]},
    "config": {},
    "versions": {"rss-gym": "0.1.0"},
    "seed": 0,
    "preset": "quick",
}


def destructive_rows():
    """Two suites, two columns. Pooled: base Origin 14/20, Blank 6/20; +RAS Origin 16/20, Blank 18/20;
    +MCSI equal to base."""
    rows = []
    for suite in ("spatial", "goal"):
        rows += episodes(7, 10, suite=suite, perturbation="Origin")
        rows += episodes(3, 10, suite=suite, perturbation="Blank")
        rows += episodes(8, 10, method="+RAS", suite=suite, perturbation="Origin")
        rows += episodes(9, 10, method="+RAS", suite=suite, perturbation="Blank")
        rows += episodes(7, 10, method="+MCSI", suite=suite, perturbation="Origin")
        rows += episodes(3, 10, method="+MCSI", suite=suite, perturbation="Blank")
    return rows


def section(report, heading):
    """The lines after the line ``heading`` up to the next heading of the same or a higher level."""
    level = len(heading.split(" ")[0])
    lines = report[report.index(heading + "\n") :].splitlines()[1:]
    end = next((i for i, line in enumerate(lines) if line.startswith("#") and len(line.split(" ")[0]) <= level), None)
    return "\n".join(lines[:end])


def table_line(text, first_cell):
    return next(line for line in text.splitlines() if line.startswith(f"| {first_cell} |"))


def interval_text(s, n):
    low, high = wilson(s, n)
    return f"[{round(100 * low)}–{round(100 * high)}]"


def test_wilson_known_values():
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)
    assert doctest.testmod(stats).failed == 0


def test_newcombe_interval():
    low, high = newcombe_diff(45, 50, 10, 50)
    assert low < 0.7 < high and low > 0
    low, high = newcombe_diff(5, 10, 5, 10)
    assert low < 0 < high
    # Newcombe (1998), example (a), method 10.
    assert newcombe_diff(56, 70, 48, 80) == pytest.approx((0.0524, 0.3339), abs=1e-4)


def test_table_1_cells_changes_bold_and_suites():
    report = render_report(destructive_rows(), META)
    table = section(report, "## Table 1: destructive perturbations")
    main = table.split("###")[0]
    assert table_line(main, "Method") == "| Method | Origin | Blank | Average |"
    base, ras, mcsi = (table_line(main, m) for m in ("base", "+RAS", "+MCSI"))
    assert f"| 70.0 {interval_text(14, 20)} |" in base
    assert f"| **80.0** (+10.0) {interval_text(16, 20)} |" in ras
    assert f"| **90.0** (+60.0) {interval_text(18, 20)} |" in ras
    assert f"| 70.0 (+0.0) {interval_text(14, 20)} |" in mcsi
    # Average: mean of the column rates, interval over the row's pooled episodes.
    assert ras.endswith(f"| **85.0** (+35.0) {interval_text(34, 40)} |")
    assert base.endswith(f"| 50.0 {interval_text(20, 40)} |")
    assert "Episodes per cell: 20." in main
    for suite in ("spatial", "goal"):
        per_suite = section(report, f"### Table 1: destructive perturbations: suite `{suite}`")
        assert f"| **80.0** (+10.0) {interval_text(8, 10)} |" in table_line(per_suite, "+RAS")
        assert "Episodes per cell: 10." in per_suite
    assert "### Table 1: destructive perturbations: suite `object`" not in report


def test_findings_verdicts():
    report = render_report(destructive_rows(), META)
    findings = section(section(report, "## Findings"), "### Table 1 (destructive)")
    ras = next(line for line in findings.splitlines() if line.startswith("- **+RAS** vs base"))
    assert "85.0% (34/40) vs 50.0% (20/40)" in ras and "+35.0 pp" in ras and ras.endswith(": helped.")
    assert "Per column: helped in Blank; hurt in none." in findings
    mcsi = next(line for line in findings.splitlines() if line.startswith("- **+MCSI** vs base"))
    assert mcsi.endswith(": no clear difference at this sample size.")
    assert "Intervals are 95% Wilson" in report and "quick preset" in report


def test_steered_rows_at_other_gamma_stay_out_of_the_main_table():
    rows = destructive_rows() + episodes(0, 10, method="+RAS", perturbation="Origin", gamma=3.0)
    table = section(render_report(rows, META), "## Table 1: destructive perturbations")
    assert "**80.0** (+10.0)" in table_line(table, "+RAS")
    assert "10 episodes of this experiment at other γ values are not shown." in table


def test_an_average_over_fewer_columns_is_not_compared():
    rows = episodes(4, 10, experiment="obfuscated", perturbation="R0")
    rows += episodes(6, 10, experiment="obfuscated", perturbation="R1")
    rows += episodes(7, 10, experiment="obfuscated", perturbation="R0", method="+RAS & MCSI")
    table = section(render_report(rows, META), "## Table 2: obfuscated instructions")
    assert table_line(table, "+RAS & MCSI").endswith(f"| – | 70.0† {interval_text(7, 10)} |")
    assert table_line(table, "base").endswith(f"| **50.0** {interval_text(10, 20)} |")
    assert "† Average over only the columns" in table


def test_origin_per_task_names_the_task_a_suite_rate_hides():
    # goal: task 0 at 5/5 and task 1 (a push) at 1/5 under base: the suite's 60% hides a task at 20%.
    # Blank episodes and +RAS at another gamma are not Origin at the main gamma: they stay out.
    rows = episodes(5, 5, suite="goal") + episodes(
        1, 5, suite="goal", task=1, task_id="goal_01", instruction_original="push the red | cube left"
    )
    rows += episodes(3, 5, method="+MCSI", suite="goal") + episodes(
        5, 5, method="+MCSI", suite="goal", task=1, task_id="goal_01"
    )
    rows += episodes(0, 5, suite="goal", perturbation="Blank")
    rows += episodes(0, 5, method="+RAS", suite="goal", gamma=3.0)
    table = section(render_report(rows, META), "## Origin per task")
    assert "| goal | goal_00 | put the red cube on the plate | 5/5 | 3/5 |" in table
    assert "| goal | goal_01 | push the red \\| cube left | 1/5 | 5/5 |" in table
    assert "- base: lowest task `goal_01` 1/5 (20%); 1 of 2 tasks under 70%: `goal_01` 1/5" in table
    assert "- +MCSI: lowest task `goal_00` 3/5 (60%); 1 of 2 tasks under 70%: `goal_00` 3/5" in table
    assert "+RAS" not in table
    assert "## Origin per task" not in render_report(episodes(3, 5, perturbation="Blank"), META)


def test_error_rows_are_failures_and_reported():
    rows = episodes(5, 5) + episodes(5, 5, perturbation="Blank")
    messages = ("CUDA out of memory", "env crashed\ntraceback...")
    rows[:2] = [dataclasses.replace(row, error=m) for row, m in zip(rows[:2], messages, strict=True)]
    report = render_report(rows, META)
    assert f"| **60.0** {interval_text(3, 5)} |" in table_line(
        section(report, "## Table 1: destructive perturbations"), "base"
    )
    errors = section(report, "## Errors")
    assert "Episodes that ended in an error: 2." in errors
    assert f"- `{rows[0].key}`: CUDA out of memory" in errors and "env crashed" in errors
    assert "traceback" not in errors
    assert "Episodes: 10, of which 2 ended in an error" in report


def test_missing_experiments_are_not_run_and_meta_may_be_empty():
    report = render_report(destructive_rows(), {})
    for heading, experiment in [
        ("## Table 2: obfuscated instructions", "obfuscated"),
        ("## Steering-coefficient ablation", "gamma"),
        ("## Denoising-steps ablation", "flow_steps"),
    ]:
        assert f"Not run: no episodes of experiment `{experiment}`." in section(report, heading)
    # Without run.json the columns follow the rows and the main γ is the steered episodes' one.
    assert "| Method | Origin | Blank | Average |" in report and "γ = 2.0" in report
    assert render_report(destructive_rows(), {}) == report


def test_ablation_tables():
    rows = []
    for gamma, s in ((1.0, 3), (2.0, 8), (4.0, 5)):
        rows += episodes(s, 10, experiment="gamma", gamma=gamma, method="base" if gamma == 1.0 else "+RAS")
    rows += episodes(4, 10, experiment="flow_steps", method="+RAS", head="flow", flow_steps=10)
    rows += episodes(6, 10, experiment="flow_steps", method="+RAS", head="flow", flow_steps=2)
    report = render_report(rows, META)
    gamma = section(report, "### base + RAS")
    assert [line.split(" |")[0] for line in gamma.splitlines() if line.startswith("| ")][1:] == [
        "| 1.0 (no steering)",
        "| 2.0",
        "| 4.0",
    ]
    assert "| **80.0** " in table_line(gamma, "2.0")
    flow = section(report, "## Denoising-steps ablation")
    assert "Method `+RAS` at γ = 2.0" in flow
    assert flow.index("| 2 |") < flow.index("| 10 |") and "| **60.0** " in table_line(flow, "2")
    assert "base + RAS, γ = 2.0** vs γ = 1.0" in report


def full_rows():
    rows = destructive_rows()
    for gamma, s in ((1.0, 3), (2.0, 8)):
        rows += episodes(s, 10, experiment="gamma", gamma=gamma, method="base" if gamma == 1.0 else "+RAS")
    rows += episodes(6, 10, experiment="flow_steps", head="flow", flow_steps=4, perturbation="Blank")
    rows += episodes(7, 10, experiment="flow_steps", head="flow", flow_steps=8, perturbation="Blank")
    for steps, s in ((10, 2), (100, 5), (1000, 8)):
        rows += episodes(s, 10, experiment="ood", adapt_steps=steps, perturbation="Simple")
        rows += episodes(min(10, s + 1), 10, experiment="ood", method="+RAS", adapt_steps=steps, perturbation="Simple")
    return rows


def test_write_report_writes_markdown_and_pngs(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    text = "".join(r.to_json() + "\n" for r in full_rows())
    (run / "results.jsonl").write_text(text + '{"key": "cut", "succ')  # a run killed mid-write
    (run / "run.json").write_text(json.dumps(META))
    (run / "videos").mkdir()
    (run / "videos" / "spatial_00_Origin.mp4").write_bytes(b"")

    path = write_report(run)
    assert path == run / "report.md"
    report = path.read_text()
    assert f"- Episodes: {len(full_rows())}" in report
    assert "[spatial_00_Origin.mp4](videos/spatial_00_Origin.mp4)" in report
    assert "| Method | 10-steps | 100-steps | 1000-steps | Average |" in report
    expected = [
        "success_by_perturbation_destructive.png",
        "gamma_ablation_base.png",
        "flow_steps_ablation.png",
        "ood_adaptation.png",
    ]
    assert sorted(p.name for p in (run / "plots").iterdir()) == sorted(expected)
    for name in expected:
        data = (run / "plots" / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 1000
        assert f"(plots/{name})" in report
    assert "success_by_perturbation_obfuscated" not in report


# What a new user meets: every cell reported, planned tables only, honest times and words


def _eval_rows(run):
    """Rows for every episode of an EvalRun's plan (all failures), as its units label them."""
    from rss_gym.evaluation.execution import episode_row
    from rss_gym.evaluation.rollouts import EpisodeResult

    rows = []
    for unit in run.units():
        for e in unit.episodes:
            result = EpisodeResult(
                e.episode.suite, e.episode.task, "t", e.episode.init_state, e.episode.perturbation, "x", "x",
                e.episode.task % 2 == 0, 120, 1.0, e.episode.seed,
            )  # fmt: skip
            rows.append(episode_row(unit, e, result))
    return rows


def test_an_eval_report_shows_every_cell_it_ran_and_no_table_it_did_not_plan(tmp_path):
    from rss_gym.benchmark import EvalRun

    run = EvalRun("p", ["goal"], ["Origin", "M4", "R1"], [1.0, 1.5, 2.0], episodes_per_task=1)
    rows = _eval_rows(run)
    assert all(r.experiments for r in rows)  # R1 at gamma 2 too
    report = render_report(rows, run.meta(tmp_path))
    assert "Not run" not in report
    cells = report.split("\n## Every cell run\n")[1].split("\n## ")[0]
    for gamma in ("1.0 (no steering)", "1.5", "2.0"):
        line = next(x for x in cells.splitlines() if x.startswith(f"| policy, {gamma} |"))
        assert line.count("[") == 4  # Origin, M4, R1 and the average
    gamma = report.split("\n## Steering-coefficient ablation\n")[1].split("\n## ")[0]
    assert "| γ | Origin | M4 | R1 | Average |" in gamma  # R1 has its column there
    for absent in ("Table 4", "Table 5", "Table 6", "Denoising-steps"):
        assert absent not in report
    one = EvalRun("p", ["goal"], ["Origin"], [1.0], episodes_per_task=1)
    report = render_report(_eval_rows(one), one.meta(tmp_path))
    assert "## Table 2" not in report and "Steering-coefficient" not in report and "Not run" not in report


def test_the_null_convention_comes_from_the_checkpoint_when_the_run_does_not_record_it(tmp_path):
    from rss_gym.policies import PolicyConfig, build_policy, save_policy

    ckpt = save_policy(build_policy(PolicyConfig(head="gaussian", state_dim=8, hidden=8)), tmp_path / "ckpt")
    assert json.loads((ckpt / "config.json").read_text())["policy"]["null_instruction"] == "token"
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    rows = episodes(1, 2, suite="goal")
    (run_dir / "results.jsonl").write_text("".join(r.to_json() + "\n" for r in rows))
    (run_dir / "run.json").write_text(json.dumps({"name": "r", "preset": "eval", "policy": str(ckpt)}))
    report = write_report(run_dir).read_text()
    assert "- Null instruction: token: a dedicated learned token (condition dropout not recorded)" in report
    assert "- Regime: gaussian, token null" in report
    trained = {"train": {"cond_dropout": 0.0}, "policy": {**json.loads((ckpt / "config.json").read_text())["policy"]}}
    (ckpt / "config.json").write_text(
        json.dumps({**trained, "policy": {**trained["policy"], "null_instruction": "empty"}})
    )
    report = write_report(run_dir).read_text()
    assert "- Null instruction: untrained: the empty instruction, never seen in training" in report


def test_the_header_gives_the_elapsed_evaluation_time_not_a_sum_over_episodes(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    rows = episodes(1, 10, suite="goal")  # 10 x 0.5 s of wall_time
    (run_dir / "results.jsonl").write_text("".join(r.to_json() + "\n" for r in rows))
    (run_dir / "timings.json").write_text(json.dumps({"eval": 2.25}))
    report = write_report(run_dir).read_text()
    assert "- Evaluation time, elapsed: 2.2 s (0:00:02)" in report and "summed over episodes" not in report
    (run_dir / "timings.json").unlink()
    assert "- Evaluation time: not recorded" in write_report(run_dir).read_text()


def test_the_report_sets_each_stage_s_estimate_beside_what_it_took_and_the_rates_behind_it():
    rates = {
        "demo": {"goal": 0.031},
        "env_step": {"goal": 0.00068},
        "train_step": {"tokens": {"1": 0.048}},
        "eval_overhead": 0.00018,
        "steered_overhead": 0.00022,
        "slowdown": 1.21,
        "train_device": "cpu",
    }
    seconds = {"demos": 60.0, "train": 300.0, "eval_low": 100.0, "eval_high": 400.0, "videos": 0.0}
    timings = {"demos": 72.0, "train": 330.0, "eval": 420.0, "videos": 0.0}
    meta = {"timings": {**timings, "estimate": {"workers": 2, "seconds": seconds, "rates": rates}}}
    cost = section(render_report(episodes(1, 10, suite="goal"), meta), "## What the run cost")
    assert "| demonstrations | 1.0 min | 1.2 min | 1.20 |" in cost
    assert "| training (on cpu) | 5.0 min | 5.5 min | 1.10 |" in cost
    assert "| evaluation | 1.7 min-6.7 min | 7.0 min | 1.05 of the high end, over the range |" in cost
    assert "| videos |" not in cost  # nothing filmed
    assert "goal 0.68 ms" in cost and "tokens: 1 thread(s) 0.048 s" in cost and "1.21x as long as alone" in cost
    assert "What the run cost" not in render_report(episodes(1, 10, suite="goal"), {"timings": {"eval": 2.0}})


def test_report_wording_one_suite_nothing_steered_the_mask_token_and_typo():
    from rss_gym.benchmark import EvalRun
    from rss_gym.evaluation.rollouts import _error

    run = EvalRun("p", ["goal"], ["Origin", "M4", "typo"], [1.0], episodes_per_task=1)
    report = render_report(_eval_rows(run), run.meta(__import__("pathlib").Path("x")))
    table = report.split("\n## Table 1")[1]
    assert "Suite `goal`; no steered method in these episodes." in table
    assert "All suites pooled" not in report and "γ = 1.0." not in table.split("\n|")[0]
    assert "replaced by `<MASK>` with probability p = 0.4" in report and "``token``" not in report
    assert "Columns outside the destructive set: `typo` (noise; keeps the task's meaning)." in table
    try:
        raise RuntimeError("this policy always fails")
    except RuntimeError as e:
        message = _error(e)
    assert message.count("this policy always fails") == 1 and " | " not in message
    assert message.startswith("RuntimeError: this policy always fails (at test_report.py:")
