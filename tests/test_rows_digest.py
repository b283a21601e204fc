"""benchmarks/rows_digest.py: the digest that checks a change leaves a run's rows as they were."""

import hashlib
import importlib.util
import json
from pathlib import Path

ROW = {
    "actions_digest": "c5ecf9368329ae5e", "adapt_steps": None, "error": None, "experiments": ["destructive"],
    "flow_steps": None, "gamma": 1.0, "head": "gaussian", "init_state": 0,
    "instruction": "put the red cube on the plate", "instruction_original": "put the red cube on the plate",
    "key": "goal/base/gamma1/origin/task0/init0", "method": "base", "perturbation": "Origin",
    "perturbation_params": {}, "perturbation_spec": "origin", "policy": "base", "seed": 2521922669, "steps": 24,
    "success": True, "suite": "goal", "task": 0, "task_id": "goal_00", "training": "base",
    "unit": "goal/base/gamma1/0", "wall_time": 0.71,
}  # fmt: skip


_SPEC = importlib.util.spec_from_file_location(
    "rows_digest", Path(__file__).parents[1] / "benchmarks" / "rows_digest.py"
)
rows_digest = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(rows_digest)


def _digest(tmp_path: Path, name: str, *rows: dict) -> str:
    file = tmp_path / f"{name}.jsonl"
    file.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return rows_digest.digest(str(file))[1]


def test_a_key_added_to_the_rows_later_leaves_the_digest_of_a_run_as_it_was(tmp_path):
    # What the digest of this row was before rows had a "guard" (the rows' JSON, sorted, without
    # wall time and measures): docs quote such digests, and adding a key must not change them.
    content = {k: v for k, v in ROW.items() if k != "wall_time"}
    before_the_key = hashlib.sha256((json.dumps(content, sort_keys=True) + "\n").encode()).hexdigest()
    assert _digest(tmp_path, "before", ROW) == before_the_key
    assert _digest(tmp_path, "after", {**ROW, "guard": None, "measures": {"null_input": 0.0}}) == before_the_key
    # the wall time and measures are not results; a guard, a success or an action digest are
    assert _digest(tmp_path, "timed", {**ROW, "wall_time": 9.0, "measures": {"null_input": 1.0}}) == before_the_key
    assert _digest(tmp_path, "guarded", {**ROW, "guard": 0.3}) != before_the_key
    assert _digest(tmp_path, "failed", {**ROW, "success": False}) != before_the_key
    assert _digest(tmp_path, "acted", {**ROW, "actions_digest": "0000000000000000"}) != before_the_key
