"""The core's shape: subpackages by concern, no import cycle (lazy imports inside functions count too), the core
never imports a plugin, and the rooms import each other in one direction only."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "nnltl"
# Which rooms a room may import (the floors, lowest first); a room not listed imports nothing of nnltl's.
ALLOWED: dict[str, set[str]] = {
    "errors": set(),
    "stage": set(),
    "checks": {"errors"},
    "sets": {"errors"},
    "problem": {"stage", "errors", "checks", "sets"},
    "config": {"stage", "errors", "problem"},
    "reach": {"stage", "errors", "checks", "sets", "problem", "config"},
    "compose": {"stage", "errors", "checks", "sets", "problem", "config", "reach"},
    "figures": {"errors", "sets", "problem", "compose", "config"},
    "track": {"stage", "errors", "config"},
    "deploy": {"errors", "sets", "problem", "compose", "config"},
    "training": {"errors", "checks", "problem", "config"},
    "run": {"stage", "errors", "checks", "sets", "problem", "config", "reach", "compose", "figures", "track", "deploy"},
    "__main__": {"run"},
    "__init__": set(),
}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path, known: set[str]) -> set[str]:
    """The nnltl modules a file imports, wherever the import statement is (module level or in a function)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        out.update(name for name in names if name in known or name.split(".")[0] == "nnltl_plugins")
    return out


MODULES = {module_name(p): p for p in CORE.rglob("*.py")}
GRAPH = {name: imported(path, set(MODULES)) - {name} for name, path in MODULES.items()}


def room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_in_the_core():
    assert cycles(GRAPH) == []


def test_the_core_never_imports_a_plugin():
    assert {
        m: sorted(t for t in ts if t.startswith("nnltl_plugins"))
        for m, ts in GRAPH.items()
        if any(t.startswith("nnltl_plugins") for t in ts)
    } == {}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_each_room_imports_only_the_rooms_below_it(module):
    own = room(module)
    assert own in ALLOWED, f"{module}: room {own!r} is not in the floor plan of this test"
    outside = {room(t) for t in GRAPH[module]} - {own}
    assert outside <= ALLOWED[own], f"{module} imports {sorted(outside - ALLOWED[own])}"


def test_the_core_has_at_most_fifteen_top_level_entries():
    entries = [p.name for p in CORE.iterdir() if (p.suffix == ".py" or (p / "__init__.py").is_file())]
    assert len(entries) <= 15, sorted(entries)
