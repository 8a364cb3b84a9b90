"""The architecture holds: the import-linter contracts in pyproject.toml are kept (layers that
only point down, the slip runtime apart from the study) and no bt_assembly module imports
itself through others (no cycle, lazy imports inside functions included)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from conftest import REPO

importlinter = pytest.importorskip(
    "importlinter", reason="import-linter is not installed (pip install -e '.[dev]')")
grimp = pytest.importorskip("grimp", reason="grimp (import-linter's graph) is not installed")


def test_import_contracts_are_kept():
    lint_imports = Path(sys.executable).with_name("lint-imports")
    command = [str(lint_imports)] if lint_imports.exists() else [
        sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command; "
        "sys.exit(lint_imports_command())"]
    result = subprocess.run([*command, "--no-cache", "--no-logo", str(REPO / "pyproject.toml")],
                            capture_output=True, text=True, cwd=REPO, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def strongly_connected(graph) -> list[list[str]]:
    """The import cycles of ``graph``: each strongly connected component of more than one
    module (Tarjan's algorithm, iterative so that a deep chain cannot overflow the stack)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []
    for start in sorted(graph.modules):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.find_modules_directly_imported_by(start))))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            module, imported = work[-1]
            for other in imported:
                if other not in index:
                    index[other] = low[other] = len(index)
                    stack.append(other)
                    on_stack.add(other)
                    work.append((other, iter(sorted(graph.find_modules_directly_imported_by(
                        other)))))
                    break
                if other in on_stack:
                    low[module] = min(low[module], index[other])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[module])
                if low[module] == index[module]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == module:
                            break
                    if len(component) > 1:
                        cycles.append(sorted(component))
    return cycles


def test_no_import_cycle():
    graph = grimp.build_graph("bt_assembly", cache_dir=None)
    cycles = strongly_connected(graph)
    described = [
        " -> ".join(cycle) + ": " + "; ".join(
            f"{a} imports {b} (line {', '.join(str(d['line_number']) for d in details)})"
            for a in cycle for b in cycle
            if (details := graph.get_import_details(importer=a, imported=b)))
        for cycle in cycles]
    assert not cycles, "\n".join(described)


def test_the_cycle_finder_finds_a_cycle():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}  # a -> b -> c -> a, and d alone
    graph = SimpleNamespace(modules=set(edges), find_modules_directly_imported_by=edges.get)
    assert strongly_connected(graph) == [["a", "b", "c"]]
