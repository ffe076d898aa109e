"""Who may import whom: click only in ``beaksense.cli``, no import cycle between subsystems.

Every ``import`` statement of the package counts, the ones inside functions included, so a
lazy import cannot hide a cycle.
"""

from __future__ import annotations

import ast
import importlib.util
from collections import defaultdict
from pathlib import Path

import beaksense

PACKAGE_DIR = Path(beaksense.__file__).parent
_spec = importlib.util.spec_from_file_location(
    "import_graph", Path(__file__).resolve().parent.parent / "tools" / "import_graph.py"
)
import_graph = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(import_graph)


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_names(path: Path) -> set[str]:
    """Every module named by an import statement of the file (``from a import b``: a, a.b)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def imports_by_module() -> dict[str, set[str]]:
    return {module_name(p): imported_names(p) for p in sorted(PACKAGE_DIR.rglob("*.py"))}


def subsystem(module: str) -> str:
    """``beaksense.io.formats`` -> ``beaksense.io``; ``beaksense.calibration`` stays."""
    return ".".join(module.split(".")[:2])


def test_click_is_imported_only_by_the_cli():
    users = {
        module
        for module, names in imports_by_module().items()
        if any(n.split(".")[0] == "click" for n in names)
        and not (module == "beaksense.cli" or module.startswith("beaksense.cli."))
    }
    assert not users, sorted(users)


def test_nothing_outside_the_cli_imports_it():
    users = {
        module
        for module, names in imports_by_module().items()
        if subsystem(module) != "beaksense.cli"
        and any(subsystem(n) == "beaksense.cli" for n in names)
    }
    assert not users, sorted(users)


def test_no_import_cycle_between_subsystems():
    edges: dict[str, set[str]] = defaultdict(set)
    for module, names in imports_by_module().items():
        for name in names:
            if name.startswith("beaksense.") and subsystem(name) != subsystem(module):
                edges[subsystem(module)].add(subsystem(name))

    def reaches(start: str, goal: str) -> bool:
        seen, todo = set(), [start]
        while todo:
            node = todo.pop()
            if node == goal:
                return True
            if node not in seen:
                seen.add(node)
                todo.extend(edges[node])
        return False

    cycles = sorted({tuple(sorted((a, b))) for a in list(edges) for b in edges[a] if reaches(b, a)})
    assert not cycles, cycles
    # the calibration commands used to sit in beaksense.io, which calibration imports
    assert "beaksense.calibration" not in edges["beaksense.io"]


def test_layers_and_no_module_cycle():
    """model ← estimation ← runner/io ← cli/report: tools/import_graph.py's layer table."""
    assert import_graph.violations() == []


def test_the_layer_check_catches_an_upward_import(monkeypatch):
    fake = dict(import_graph.graph())
    fake["beaksense.model.statics"] = {"beaksense.estimation.pipeline"}
    fake["beaksense.io.formats"] = fake["beaksense.io.formats"] | {"beaksense.runner"}
    monkeypatch.setattr(import_graph, "graph", lambda: fake)
    found = import_graph.violations()
    assert any("beaksense.model.statics (model) imports beaksense.estimation" in v for v in found)
    assert any(v.startswith("beaksense.io.formats (io) imports beaksense.runner") for v in found)
    assert any(v.startswith("import cycle") for v in found)


def _import_time_imports(node: ast.AST):
    """The import statements that run when the module is imported: everything outside
    function bodies (class bodies and top-level if/try blocks run)."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        if isinstance(child, (ast.Import, ast.ImportFrom)):
            yield child
        yield from _import_time_imports(child)


def test_no_module_imports_scipy_when_it_is_imported():
    """SciPy is imported inside the functions that need it (design tables on a cache miss,
    array twins, the simulator's solvers), never at import time: importing the package's
    modules costs no SciPy."""
    offenders = set()
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        for imp in _import_time_imports(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in imp.names] if isinstance(imp, ast.Import) else [imp.module]
            if any((n or "").split(".")[0] == "scipy" for n in names):
                offenders.add(module_name(path))
    assert not offenders, sorted(offenders)


def test_the_import_time_scan_sees_class_bodies_and_skips_functions():
    tree = ast.parse(
        "import os\nclass A:\n    from scipy import signal\n"
        "def f():\n    import scipy\ntry:\n    import scipy.linalg\nexcept ImportError:\n    pass\n"
    )
    found = [ast.unparse(i) for i in _import_time_imports(tree)]
    assert found == ["import os", "from scipy import signal", "import scipy.linalg"]
