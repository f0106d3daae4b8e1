"""The static import graph of the project has no cycles (imports inside functions included).

Built with ``ast`` from the source files, not by importing them: an import inside a function
counts as much as one at the top, since it is the same dependency taken later.  Imports under
``if TYPE_CHECKING:`` are left out (they never run), and so is a module's edge to its own
parent packages (``from . import kernels`` inside ``knowledge.inference`` imports a sibling,
not the package back).
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("knowledge", "geoplan", "domains")


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            parts = p.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            mods[name] = p
    return mods


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                skip.update(id(n) for n in ast.walk(child))
    return skip


def import_graph() -> nx.DiGraph:
    mods = _modules()
    g = nx.DiGraph()
    g.add_nodes_from(mods)
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        tree = ast.parse(path.read_text(encoding="utf-8"))
        skip = _type_checking_nodes(tree)
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - (node.level - 1)]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                # "from P import x": x may be a submodule of P (then the edge goes to it) or a name in P
                subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in mods]
                targets = subs if len(subs) == len(node.names) else [module] + subs
            else:
                continue
            for t in targets:
                while t and t not in mods:
                    t = t.rpartition(".")[0]
                if t and t != name and not name.startswith(t + "."):
                    g.add_edge(name, t)
    return g


def test_the_graph_sees_imports_inside_functions() -> None:
    g = import_graph()
    # knowledge.loader.resolve_path imports knowledge.packs inside the function
    assert g.has_edge("knowledge.loader", "knowledge.packs")
    assert g.has_edge("knowledge.inference.factory", "knowledge.inference.cluster")
    # a TYPE_CHECKING-only import is not an edge
    assert not g.has_edge("knowledge.compiler", "knowledge.language")


@pytest.mark.parametrize("package", ["knowledge", "geoplan", "domains"])
def test_no_import_cycles(package: str) -> None:
    g = import_graph()
    sub = g.subgraph(n for n in g if n == package or n.startswith(package + "."))
    cycles = sorted((c for c in nx.simple_cycles(sub)), key=len)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c + [c[0]]) for c in cycles[:10])
