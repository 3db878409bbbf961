"""Layering: the import graph of ovf_pin's modules, read from their source, has no cycle.

A module-level import (``import`` or ``from ... import``, absolute or relative, in the module
body or a class body, an ``if``, ``try`` or ``with`` there) is an edge, except under
``if TYPE_CHECKING:`` (annotations only). ``from package import name`` is an edge to the
submodule ``package.name`` when there is one, else to ``package``; importing a submodule is
not counted as an edge to its package's ``__init__``. Imports inside functions are lazy: they
are allowed, but a cycle they close is listed in :data:`LAZY_CYCLE_EDGES` with its reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: Function-level imports that close a cycle, each with why the dependency stays lazy.
LAZY_CYCLE_EDGES = {
    # Trajectory.retimed() is a convenience of the retiming, which works on trajectories.
    ("ovf_pin.trajectory", "ovf_pin.retime"),
    # The lock-step engine is an optional batch backend of the field planners.
    ("ovf_pin.planners._field", "ovf_pin.planners._lockstep"),
}


def _module_names(root: Path, package: str) -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (source file, whether it is a package ``__init__``)."""
    out = {}
    for file in sorted((root / package).rglob("*.py")):
        parts = list(file.relative_to(root).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts.pop()
        out[".".join(parts)] = (file, is_package)
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(body: list[ast.stmt], lazy: bool) -> list[ast.Import | ast.ImportFrom]:
    """The import statements of a block; ``lazy``: those inside functions too."""
    found: list[ast.Import | ast.ImportFrom] = []
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
        elif isinstance(node, ast.If):
            if not _is_type_checking(node.test):
                found += _imports(node.body, lazy)
            found += _imports(node.orelse, lazy)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if lazy:
                found += _imports(node.body, lazy)
        else:  # class bodies, try, with, for, while: their blocks run with the module
            for name in ("body", "orelse", "finalbody", "handlers"):
                block = getattr(node, name, None)
                if isinstance(block, list):
                    inner = [s.body if isinstance(s, ast.ExceptHandler) else [s] for s in block]
                    found += _imports([s for part in inner for s in part], lazy)
    return found


def import_graph(root: Path, package: str, *, lazy: bool = False) -> dict[str, set[str]]:
    """Edges between the modules of ``package`` under ``root``: module -> modules it imports.

    Args:
        root: The folder that holds the package folder.
        package: The top-level package name.
        lazy: Count imports inside functions too.
    """
    modules = _module_names(root, package)

    def owner(name: str) -> str | None:
        """The module of ``package`` that ``name`` is or lies in (None: another package)."""
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for module, (file, is_package) in modules.items():
        tree = ast.parse(file.read_text(encoding="utf-8"), filename=str(file))
        edges: set[str | None] = set()
        for node in _imports(tree.body, lazy):
            if isinstance(node, ast.Import):
                edges.update(owner(alias.name) for alias in node.names)
                continue
            if node.level:
                here = module.split(".") if is_package else module.split(".")[:-1]
                base = here[: len(here) - node.level + 1]
                source = ".".join([*base, node.module] if node.module else base)
            else:
                source = node.module or ""
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                edges.add(sub if sub in modules else owner(source))
        graph[module] = {e for e in edges if e is not None and e != module}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` as ``[a, b, ..., a]``, or None if it has none."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle is not None:
                    return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state:
            cycle = visit(start)
            if cycle is not None:
                return cycle
    return None


def test_no_import_cycle():
    """No cycle among ovf_pin's modules on module-level imports."""
    graph = import_graph(ROOT, "ovf_pin")
    assert "ovf_pin.model" in graph["ovf_pin.geometry.scene"]  # the graph sees real imports
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_lazy_imports_close_only_the_listed_cycles():
    """Counting imports inside functions, only the edges of LAZY_CYCLE_EDGES close a cycle."""
    graph = import_graph(ROOT, "ovf_pin", lazy=True)
    for a, b in LAZY_CYCLE_EDGES:
        assert b in graph[a], f"{a} no longer imports {b}: drop it from LAZY_CYCLE_EDGES"
        graph[a] = graph[a] - {b}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle through a lazy import: " + " -> ".join(cycle or [])


@pytest.mark.parametrize(
    ("graph", "expected"),
    [
        ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, ["a", "b", "c", "a"]),
        ({"a": {"b"}, "b": {"c", "d"}, "c": set(), "d": {"b"}}, ["b", "d", "b"]),
        ({"a": {"b", "c"}, "b": {"c"}, "c": set()}, None),
        ({}, None),
    ],
    ids=["triangle", "two-cycle-below-a-root", "diamond-free", "empty"],
)
def test_find_cycle_on_small_graphs(graph, expected):
    """find_cycle names the cycle of a small graph and finds none in an acyclic one."""
    assert find_cycle(graph) == expected


def test_import_graph_reads_relative_and_type_checking_imports(tmp_path):
    """Relative and absolute imports are edges; TYPE_CHECKING and function imports are not."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from . import b\nfrom .sub.c import thing\n")
    (pkg / "b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import a\n"
        "def f():\n    import pkg.a\n"
    )
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "c.py").write_text(
        "try:\n    from ..b import x\nexcept ImportError:\n    pass\n"
    )
    graph = import_graph(tmp_path, "pkg")
    assert graph["pkg.a"] == {"pkg.b", "pkg.sub.c"}
    assert graph["pkg.b"] == set()
    assert graph["pkg.sub.c"] == {"pkg.b"}
    assert find_cycle(graph) is None
    assert import_graph(tmp_path, "pkg", lazy=True)["pkg.b"] == {"pkg.a"}
    (pkg / "b.py").write_text("import pkg.sub.c\n")
    assert find_cycle(import_graph(tmp_path, "pkg")) == ["pkg.b", "pkg.sub.c", "pkg.b"]
