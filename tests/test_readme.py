"""The README's and the docs' Python blocks run as written and show what they print; their links resolve.

Which pages: the README and every page under ``docs/`` (the user's guide, the index, the results)
run their blocks, except the research notes under ``docs/research/``: those are dated history,
whose commands describe the code of their day, so their blocks are not run. Links are checked on
every page, the notes and ``CHANGELOG.md`` included: a moved file must not leave one dangling.

Every ```python block of a page runs, in order, in one namespace per page, in a scratch folder
holding what the blocks read (small demonstration files, a checkpoint at the path the pages name,
a small benchmark config as ``my.yaml``). Where a block would run long, ``SMALLER`` replaces a
size in it by a small one; each replaced text must be in some page's block, so the test fails
when a page drifts from it. A line ``<!-- readme-test: skip (why) -->`` before a block skips it.

An expression whose comment starts with a Python literal (``obs["state"].shape  # (184,): ...``)
must equal it; a comment with ``...`` must start the value's repr up to the ``...``. A comment on
the line after an expression (a long value) counts as its comment. Only a block's top-level
statements are checked this way.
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
DOCS = ROOT / "docs"
RESEARCH = DOCS / "research"
#: every page whose links are checked
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted(DOCS.rglob("*.md"))]
#: the pages whose Python blocks run: all but the research notes (history, see the docstring)
FILES = [p for p in PAGES if p.name != "CHANGELOG.md" and RESEARCH not in p.parents]
SKIP = "<!-- readme-test: skip"
SMALLER = {  # a page's text: what it runs as here
    "TrainConfig(steps=7000, batch_size=1024, lr=3e-3)": "TrainConfig(steps=2, batch_size=16, lr=3e-3)",
    'episodes_per_task=5, perturbation="mask"': 'episodes_per_task=1, perturbation="mask"',
    'episodes_per_task=1), "runs/eval-py")': 'episodes_per_task=1), "runs/eval-py", workers=1)',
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


def _name(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_every_replaced_size_is_in_a_block():
    code = "\n".join(c for f in FILES for _, c in python_blocks(f.read_text()))
    missing = [old for old in SMALLER if old not in code]
    assert not missing, f"no page holds {missing} any more: update SMALLER in tests/test_readme.py"


def _checks_readme(ns: dict) -> None:
    assert ns["steered"].__class__.__name__ == "ResidualSteering"
    assert ns["rows"][0].perturbation_spec == "mask:p=0.5"  # the last evaluate(): your own env


def _checks_evaluating(ns: dict) -> None:
    assert ns["report"].name == "report.md" and ns["report"].is_file()
    assert ns["summary"]["episodes"] == 2 * 2 * 10  # Origin, M4 x gamma 1, 1.5 x Goal's tasks


def _checks_datasets(ns: dict) -> None:  # values the page shows in words rather than as literals
    batch = ns["batch"]
    assert tuple(batch["state"].shape) == (256, 184) and tuple(batch["actions"].shape) == (256, 8, 4)
    assert len(batch["instruction"]) == 256 and tuple(batch["task_index"].shape) == (256,)


def _checks_steering(ns: dict) -> None:
    assert ns["action"].shape == (4,)
    assert ns["history"]  # the training's loss history


def _checks_environments(ns: dict) -> None:
    assert isinstance(ns["task"].instruction, str) and ns["envs"].num_envs == 2


CHECKS = {  # page: (the least number of shown values it compares, checks of what it shows in words)
    "README.md": (5, _checks_readme),
    "docs/guide/environments.md": (10, _checks_environments),
    "docs/guide/perturbations.md": (8, None),
    "docs/guide/steering.md": (5, _checks_steering),
    "docs/guide/evaluating.md": (7, _checks_evaluating),
    "docs/guide/benchmark.md": (5, None),
    "docs/guide/datasets.md": (8, _checks_datasets),
}


WITH_BLOCKS = [p for p in FILES if python_blocks(p.read_text())]


def test_the_pages_that_show_values_still_have_their_blocks():
    assert sorted(set(CHECKS) - {_name(p) for p in WITH_BLOCKS}) == []


@pytest.mark.parametrize("path", WITH_BLOCKS, ids=[_name(p) for p in WITH_BLOCKS])
def test_the_python_blocks_run_and_show_what_they_print(path, scratch, monkeypatch):
    blocks = python_blocks(path.read_text())
    least, check = CHECKS.get(_name(path), (0, None))
    monkeypatch.chdir(scratch)
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    namespace: dict = {"__name__": "__readme__"}
    checked = 0
    for line, code in blocks:
        for old, new in SMALLER.items():
            code = code.replace(old, new)
        checked += run_block(code, namespace, f"{_name(path)}:{line}")
    assert checked >= least  # the values the page shows were compared, not only run
    if check:
        check(namespace)


def test_every_guide_page_is_on_the_index_and_the_readme_links_the_index():
    index = (DOCS / "index.md").read_text()
    guide = sorted(p.name for p in (DOCS / "guide").glob("*.md"))
    assert [g for g in guide if f"(guide/{g}" not in index] == []
    assert "(docs/index.md)" in (ROOT / "README.md").read_text()


LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^```.*?^```", re.M | re.S)


def _anchors(path: Path) -> set[str]:
    """GitHub's anchors of a page's headings: lower case, punctuation dropped, spaces as hyphens,
    a repeated heading numbered (-1, -2, ...)."""
    seen: dict[str, int] = {}
    anchors = set()
    for heading in re.findall(r"^#{1,6} +(.+?) *#*$", FENCE.sub("", path.read_text()), re.M):
        text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text
        slug = re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        anchors.add(slug if n == 0 else f"{slug}-{n}")
    return anchors


def relative_links(path: Path) -> list[str]:
    """The relative link targets of a markdown page (code blocks and inline code aside)."""
    text = re.sub(r"`[^`\n]*`", "", FENCE.sub("", path.read_text()))
    return [t for t in LINK.findall(text) if not re.match(r"[a-z][a-z0-9+.-]*:", t)]


@pytest.mark.parametrize("path", PAGES, ids=[_name(p) for p in PAGES])
def test_every_relative_link_resolves(path):
    broken = []
    for target in relative_links(path):
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{target}: no heading #{anchor} in {_name(dest)}")
    assert broken == [], f"{_name(path)}: {broken}"


def test_the_link_check_sees_links_and_headings(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "# A page: its `title`\n\n## Reading results.jsonl\n\n## Reading results.jsonl\n\n"
        '[one](other.md#x) and ![img](a.png "t") and [web](https://example.org) and `[code](no.md)`\n'
        "```bash\n[in a block](no.md)\n```\n"
    )
    assert relative_links(page) == ["other.md#x", "a.png"]
    assert _anchors(page) == {"a-page-its-title", "reading-resultsjsonl", "reading-resultsjsonl-1"}


def test_the_layout_sections_names_import_from_where_it_puts_them():
    """The guide's layout puts these names in ``wrappers/``; each imports from ``rss_gym.wrappers``."""
    import rss_gym.wrappers as wrappers

    layout = (DOCS / "guide" / "development.md").read_text()
    bullet = re.search(r"^- `wrappers/`.*?(?=^- )", layout, re.M | re.S).group(0)
    named = set(re.findall(r"`([A-Z]\w+)`", bullet))
    names = ("InstructionNoise", "ParaphraseInstructions", "LanguageConditioned", "ResidualSteering",
             "SteeringRule", "SB3Steering", "InstructionEncoding", "LanguageFeaturesExtractor")  # fmt: skip
    assert set(names) <= named  # the layout still lists them
    assert [n for n in named if not hasattr(wrappers, n)] == []
    assert named <= set(wrappers.__all__)


def test_every_docs_path_the_code_names_exists():
    """A docs page named in a comment, a docstring, a help text or a config (``docs/guide/...``)
    exists: a moved page must take its mentions with it."""
    sources = [ROOT / "pyproject.toml", ROOT / ".ci" / "run"]
    for folder in ("rss_gym", "wrappers", "policies", "examples", "benchmarks", "tests"):
        sources += [p for p in sorted((ROOT / folder).rglob("*")) if p.suffix in (".py", ".yaml", ".sh")]
    missing = [
        f"{_name(src)}: {path}"
        for src in sources
        for path in re.findall(r"\bdocs/[\w./-]*\w", src.read_text())
        if not (ROOT / path.split("#")[0]).exists()
    ]
    assert missing == []
