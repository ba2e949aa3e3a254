"""The layers: envs < controllers < baselines < train < benchmarks, and no import cycles.

Read from the source (every ``import``, also inside functions), so a lazy import of a higher
layer counts as much as a top-level one.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("envs", "controllers", "baselines", "train", "benchmarks")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports() -> dict[str, set[str]]:
    """Every project module and the dotted names it imports (absolute imports)."""
    graph: dict[str, set[str]] = {}
    for layer in LAYERS:
        for path in sorted((ROOT / layer).rglob("*.py")):
            names: set[str] = set()
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    names.update(alias.name for alias in node.names)
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    names.add(node.module)
                    names.update(f"{node.module}.{alias.name}" for alias in node.names)
            graph[_module_name(path)] = names
    return graph


def test_no_module_imports_from_a_higher_layer():
    rank = {layer: i for i, layer in enumerate(LAYERS)}
    upward = sorted(
        f"{module} imports {name}"
        for module, names in _imports().items()
        for name in names
        if name.split(".")[0] in rank and rank[name.split(".")[0]] > rank[module.split(".")[0]]
    )
    assert not upward, upward


def test_there_are_no_import_cycles():
    graph = _imports()
    modules = set(graph)

    def resolve(name: str) -> str | None:
        parts = name.split(".")
        for k in range(len(parts), 0, -1):
            if ".".join(parts[:k]) in modules:
                return ".".join(parts[:k])
        return None

    edges = {m: {r for n in graph[m] if (r := resolve(n)) is not None and r != m} for m in graph}
    # A package importing its own submodules (its __init__ re-exporting them) is not a cycle.
    edges = {m: {d for d in ds if not d.startswith(m + ".")} for m, ds in edges.items()}
    cycles, state = [], dict.fromkeys(graph, 0)

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for dependency in sorted(edges[module]):
            if state[dependency] == 1:
                cycles.append(path[path.index(dependency) :] + [dependency])
            elif state[dependency] == 0:
                visit(dependency, [*path, dependency])
        state[module] = 2

    for module in sorted(graph):
        if state[module] == 0:
            visit(module, [module])
    assert not cycles, cycles


def test_the_layers_test_sees_every_package():
    graph = _imports()
    assert {m.split(".")[0] for m in graph} == set(LAYERS)
    assert "envs.gym_env" in graph and "baselines.registry" in graph
