"""No import cycle inside the necro package, counting every import statement of a module:
those inside functions too, so that a cycle cannot hide behind a lazy import."""

from __future__ import annotations

import ast
from itertools import pairwise
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "necro"


def module_names(root: Path) -> dict[str, Path]:
    """Dotted name -> file of every module under the package folder `root`."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = [root.name, *path.relative_to(root).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> list[tuple[str, int]]:
    """(imported module of the package, line) for every import statement anywhere in the
    file: relative (`from .x import y`, `from . import x`) and absolute (`from necro.x
    import y`, `import necro.x`)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name in modules]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target not in modules:
                continue
            # `from pkg import mod` imports the submodule; `from mod import name` the module.
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in modules]
            if len(subs) < len(node.names):
                subs.append(target)
            out += [(s, node.lineno) for s in subs]
    return [(m, line) for m, line in out if m != name]


def import_graph(root: Path) -> dict[str, dict[str, int]]:
    """module -> {imported module: first line} over the package under `root`."""
    modules = module_names(root)
    graph: dict[str, dict[str, int]] = {}
    for name, path in modules.items():
        edges = graph.setdefault(name, {})
        for target, line in imports_of(name, path, modules):
            edges.setdefault(target, line)
    return graph


def find_cycle(graph: dict[str, dict[str, int]]) -> list[str] | None:
    """One cycle [a, b, ..., a] of the graph, or None (depth-first, three colours)."""
    state: dict[str, int] = {}  # absent: unseen, 1: on the stack, 2: done
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph.get(m, {})):
            if state.get(t) == 1:
                return stack[stack.index(t) :] + [t]
            if t not in state and (cycle := visit(t)):
                return cycle
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (cycle := visit(m)):
            return cycle
    return None


def describe(cycle: list[str], graph: dict[str, dict[str, int]], root: Path) -> str:
    modules = module_names(root)
    steps = [
        f"{a} -> {b} ({modules[a].relative_to(root.parent)}:{graph[a][b]})"
        for a, b in pairwise(cycle)
    ]
    return "import cycle: " + " -> ".join(cycle) + "\n  " + "\n  ".join(steps)


def test_necro_has_no_import_cycle():
    graph = import_graph(PACKAGE)
    # The parser sees the package: a few edges that exist, lazy or not.
    assert "necro.data" in graph["necro.train"]
    assert "necro.factory" in graph["necro.checkpoint"]
    cycle = find_cycle(graph)
    assert cycle is None, describe(cycle, graph, PACKAGE)


def test_a_lazy_import_cycle_is_found(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import f\n")
    (pkg / "b.py").write_text("import os\n\n\ndef f():\n    from pkg import c\n")
    (pkg / "c.py").write_text("def g():\n    import pkg.a\n")
    (pkg / "d.py").write_text("from . import a, c\n")
    graph = import_graph(pkg)
    assert graph["pkg.d"] == {"pkg.a": 1, "pkg.c": 1}
    assert find_cycle(graph) == ["pkg.a", "pkg.b", "pkg.c", "pkg.a"]
    assert "pkg/b.py:5" in describe(find_cycle(graph), graph, pkg)
