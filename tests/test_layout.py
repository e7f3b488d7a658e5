"""The package's imports run one way, stage to stage (DESIGN.md, docs/ARCHITECTURE.md), with no cycle.

Parsed from the source, so a lazy import inside a function counts as much as one at the top; only
imports under ``if TYPE_CHECKING:`` (type hints, never executed) are left out.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

STAGES = (
    ("nlrdm.errors", "nlrdm.scale", "nlrdm.records", "nlrdm.metrics"),
    ("nlrdm.io",),
    ("nlrdm.linear",),
    ("nlrdm.model",),
    ("nlrdm.simulation",),
    ("nlrdm.nonlinear",),
    ("nlrdm.diagnosis",),
    ("nlrdm.plotting",),
    ("nlrdm.cli", "nlrdm"),
)
"""Stages in pipeline order: a module may import its own stage and earlier ones only."""

OUTSIDE = ("study", "baselines", "sklearn", "statsmodels", "pysindy", "joblib", "tqdm", "dask", "sysidentpy",
           "mlxtend", "threadpoolctl")
"""What the method itself never imports (the study's and the baselines' world)."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    return isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"


def _imports(tree: ast.AST) -> set[str]:
    """Modules a tree imports, outside ``if TYPE_CHECKING:`` blocks."""
    found: set[str] = set()
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node):
            stack.extend(node.orelse)
            continue
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
        stack.extend(ast.iter_child_nodes(node))
    return found


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in (ROOT / "nlrdm").rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        imported = _imports(ast.parse(path.read_text()))
        graph[name] = {m for m in imported if m in modules and m != name}
        graph[name + "#outside"] = {m for m in imported if m.split(".")[0] in OUTSIDE}
    return graph


def _stage(module: str) -> int:
    best = max((prefix for stage in STAGES for prefix in stage
                if module == prefix or module.startswith(prefix + ".")), key=len)
    return next(i for i, stage in enumerate(STAGES) if best in stage)


GRAPH = _graph()
MODULES = sorted(m for m in GRAPH if not m.endswith("#outside"))


@pytest.mark.parametrize("module", MODULES)
def test_module_imports_no_later_stage(module):
    later = sorted(m for m in GRAPH[module] if _stage(m) > _stage(module)
                   and not (module == "nlrdm" or _is_package_init_of(module, m)))
    assert not later, f"{module} (stage {_stage(module)}) imports a later stage: {later}"


def _is_package_init_of(package: str, module: str) -> bool:
    return module.startswith(package + ".") and (ROOT / package.replace(".", "/")).is_dir()


@pytest.mark.parametrize("module", MODULES)
def test_the_method_imports_neither_the_study_nor_its_libraries(module):
    assert not GRAPH[module + "#outside"], f"{module} imports {sorted(GRAPH[module + '#outside'])}"


def test_no_import_cycle():
    """Depth-first search for a back edge in the module graph (package inits count as modules)."""
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        path.append(module)
        for target in sorted(GRAPH[module]):
            if state.get(target) == 1:
                return path[path.index(target):] + [target]
            if target not in state and (cycle := visit(target)):
                return cycle
        state[module] = 2
        path.pop()
        return None

    for module in MODULES:
        if module not in state:
            cycle = visit(module)
            assert cycle is None, " -> ".join(cycle)


def test_the_stage_map_knows_every_module():
    """A new top-level module or package must be placed in a stage."""
    for module in MODULES:
        assert _stage(module) >= 0
