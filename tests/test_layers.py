"""The layer order of docs/architecture.md, enforced: no package imports one above it, and no import circle.

Every ``import`` of the package's own modules is read from the source (top-level and inside functions alike:
a deferred import is still a dependency) and checked against :data:`LAYERS`, lowest first. Modules of one layer
may import each other; a module-level import circle is refused anywhere.
"""

from __future__ import annotations

import ast
from pathlib import Path

import salrl

SRC = Path(salrl.__file__).resolve().parent

LAYERS: tuple[tuple[str, ...], ...] = (
    ("utils", "seeding", "settings", "processes"),
    ("kernels",),
    ("data",),
    ("mdp",),
    ("rl",),
    ("envs",),
    ("demos",),
    ("al",),
    ("sal",),
    ("irl",),
    ("methods",),
    ("experiments",),
    ("reporting",),
    ("reproduce", "bench", "api", "interop", "_worker_image"),
    ("cli",),
)
"""salrl's packages and top-level modules, lowest layer first (docs/architecture.md)."""


def _unit(module: str) -> str:
    """The package or top-level module of ``salrl.<unit>.…``."""
    return module.split(".")[1] if module.count(".") else "__init__"


def _layer_of() -> dict[str, int]:
    return {unit: i for i, units in enumerate(LAYERS) for unit in units}


def _modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _imports(module: str, path: Path) -> list[tuple[str, bool]]:
    """(imported salrl module, at module level) for every import statement of the file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    top_level = {id(node) for node in tree.body}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(
                    package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else [])
                )
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if name.startswith("salrl.") or name == "salrl":
                found.append((name, id(node) in top_level))
    return found


def test_every_unit_has_a_layer():
    layer = _layer_of()
    units = {_unit(m) for m in _modules()} - {"__init__", "__main__"}
    assert units <= set(layer), f"packages missing from LAYERS (and docs/architecture.md): {sorted(units - set(layer))}"


def test_no_import_reaches_a_higher_layer():
    layer, modules = _layer_of(), _modules()
    violations = []
    for module, path in modules.items():
        own = _unit(module)
        if own == "__init__":
            continue  # the package's face re-exports the public API from every layer
        for name, _ in _imports(module, path):
            target = _unit(name)
            if target in layer and layer[target] > layer[own]:
                violations.append(f"{module} imports {name} ({own} is below {target})")
    assert not violations, "\n".join(violations)


def test_no_module_level_import_circle():
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        targets = set()
        for name, top in _imports(module, path):
            while name and name not in modules:
                name = name.rpartition(".")[0]
            if top and name and name != module and not module.startswith(name + "."):
                targets.add(name)
        graph[module] = targets
    visiting, done, cycles = set(), set(), []

    def visit(node: str, stack: list[str]) -> None:
        visiting.add(node)
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt in visiting:
                cycles.append(" -> ".join(stack[stack.index(nxt) :] + [nxt]))
            elif nxt not in done:
                visit(nxt, stack)
        stack.pop()
        visiting.discard(node)
        done.add(node)

    for node in sorted(graph):
        if node not in done:
            visit(node, [])
    assert not cycles, "\n".join(cycles)
