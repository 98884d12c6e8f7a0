"""The package's layers: every module imports only from its own layer or the layers below, at module
level (no import inside a function), and the module graph has no cycle (docs/architecture.md)."""

import ast
from pathlib import Path

import warpsph

PACKAGE = Path(warpsph.__file__).parent
#: bottom up; a module may import from its own layer and the ones before it
LAYERS = [
    {"version", "schema", "references", "sim"},
    {"physics"},
    {"schemes"},
    {"engine"},
    {"solver"},
    {"scenes"},
    {"runtime"},
    {"analysis"},
    {"cli", "__init__", "__main__"},
]


def _layer(module: str) -> int:
    head = module.split(".")[1] if "." in module else "__init__"
    return next(k for k, names in enumerate(LAYERS) if head in names)


def _modules():
    for f in sorted(PACKAGE.rglob("*.py")):
        parts = list(f.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 1:
            parts = parts[:-1]
        name = "warpsph" if parts == ["__init__"] else "warpsph." + ".".join(parts)
        yield name, ast.parse(f.read_text())


def _in_functions(tree) -> set:
    """ids of the nodes inside a function body (a module-level ``try``/``if`` import is still module level)."""
    inside = set()
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            inside.update(id(n) for n in ast.walk(fn) if n is not fn)
    return inside


def _imports(tree):
    """(warpsph module, lineno, at module level) of every import of this package."""
    inner = _in_functions(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "warpsph":
            yield node.module, node.lineno, id(node) not in inner
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "warpsph":
                    yield alias.name, node.lineno, id(node) not in inner
        elif isinstance(node, ast.ImportFrom) and node.level:
            yield "relative", node.lineno, id(node) not in inner


def test_imports_point_down_and_are_module_level():
    problems = []
    for name, tree in _modules():
        for target, line, top in _imports(tree):
            where = f"{name}:{line}"
            if target == "relative":
                problems.append(f"{where}: relative import (use warpsph.<layer>...)")
                continue
            if not top:
                problems.append(f"{where}: import of {target} inside a function")
            if target != "warpsph" and _layer(target) > _layer(name):
                problems.append(f"{where}: {name} (layer {_layer(name)}) imports {target} (layer {_layer(target)})")
            if target == "warpsph" and name != "warpsph":
                problems.append(f"{where}: imports the package root (import the defining module)")
    assert not problems, "\n".join(problems)


def test_no_import_cycle():
    graph = {}
    for name, tree in _modules():
        graph[name] = {t for t, _, _ in _imports(tree) if t not in ("relative",)}
    state, cycles = {}, []

    def visit(node, path):
        state[node] = 1
        for nxt in graph.get(node, ()):
            if nxt == node or nxt not in graph:
                continue
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(path[path.index(nxt):] + [nxt]) if nxt in path else f"{node} -> {nxt}")
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for node in graph:
        if node not in state:
            visit(node, [node])
    assert not cycles, "\n".join(cycles)
