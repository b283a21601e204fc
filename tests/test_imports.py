"""The library's modules import one another without cycles, and only at module level."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {"rss_gym": "rss_gym", "wrappers": "rss_gym.wrappers", "policies": "rss_gym.policies"}  # folder: package
TRY = (ast.Try, getattr(ast, "TryStar", ast.Try))  # try/except* is Python 3.11's


def _modules() -> dict[str, Path]:
    """Every module of the library by dotted name (a package by its ``__init__.py``)."""
    modules = {}
    for folder, package in SOURCES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = path.relative_to(ROOT / folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join((package, *parts))] = path
    return modules


MODULES = _modules()


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _module_level_imports(body: list[ast.stmt]):
    """The import statements that run when the module is imported: not those in functions or
    under ``if TYPE_CHECKING:``; those in class bodies, ``try`` blocks and ``with`` blocks included."""
    for node in body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        elif isinstance(node, ast.If):
            if not _is_type_checking(node):
                yield from _module_level_imports(node.body)
            yield from _module_level_imports(node.orelse)
        elif isinstance(node, TRY):
            for block in (node.body, *(h.body for h in node.handlers), node.orelse, node.finalbody):
                yield from _module_level_imports(block)
        elif isinstance(node, ast.With | ast.For | ast.While | ast.ClassDef):
            yield from _module_level_imports(node.body)
            yield from _module_level_imports(getattr(node, "orelse", []))


def _function_imports(tree: ast.Module):
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            for node in ast.walk(fn):
                if isinstance(node, ast.Import | ast.ImportFrom):
                    yield node


def _imported(importer: str, node: ast.Import | ast.ImportFrom) -> set[str]:
    """The dotted names an import statement of module ``importer`` imports (``from p import n``:
    ``p``, and ``p.n`` when that is a module)."""
    if isinstance(node, ast.Import):
        return {alias.name for alias in node.names}
    base = node.module or ""
    if node.level:
        package = importer if MODULES[importer].name == "__init__.py" else importer.rpartition(".")[0]
        for _ in range(node.level - 1):
            package = package.rpartition(".")[0]
        base = f"{package}.{base}" if base else package
    return {base} | {f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in MODULES}


def _runs(importer: str, node: ast.Import | ast.ImportFrom) -> set[str]:
    """The library modules an import statement of ``importer`` runs: each imported module and its
    packages, but not the packages of ``importer`` itself (already imported by then)."""
    runs = set()
    for name in _imported(importer, node):
        for module in (*_ancestors(name), name):
            if module in MODULES and module != importer and module not in _ancestors(importer):
                runs.add(module)
    return runs


def import_graph() -> dict[str, set[str]]:
    """Each library module and the library modules its module-level imports run."""
    graph = {}
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(), str(path))
        graph[name] = set().union(*(_runs(name, node) for node in _module_level_imports(tree.body)))
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """A shortest cycle through each module that is on one, each cycle once."""
    found, on_cycle = [], set()
    for start in sorted(graph):
        if start in on_cycle:
            continue
        parents, frontier = {start: None}, [start]
        end = None
        while frontier and end is None:  # breadth first from start, until an edge leads back to it
            next_frontier = []
            for v in frontier:
                if start in graph[v]:
                    end = v
                    break
                for w in sorted(graph[v]):
                    if w not in parents:
                        parents[w] = v
                        next_frontier.append(w)
            frontier = next_frontier
        if end is not None:
            path = [end]
            while parents[path[-1]] is not None:
                path.append(parents[path[-1]])
            cycle = [*reversed(path), start]
            on_cycle.update(cycle)
            found.append(cycle)
    return found


def test_cycles_finds_a_cycle_and_the_graph_follows_packages():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    graph = import_graph()
    assert "rss_gym.tasks" in graph["rss_gym.envs.tabletop.env"]
    # importing rss_gym.language.teachers from outside runs rss_gym.language's __init__ first
    assert {"rss_gym.language", "rss_gym.language.teachers"} <= graph["rss_gym.policies.training"]
    assert "rss_gym" not in graph["rss_gym.envs.tabletop.env"]  # its own package: imported before it


def test_no_import_cycles():
    found = cycles(import_graph())
    assert not found, "import cycles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_no_library_imports_inside_functions():
    found = []
    for name, path in MODULES.items():
        for node in _function_imports(ast.parse(path.read_text(), str(path))):
            library = sorted(n for n in _imported(name, node) if n.split(".")[0] == "rss_gym")
            if library:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {', '.join(library)}")
    assert not found, "imports of library modules inside functions:\n" + "\n".join(found)
