"""The README's (and docs/'s) Python blocks run as written and show what they print.

Every ```python block of a file runs, in order, in one namespace, in a scratch folder holding
what the blocks read (small demonstration files, a checkpoint at the path the README names, a
small benchmark config as ``my.yaml``). Where a block would run long, ``SMALLER`` replaces a size
in it by a small one; each replaced text must be in the README, so the test fails when the README
drifts from it. A line ``<!-- readme-test: skip (why) -->`` before a block skips it.

An expression whose comment starts with a Python literal (``obs["state"].shape  # (184,): ...``)
must equal it; a comment with ``...`` must start the value's repr up to the ``...``. A comment on
the line after an expression (a long value) counts as its comment.
"""

from __future__ import annotations

import ast
import io
import os
import re
import tokenize
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SKIP = "<!-- readme-test: skip"
SMALLER = {  # README text: what it runs as here
    "TrainConfig(steps=7000, batch_size=1024, lr=3e-3)": "TrainConfig(steps=2, batch_size=16, lr=3e-3)",
    'episodes_per_task=5, perturbation="mask"': 'episodes_per_task=1, perturbation="mask"',
    '[1.0, 1.5]), "runs/eval-py")': '[1.0, 1.5], episodes_per_task=1), "runs/eval-py", workers=1)',
}
MY_YAML = {  # the benchmark block's "my.yaml": one suite, a few steps, Table 1 on Origin only
    "suites": ["goal"],
    "demos": {"episodes_per_task": 1, "cache": "runs/demos"},
    "train": {"steps": 2, "batch_size": 16, "mcsi_batch_size": 8, "mcsi_k": 2},
    "policy": {"hidden": 16},
    "eval": {"episodes_per_task": 1},
    "experiments": {
        "destructive": {"suites": ["goal"], "perturbations": ["Origin"]},
        **dict.fromkeys(["obfuscated", "ood", "teacher", "mcsi_teachers", "gamma", "flow_steps"]),
    },
    "videos": None,
    "workers": 1,
}


def python_blocks(text: str) -> list[tuple[int, str]]:
    """(line number, code) of each ```python block not marked to be skipped."""
    blocks, lines = [], text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip() == "```python":
            start = i + 1
            end = next(j for j in range(start, len(lines)) if lines[j].strip() == "```")
            if not (i > 0 and lines[i - 1].startswith(SKIP)):
                blocks.append((start + 1, "\n".join(lines[start:end])))
            i = end
        i += 1
    return blocks


def _comments(code: str) -> dict[int, str]:
    return {
        tok.start[0]: tok.string.lstrip("#").strip()
        for tok in tokenize.generate_tokens(io.StringIO(code).readline)
        if tok.type == tokenize.COMMENT
    }


def expected_of(comment: str):
    """What a comment shows: ("repr-prefix", text) for one with "...", ("value", literal) for one
    starting with a literal, or None."""
    if "..." in comment:
        prefix = comment.split("...")[0]
        return ("repr-prefix", prefix) if re.match(r"[\w(\[{'\"]", prefix) and "(" in prefix else None
    for end in range(len(comment), 0, -1):
        try:
            return "value", ast.literal_eval(comment[:end])
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            continue
    return None


def run_block(code: str, namespace: dict, where: str) -> int:
    """Run ``code`` statement by statement in ``namespace``, checking shown values; returns how many were checked."""
    tree = ast.parse(code)
    comments = _comments(code)
    lines = code.splitlines()
    checked = 0
    for stmt in tree.body:
        expected = None
        if isinstance(stmt, ast.Expr):
            comment = comments.get(stmt.end_lineno)
            nxt = stmt.end_lineno  # index of the next line
            if comment is None and nxt < len(lines) and lines[nxt].lstrip().startswith("#"):
                comment = comments.get(nxt + 1)
            expected = expected_of(comment) if comment else None
        at = f"{where}, line {stmt.lineno}: {ast.get_source_segment(code, stmt)}"
        if expected is None:
            exec(compile(ast.Module([stmt], []), at, "exec"), namespace)
            continue
        value = eval(compile(ast.Expression(stmt.value), at, "eval"), namespace)
        kind, shown = expected
        if kind == "value":
            assert value == shown, f"{at}\n  gives {value!r}\n  the README shows {shown!r}"
        else:
            assert repr(value).startswith(shown), f"{at}\n  gives {repr(value)[:200]}\n  the README shows {shown}..."
        checked += 1
    return checked


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """A folder with what the README's blocks read, as the README's commands would have left it."""
    from rss_gym.demos import collect_demos
    from rss_gym.policies import PolicyConfig, build_policy, save_policy

    folder = tmp_path_factory.mktemp("readme")
    collect_demos("goal", folder / "demos.hdf5", 5, tasks=[0, 1], workers=1, progress=False)
    collect_demos("goal", folder / "goal.hdf5", 1, tasks=[0], workers=1, progress=False)
    collect_demos("long", folder / "long.hdf5", 1, tasks=[0], workers=1, progress=False)
    policy = build_policy(PolicyConfig(head="gaussian", state_dim=184, hidden=16))
    save_policy(policy, folder / "runs" / "quick" / "policies" / "all" / "base")
    (folder / "my.yaml").write_text(yaml.safe_dump(MY_YAML))
    return folder


def test_every_replaced_size_is_in_a_block():
    code = "\n".join(c for f in FILES for _, c in python_blocks(f.read_text()))
    missing = [old for old in SMALLER if old not in code]
    assert not missing, f"the README no longer holds {missing}: update SMALLER in tests/test_readme.py"


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_the_python_blocks_run_and_show_what_they_print(path, scratch, monkeypatch):
    blocks = python_blocks(path.read_text())
    if not blocks:
        pytest.skip(f"{path.name} has no Python block")
    monkeypatch.chdir(scratch)
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    namespace: dict = {"__name__": "__readme__"}
    checked = 0
    for line, code in blocks:
        for old, new in SMALLER.items():
            code = code.replace(old, new)
        checked += run_block(code, namespace, f"{path.name}:{line}")
    if path.name == "README.md":
        assert checked >= 10  # the values the README shows were compared, not only run
        # values the README shows in words rather than as literals
        batch = namespace["batch"]
        assert tuple(batch["state"].shape) == (256, 184) and tuple(batch["actions"].shape) == (256, 8, 4)
        assert len(batch["instruction"]) == 256 and tuple(batch["task_index"].shape) == (256,)
        assert namespace["action"].shape == (4,)
        assert isinstance(namespace["obs"]["instruction"], str)
        assert namespace["report"].name == "report.md" and namespace["report"].is_file()
        assert namespace["summary"]["episodes"] == 2 * 2 * 10  # Origin, M4 x gamma 1, 1.5 x Goal's tasks
        for env in ("env", "envs"):
            namespace[env].close()


def test_the_layout_sections_names_import_from_where_it_puts_them():
    import rss_gym.wrappers as wrappers

    names = ("InstructionNoise", "ParaphraseInstructions", "LanguageConditioned", "ResidualSteering",
             "SteeringRule", "SB3Steering", "InstructionEncoding", "LanguageFeaturesExtractor")  # fmt: skip
    assert [n for n in names if not hasattr(wrappers, n)] == []
    assert set(names) <= set(wrappers.__all__)
