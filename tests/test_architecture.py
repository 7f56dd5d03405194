"""The package's layers: every import (function-level ones included) points down, no cycles.

Layers, bottom to top: errors and small helpers; the executor; model (robots, IK, paths);
constraints; topp (the inner problem); shape (the path's shape, above the timing); tour
(orders and searchers); ready-made examples and the free-path reference; io (files, store,
figures); the command line and the package's front door.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "toptour"

LAYERS = [
    ("toptour.errors", "toptour._util", "toptour._validate"),
    ("toptour.parallel",),
    ("toptour.model",),
    ("toptour.constraints",),
    ("toptour.topp",),
    ("toptour.shape",),
    ("toptour.tour",),
    ("toptour.examples", "toptour.reference"),
    ("toptour.io",),
    ("toptour.cli", "toptour.__main__", "toptour"),
]


def layer_of(module: str) -> int:
    best, level = -1, None
    for i, names in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > best:
                best, level = len(name), i
    assert level is not None, f"{module} is in no layer"
    return level


def modules():
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        yield ".".join(parts), path, is_pkg


def imports(module: str, path: Path, is_pkg: bool):
    """Every toptour module imported anywhere in the file (absolute names)."""
    package = module if is_pkg else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "toptour":
                    yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "toptour":
                continue
            for a in node.names:  # "from . import x" imports the submodule x
                sub = f"{target}.{a.name}"
                yield (sub if (SRC.parent / (sub.replace(".", "/") + ".py")).exists()
                       or (SRC.parent / sub.replace(".", "/")).is_dir() else target), node.lineno


ALL = list(modules())


@pytest.mark.parametrize("module, path, is_pkg", ALL, ids=[m for m, _, _ in ALL])
def test_imports_point_down(module, path, is_pkg):
    if module == "toptour":
        return  # the front door re-exports every layer
    mine = layer_of(module)
    for target, line in imports(module, path, is_pkg):
        assert layer_of(target) <= mine, (
            f"{path.name}:{line}: {module} (layer {mine}) imports {target} "
            f"(layer {layer_of(target)}): an arrow up")


def test_no_import_cycles():
    graph = {m: {t for t, _ in imports(m, p, k) if t != m} for m, p, k in ALL}
    names = set(graph)

    def resolve(t):
        while t not in names and "." in t:
            t = t.rsplit(".", 1)[0]
        return t

    graph = {m: {resolve(t) for t in ts} - {m} for m, ts in graph.items()}
    # a package's __init__ importing its own submodules is not a cycle of the code
    for m in graph:
        graph[m] = {t for t in graph[m] if not t.startswith(m + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if t in graph and state.get(t) is None:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if state.get(m) is None:
            visit(m)
