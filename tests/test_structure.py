"""The shape of the source tree: small files, small functions, imports that run one way.

Counted with ``ast`` over envs/, identifier/ and training/: no file over 300 lines, no function
(or method) over 60 lines from its ``def`` to its last line, docstring included; no import
cycle between modules (every import counts, module level or inside a function); the shared
core of training imports no job; only the Rerun views import rerun at import time.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("envs", "identifier", "training")
MAX_FILE_LINES = 300
MAX_FUNCTION_LINES = 60


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the three packages."""
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def test_the_tree_is_where_the_rules_look() -> None:
    assert {"envs", "identifier", "training", "training.cli", "training.windows"} <= set(MODULES)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_file_over_300_lines(module: str) -> None:
    lines = len(MODULES[module].read_text().splitlines())
    assert lines <= MAX_FILE_LINES, f"{MODULES[module].relative_to(ROOT)} has {lines} lines"


def test_no_function_over_60_lines() -> None:
    long = []
    for path in MODULES.values():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if length > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.name} ({length} lines)")
    assert long == []


def _imports(module: str) -> set[str]:
    """The project modules ``module`` imports (a ``from p import name`` of a submodule is an
    import of that submodule; relative imports resolved)."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in MODULES}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                if f"{base}.{alias.name}" in MODULES:
                    out.add(f"{base}.{alias.name}")
                elif base in MODULES:
                    out.add(base)
    out.discard(module)
    return out


GRAPH = {m: _imports(m) for m in MODULES}


def _cycle() -> list[str] | None:
    """One import cycle of :data:`GRAPH`, or None (depth-first search, colours)."""
    colour: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        colour[node] = 1
        stack.append(node)
        for nxt in sorted(GRAPH[node]):
            if colour.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in colour and (found := visit(nxt)) is not None:
                return found
        stack.pop()
        colour[node] = 2
        return None

    for start in sorted(GRAPH):
        if start not in colour and (found := visit(start)) is not None:
            return found
    return None


def test_no_import_cycle() -> None:
    assert _cycle() is None, " -> ".join(_cycle() or [])


def test_the_cycle_finder_finds_a_cycle() -> None:
    saved = dict(GRAPH)
    try:
        GRAPH["training.core.runtime"] = GRAPH["training.core.runtime"] | {"training.cli"}
        assert _cycle() is not None
    finally:
        GRAPH.clear()
        GRAPH.update(saved)


JOBS = ("online", "offline", "record", "gaussian", "motion", "evaluation", "monitor")


@pytest.mark.parametrize("shared", ["training.core", "training.windows"])
def test_the_shared_core_imports_no_job(shared: str) -> None:
    """training.core and training.windows serve every job; they import none of them, nor the
    Rerun views."""
    own = [m for m in MODULES if m == shared or m.startswith(shared + ".")]
    bad = {
        f"{m} -> {dep}"
        for m in own
        for dep in GRAPH[m]
        if dep.startswith("training.") and dep.split(".")[1] in (*JOBS, "viewer", "rl", "cli")
    }
    assert bad == set()


def test_only_the_viewer_imports_rerun_at_import_time() -> None:
    """Every training package but the Rerun views imports without rerun (the monitor is a
    library; jobs open their logger lazily)."""
    packages = ["training.cli", "training.core", "training.windows", "training.rl"]
    packages += [f"training.{job}" for job in JOBS]
    code = (
        "import importlib, json, sys\n"
        f"out = {{}}\nfor name in {packages!r}:\n"
        "    importlib.import_module(name)\n"
        "    out[name] = 'rerun' in sys.modules\n"
        "print(json.dumps(out))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = json.loads(run.stdout.strip().splitlines()[-1])
    assert loaded == dict.fromkeys(packages, False)


def test_identifier_has_a_small_face() -> None:
    """At most 12 public names; every one of them resolves, and no solver back-end is among
    them (they are chosen by ``solve_graph(..., method=...)``)."""
    import identifier

    names = identifier.__all__
    assert len(names) <= 12, names
    assert all(hasattr(identifier, n) for n in names)
    assert {"solve_graph", "solve_graph_knn", "GraphIdentifier", "IdentifierConfig"} <= set(names)
    back_ends = {"solver_native", "solver_kernels", "native", "knn_native", "to_dense"}
    assert back_ends.isdisjoint(names)
