"""The house's layering, checked on the source: no import cycle among vmscap's modules (imports
inside functions included: a cycle hidden there is still a cycle), no private name of one module
used by another, and Pinocchio imported only by the engine layer."""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import ROOT

PACKAGE = ROOT / "vmscap"
#: The modules that may hold Pinocchio objects: the engine layer, and the consumers of Pinocchio's
#: own tools (meshcat's visualizer, the URDF check's mesh paths, the sensitivities' derivatives: the
#: implicit integrator's and the fit's, `vmscap.sensitivity`, whose satellite inertia is set in a
#: model copy per state).
PINOCCHIO = {"vmscap.engine", "vmscap.replay",
             "vmscap.segments", "vmscap.urdfcheck", "vmscap.reduced", "vmscap.derivatives", "vmscap.sensitivity"}
#: Packages whose every module is engine layer: URDF and robot-data -> Pinocchio models, limits, registry.
PINOCCHIO_PACKAGES = ("vmscap.model",)


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - node.level + 1]
    return ".".join([*base, node.module] if node.module else base)


def _imports(modules: dict[str, Path]):
    """Per module: (the vmscap modules it imports, the names it imports from them, the module
    aliases it binds)."""
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        is_package = path.name == "__init__.py"
        targets, names, aliases = set(), [], {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("vmscap"):
                        targets.add(alias.name)
                        aliases[alias.asname or alias.name] = alias.name
            elif isinstance(node, ast.ImportFrom):
                source = _resolve(name, is_package, node)
                if not source.startswith("vmscap"):
                    continue
                for alias in node.names:
                    sub = f"{source}.{alias.name}"
                    if sub in modules:  # `from . import coupled`: a module
                        targets.add(sub)
                        aliases[alias.asname or alias.name] = sub
                    else:
                        targets.add(source)
                        names.append((source, alias.name))
        yield name, tree, targets & set(modules), names, aliases


def test_no_import_cycles():
    modules = _modules()
    graph = {name: targets - {name} for name, _, targets, _, _ in _imports(modules)}
    for name in list(graph):  # importing a.b.c imports the packages a and a.b first
        parts = name.split(".")
        for k in range(1, len(parts)):
            parent = ".".join(parts[:k])
            if parent in graph and parent != name:
                graph.setdefault(name, set())
    cycles = []
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_private_names_across_modules():
    modules = _modules()
    found = []
    for name, tree, _, names, aliases in _imports(modules):
        found += [f"{name} imports {src}.{n}" for src, n in names
                  if n.startswith("_") and not n.startswith("__") and src != name]
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and isinstance(node.value, ast.Name) and node.value.id in aliases):
                found.append(f"{name} uses {aliases[node.value.id]}.{node.attr}")
    assert not found, "; ".join(found)


def test_pinocchio_stays_in_the_engine_layer():
    modules = _modules()
    outside = []
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            imported = ([a.name for a in node.names] if isinstance(node, ast.Import)
                        else [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            if any(m.split(".")[0] == "pinocchio" for m in imported) and name not in PINOCCHIO \
                    and not name.startswith(PINOCCHIO_PACKAGES):
                outside.append(name)
    assert not outside, f"Pinocchio imported outside the engine layer: {sorted(set(outside))}"
