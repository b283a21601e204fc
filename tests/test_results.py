"""results.jsonl: typed rows written and read back, old files read, a torn last line dropped."""

import dataclasses
import json

import pytest

from rss_gym.evaluation.results import EpisodeRow, ResultsLog, read_rows


def row(key: str, **changes) -> EpisodeRow:
    fields = dict(
        key=key, experiments=["destructive"], suite="goal", task=3, task_id="goal_03", init_state=1,
        perturbation="M4", perturbation_spec="mask:p=0.4", perturbation_params={"p": 0.4},
        instruction_original="press the button", instruction="press <MASK> button", policy="base",
        training="base", head="gaussian", adapt_steps=None, gamma=1.5, method="+RAS", flow_steps=None,
        seed=12345, success=True, steps=87, wall_time=0.4321, error=None, unit="goal/base/u0",
    )  # fmt: skip
    return EpisodeRow(**{**fields, **changes})


def test_rows_round_trip_and_are_written_as_sorted_json(tmp_path):
    path = tmp_path / "results.jsonl"
    rows = [row("a"), row("b", success=False, error="env crashed", adapt_steps=10, flow_steps=4)]
    with ResultsLog(path) as log:
        assert log.write([*rows, row("a", steps=1)]) == 2  # a key already written is skipped
    assert read_rows(path) == rows
    lines = path.read_text().splitlines()
    assert lines == [json.dumps(dataclasses.asdict(r), sort_keys=True) for r in rows]
    assert set(json.loads(lines[0])) == {f.name for f in dataclasses.fields(EpisodeRow)}


def test_an_unknown_or_missing_key_is_an_error_naming_it(tmp_path):
    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps({**dataclasses.asdict(row("a")), "colour": "red"}) + "\n")
    with pytest.raises(ValueError, match="colour"):
        read_rows(path)
    data = dataclasses.asdict(row("a"))
    del data["unit"]
    path.write_text(json.dumps(data) + "\n")
    with pytest.raises(ValueError, match="unit"):
        read_rows(path)


def test_a_truncated_last_line_is_dropped_and_cut_off_before_appending(tmp_path):
    path = tmp_path / "results.jsonl"
    with ResultsLog(path) as log:
        log.write([row("a"), row("b")])
    with path.open("a") as f:
        f.write(row("c").to_json()[:40])  # what kill -9 mid-write leaves
    assert [r.key for r in read_rows(path)] == ["a", "b"]
    with ResultsLog(path) as log:
        log.write([row("c", steps=4)])
    assert [(r.key, r.steps) for r in read_rows(path)] == [("a", 87), ("b", 87), ("c", 4)]
