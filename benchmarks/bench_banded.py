"""The simulator's banded routines: ``scipy.linalg`` against the former ctypes binding.

``beaksense.sim.banded`` used to call the OpenBLAS inside NumPy's wheel through
:mod:`ctypes` (``dpbtrs``, ``dsbmv``); it now calls SciPy's wrappers
(``scipy.linalg.get_lapack_funcs`` / ``get_blas_funcs``). This benchmark measures, in one
run:

* µs per bound solve (``dpbtrs``, the per-step solve) and per bound banded product
  (``dsbmv``) with both, on the iteration matrix of 60/120/240 elements, taking turns
  (the former module is loaded from the git history, the last version that had it), with
  the largest difference of their solutions against the round-off bound of a banded
  Cholesky solve;
* the pure kernel's steps per second on a 2 s grasp at 120 elements in fresh processes of
  the former tree and of this one (taking turns), and the largest difference of the
  recorded moments between the two;
* what importing ``scipy.linalg`` adds to a fresh process (the binding's reason to be).

Run alone with ``python benchmarks/bench_banded.py [--out benchmarks/banded.md]``
(``--before REV``: the commit whose ``beaksense`` is the former tree; default: the parent
of the commit that removed the ctypes binding).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tarfile
import tempfile
import time
import timeit
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ELEMENTS = (60, 120, 240)
REPEATS = 7
NUMBER = 2000
KERNEL_ROUNDS = 3


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True
    ).stdout


def former_revision() -> str:
    """The newest commit whose ``beaksense/sim/banded.py`` has the ctypes binding."""
    changes = _git("log", "--format=%H", "-S", "_NumpyOpenblas", "--", "beaksense/sim/banded.py")
    newest = changes.split()[0]  # the removal if it is committed, else the addition
    text = _git("show", f"{newest}:beaksense/sim/banded.py")
    return newest if "_NumpyOpenblas" in text else newest + "^"


def former_module(rev: str) -> types.ModuleType:
    """The former ``beaksense.sim.banded`` (it imports only NumPy, ctypes and the errors)."""
    module = types.ModuleType("banded_ctypes")
    code = _git("show", f"{rev}:beaksense/sim/banded.py")
    exec(compile(code, f"{rev[:10]}:beaksense/sim/banded.py", "exec"), module.__dict__)
    return module


def per_call(results: list[str], former: types.ModuleType) -> None:
    """µs per bound solve and product, both bindings taking turns; their difference."""
    import numpy as np

    from beaksense.config import SensorConfig
    from beaksense.sim.banded import get_lapack
    from beaksense.sim.simulator import BeakModel, SimulationParams

    sys.path.insert(0, str(ROOT))
    from tests.roundoff import gamma

    old = former.numpy_openblas()
    if old is None:
        results += ["(this NumPy ships no ILP64 OpenBLAS: the former binding cannot run)", ""]
        return
    new = get_lapack()
    results += [
        f"### µs per call (best of {REPEATS} × {NUMBER}, taking turns)",
        "",
        "| elements | n | `dpbtrs` ctypes | `dpbtrs` scipy | ratio | `dsbmv` ctypes | "
        "`dsbmv` scipy | ratio | max rel. difference of the solves | round-off bound |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n_el in ELEMENTS:
        model = BeakModel(SensorConfig(), SimulationParams(n_elements=n_el))
        factor, K_ab = model.ops.iteration_factor, model.K_ab
        n, kd = model.n, factor.shape[0] - 1
        b = np.random.default_rng(1).standard_normal(n)
        times: dict[str, list[float]] = {k: [] for k in ("so", "sn", "mo", "mn")}
        calls = {}
        for key, lib in (("o", old), ("n", new)):
            work, x, y = b.copy(), b.copy(), np.zeros(n)
            calls["s" + key] = lib.bind_solve(factor, work)
            calls["m" + key] = lib.bind_sbmv(K_ab, x, y, -1.0, 1.0)
        for _ in range(REPEATS):
            for key, call in calls.items():
                times[key].append(timeit.timeit(call, number=NUMBER) / NUMBER)
        t = {k: min(v) * 1e6 for k, v in times.items()}
        x_old, x_new = old.cho_solve(factor, b), new.cho_solve(factor, b)
        U = np.zeros((n, n))
        for k in range(kd + 1):
            U += np.diag(factor[kd - k, k:], k)
        # both solves err by at most the backward error γ_{3kd+4}|Uᵀ||U| mapped through
        # S⁻¹: |Δx| ≤ |S⁻¹| γ |Uᵀ||U| |x| (first order), twice for the difference
        S_inv = np.linalg.inv(U.T @ U)
        bound = 2 * gamma(3 * kd + 4) * np.abs(S_inv) @ (np.abs(U.T) @ np.abs(U) @ np.abs(x_new))
        diff = np.max(np.abs(x_old - x_new)) / np.max(np.abs(x_new))
        rel_bound = np.max(bound) / np.max(np.abs(x_new))
        results.append(
            f"| {n_el} | {n} | {t['so']:.2f} | {t['sn']:.2f} | {t['sn'] / t['so']:.2f} | "
            f"{t['mo']:.2f} | {t['mn']:.2f} | {t['mn'] / t['mo']:.2f} | {diff:.1e} | "
            f"{rel_bound:.1e} |"
        )
        print(f"{n_el} elements: {t}", flush=True)
    results.append("")


_KERNEL = """
import math, sys, time
import numpy as np
from beaksense.config import SensorConfig
from beaksense.sim.integrator import IntegratorParams
from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams
cfg = SensorConfig()
out = []
for rigid in (False, True):
    kernel = IntegratorParams(kernel="python")
    m = BeakModel(cfg, SimulationParams(servo=ServoParams(rigid=rigid), integrator=kernel))
    run = lambda: simulate_grasp(cfg, 0.24, math.radians(3.0), model=m, manoeuvre=GraspManoeuvre(),
                                 duration_s=2.0)
    res = run()
    np.save(sys.argv[1] + ("rigid" if rigid else "compliant") + ".npy",
            np.stack([res.recording.gamma1, res.recording.gamma2]))
    steps = round(2.0 / cfg.estimator.sample_period_s) * m.substeps
    wall = cpu = math.inf
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        run()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    out += [steps / wall, steps / cpu]
print(*out)
"""


def _run(args: list[str], pythonpath: str) -> str:
    env = dict(os.environ, PYTHONPATH=pythonpath)
    with tempfile.TemporaryDirectory() as cwd:
        return subprocess.run(
            [sys.executable, *args], capture_output=True, text=True, check=True, env=env, cwd=cwd
        ).stdout


def kernel_steps(results: list[str], rev: str) -> None:
    """Steps/s of the pure kernel, the former tree and this one in fresh processes."""
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        before = Path(tmp) / "before"
        before.mkdir()
        archive = Path(tmp) / "before.tar"
        with archive.open("wb") as handle:
            subprocess.run(
                ["git", "-C", str(ROOT), "archive", rev, "beaksense"], stdout=handle, check=True
            )
        with tarfile.open(archive) as tar:
            tar.extractall(before, filter="data")
        best = {"before": [0.0] * 4, "here": [0.0] * 4}
        trees = {"before": str(before), "here": str(ROOT)}
        for _ in range(KERNEL_ROUNDS):
            for name, path in trees.items():
                prefix = str(Path(tmp) / name)
                out = [float(v) for v in _run(["-c", _KERNEL, prefix], path).split()]
                best[name] = [max(a, b) for a, b in zip(best[name], out, strict=True)]
                print(name, out, flush=True)
        diffs = []
        for servo in ("compliant", "rigid"):
            a = np.load(Path(tmp) / f"before{servo}.npy")
            b = np.load(Path(tmp) / f"here{servo}.npy")
            diffs.append(float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    results += [
        f"### Pure kernel, 120 elements, 2 s grasp (fresh processes, best of "
        f"{KERNEL_ROUNDS} rounds × 3 runs)",
        "",
        "| servo | ctypes: steps/s wall (CPU) | scipy: steps/s wall (CPU) | scipy / ctypes "
        "(CPU) | max rel. difference of Γ1, Γ2 |",
        "|---|---:|---:|---:|---:|",
    ]
    for i, servo in enumerate(("compliant", "rigid")):
        b, h = best["before"][2 * i : 2 * i + 2], best["here"][2 * i : 2 * i + 2]
        results.append(
            f"| {servo} | {b[0]:.0f} ({b[1]:.0f}) | {h[0]:.0f} ({h[1]:.0f}) | "
            f"{h[1] / b[1]:.2f} | {diffs[i]:.1e} |"
        )
    results.append("")


def scipy_import(results: list[str]) -> None:
    """What ``import scipy.linalg`` adds to a fresh process that has NumPy (best of 7)."""
    code = (
        "import time; import numpy; t0 = time.perf_counter(); c0 = time.process_time(); "
        "import scipy.linalg; print(time.perf_counter() - t0, time.process_time() - c0)"
    )
    runs = [[float(v) for v in _run(["-c", code], str(ROOT)).split()] for _ in range(7)]
    wall, cpu = min(r[0] for r in runs), min(r[1] for r in runs)
    results += [
        f"`import scipy.linalg` after NumPy in a fresh process: {wall * 1e3:.0f} ms wall, "
        f"{cpu * 1e3:.0f} ms CPU (best of 7): the start-up that `beaksense simulate` now "
        "pays, and that the ctypes binding avoided.",
        "",
    ]


def run(results: list[str], rev: str | None = None) -> None:
    """Append the three sections (skipped outside a git checkout)."""
    results += ["## Banded routines: `scipy.linalg` against the former ctypes binding", ""]
    try:
        rev = rev or former_revision()
        former = former_module(rev)
    except (subprocess.CalledProcessError, FileNotFoundError, IndexError):
        results += ["(not a git checkout with the former binding: not measured)", ""]
        return
    results += [
        f"Former binding: `beaksense/sim/banded.py` of {_git('rev-parse', '--short', rev).strip()}"
        f"; load average at the start {os.getloadavg()[0]:.1f}.",
        "",
    ]
    per_call(results, former)
    kernel_steps(results, rev)
    scipy_import(results)


if __name__ == "__main__":
    import argparse
    import platform

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--before", help="commit of the former tree (default: found in git)")
    parser.add_argument("--out", type=Path, help="also write the markdown to this file")
    args = parser.parse_args()
    lines = [
        "# Banded routines benchmark",
        "",
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}, Python {platform.python_version()}, "
        f"{platform.machine()}, {os.cpu_count()} cores (shared)",
        "",
    ]
    run(lines, args.before)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text, encoding="utf-8")
