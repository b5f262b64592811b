"""The layout: no import circles between the project's modules, lazy imports included."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("effcov", "trainers")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> nx.DiGraph:
    """Module -> each project module it imports anywhere in its source (a function's body and
    an ``if TYPE_CHECKING:`` block count), ``from a import b`` as ``a.b`` where that is a
    module."""
    modules = {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    graph = nx.DiGraph()
    graph.add_nodes_from(modules)
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [f"{node.module}.{a.name}" for a in node.names]
                targets = [n if n in modules else node.module for n in names]
            for target in targets:
                if target in modules and target != name:
                    graph.add_edge(name, target)
    return graph


def test_the_import_graph_sees_the_imports_it_should():
    graph = import_graph()
    assert graph.has_edge("trainers.maddpg", "trainers.entry")
    assert graph.has_edge("trainers.entry", "trainers.algorithms")
    assert graph.has_edge("trainers.algorithms", "trainers.algorithms.mappo")
    assert graph.has_edge("effcov.env", "effcov.information")


def test_no_module_imports_itself_back_through_others():
    cycles = list(nx.simple_cycles(import_graph()))
    assert not cycles, cycles
