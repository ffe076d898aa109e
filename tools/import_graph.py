"""The package's import graph: layers, who imports whom, cycles.

Every ``import`` statement counts, the ones inside functions included, so a lazy import
cannot hide a dependency. Run ``python tools/import_graph.py`` for the picture; the test
suite (``tests/test_import_boundaries.py``) fails on any violation it reports.

Layers, lowest first — a module may import only its own layer and the ones its layer lists:

    base         compat, errors, worksize, config, config_edit, recording, extras (optional
                 dependencies), cache (results kept on disk)
    model        beam statics, contact modes, free-motion model
    estimation   kernels and the pipeline (lowpass, conditioning, contact, impact, pipeline)
    sim          the FE simulator
    synthetic    model-built recordings
    io           formats, readers, writers, the live transport (no estimator, no simulator)
    runner       source → pipeline → sinks, the live session
    control      the grasp force controller (per sample, plain Python; its tables at set-up
                 come from the model's contact modes and the estimator's validity)
    loop         closed loops: the FE beak under the controller, the FE board, live control
    batch        many recordings, each with its configuration, in parallel
    calibration  gauge and threshold calibration
    plotting     figures of a pipeline run
    report       the paper's reproduction
    demo         the main job
    design       design checks, optimiser, sweeps (no I/O, no report)
    cli          the command line (the only user of click)
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent.parent / "beaksense"

#: layer → (module prefixes, layers it may import)
LAYERS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "base": (
        (
            "beaksense.compat",
            "beaksense.errors",
            "beaksense.worksize",
            "beaksense.config",
            "beaksense.config_edit",
            "beaksense.recording",
            "beaksense.extras",
            "beaksense.cache",
        ),
        (),
    ),
    "model": (("beaksense.model",), ("base",)),
    "estimation": (("beaksense.estimation",), ("base", "model")),
    "sim": (("beaksense.sim",), ("base", "model")),
    "synthetic": (("beaksense.synthetic",), ("base", "model")),
    "io": (("beaksense.io",), ("base",)),
    "runner": (("beaksense.runner",), ("base", "model", "estimation", "io")),
    "control": (("beaksense.control",), ("base", "model", "estimation")),
    "loop": (
        ("beaksense.sim.closed_loop", "beaksense.sim.board", "beaksense.control.live"),
        ("base", "model", "estimation", "sim", "io", "runner", "control"),
    ),
    "batch": (("beaksense.batch",), ("base", "model", "estimation", "io", "runner")),
    "calibration": (("beaksense.calibration",), ("base", "estimation", "io")),
    "plotting": (("beaksense.plotting",), ("base", "estimation")),
    "report": (
        ("beaksense.report",),
        (
            "base",
            "model",
            "estimation",
            "sim",
            "synthetic",
            "io",
            "runner",
            "calibration",
            "control",
            "loop",
        ),
    ),
    "demo": (
        ("beaksense.demo",),
        ("base", "model", "estimation", "sim", "io", "runner", "report"),
    ),
    "design": (("beaksense.design",), ("base", "model", "estimation", "sim")),
    "cli": (("beaksense.cli",), ("*",)),
}
#: The package's ``__init__`` only re-exports (lazily) for users; it is no layer.
FACADE = "beaksense"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path) -> set[str]:
    """beaksense modules named by the file's import statements (``from a import b``: a.b if
    it is a module, else a)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == FACADE and all(a.name == "__version__" for a in node.names):
                continue  # the version string is no dependency
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                names.add(full if _is_module(full) else node.module)
    return {n for n in names if n == FACADE or n.startswith(FACADE + ".")}


def _is_module(name: str) -> bool:
    rel = Path(*name.split("."))
    root = PACKAGE_DIR.parent
    return (root / rel).with_suffix(".py").exists() or (root / rel / "__init__.py").exists()


def graph() -> dict[str, set[str]]:
    """Module → the beaksense modules it imports (itself excluded)."""
    out = {}
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        name = module_name(path)
        out[name] = imported_modules(path) - {name}
    return out


def layer_of(module: str) -> str | None:
    """The layer of the longest prefix that names ``module`` (None if no layer does)."""
    best, best_len = None, -1
    for layer, (prefixes, _) in LAYERS.items():
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best_len:
                best, best_len = layer, len(p)
    return best


def violations() -> list[str]:
    """Every import against the layers, every module outside them, every cycle."""
    problems = []
    g = graph()
    for module, imports in g.items():
        if module == FACADE:
            continue
        layer = layer_of(module)
        if layer is None:
            problems.append(f"{module} is in no layer")
            continue
        allowed = {layer, *LAYERS[layer][1]}
        if "*" in allowed:
            allowed |= set(LAYERS)
        for target in sorted(imports):
            if target == FACADE:
                problems.append(f"{module} imports the package facade {FACADE}")
                continue
            other = layer_of(target)
            if other not in allowed:
                problems.append(f"{module} ({layer}) imports {target} ({other})")
    problems += [f"import cycle: {' -> '.join(c)}" for c in cycles(g)]
    return problems


def cycles(g: dict[str, set[str]]) -> list[tuple[str, ...]]:
    """Elementary cycles through each module (one per module, shortest found by search)."""
    found = set()
    for start in g:
        todo = [(start, (start,))]
        seen = set()
        while todo:
            node, path = todo.pop(0)
            for nxt in sorted(g.get(node, ())):
                if nxt == start:
                    i = path.index(min(path))
                    found.add(path[i:] + path[:i] + (path[i],))
                elif nxt not in seen and nxt in g:
                    seen.add(nxt)
                    todo.append((nxt, (*path, nxt)))
    return sorted(found)


def picture() -> str:
    """Layers, their modules and the layers each one uses, in words."""
    g = graph()
    uses: dict[str, set[str]] = defaultdict(set)
    members: dict[str, list[str]] = defaultdict(list)
    for module, imports in g.items():
        layer = layer_of(module)
        if layer is None:
            continue
        members[layer].append(module.removeprefix("beaksense."))
        uses[layer].update(
            other for t in imports if (other := layer_of(t)) is not None and other != layer
        )
    lines = []
    for layer in LAYERS:
        used = ", ".join(sorted(uses[layer], key=list(LAYERS).index)) or "nothing"
        lines.append(f"{layer:<12} uses {used}")
        lines.append(f"{'':<12} ({', '.join(sorted(members[layer]))})")
    return "\n".join(lines)


if __name__ == "__main__":
    print(picture())
    problems = violations()
    print("\n".join(problems) if problems else "no layer violation, no import cycle")
    sys.exit(1 if problems else 0)
