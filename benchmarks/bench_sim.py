"""Simulator speed and accuracy, for ``make bench``.

Speed: wall time per simulated second of a 2 s grasp, with the pure step kernel
(NumPy/LAPACK calls per step) and the compiled one (numba), rigid and compliant servo, at
60/120/240 elements. Target: at 120 elements the compiled kernel runs at least 100× faster
than real time. Start-up: ``beaksense simulate`` in a fresh interpreter, its wall time
split into imports (``python -X importtime``) and the rest, and numba's one-off cost in a
fresh process. Written as results, never asserted (no timed asserts).

Also: the banded routines of ``scipy.linalg`` against the former ctypes binding to NumPy's
OpenBLAS (:func:`providers`, ``bench_banded.py``), and the rejected dense alternative.

Run alone with ``python benchmarks/bench_sim.py [--out benchmarks/sim.md]`` (speed and
start-up), ``--accuracy`` (:func:`accuracy`), ``--startup`` (only the start-up tables);
``--before DIR`` adds the start-up of the checkout in DIR (an earlier tree) to the same
rounds, for a before/after comparison. The start-up runs copies of each tree's package,
once with bytecode caches (as installed) and once compiled from source at every start.
"""

from __future__ import annotations

import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ELEMENTS = (60, 120, 240)
SIMULATED_S = 2.0
REPEATS = 5
STARTUP_RUNS = 11
SIMULATE_ARGS = ["simulate", "--contact-mm", "240", "--push-deg", "3"]


def _time_grasp(
    n_elements: int, rigid: bool, kernel: str, lapack: str = "auto"
) -> tuple[float, float, float, int, int]:
    """(best wall and CPU time [s] of a 2 s grasp, internal step [s], steps, DOFs)."""
    from beaksense.config import SensorConfig
    from beaksense.sim.integrator import IntegratorParams
    from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import BeakModel, SimulationParams

    cfg = SensorConfig()
    params = SimulationParams(
        n_elements=n_elements,
        servo=ServoParams(rigid=rigid),
        integrator=IntegratorParams(kernel=kernel, lapack=lapack),
    )
    model = BeakModel(cfg, params)
    man = GraspManoeuvre()
    run = lambda: simulate_grasp(  # noqa: E731
        cfg, 0.24, math.radians(3.0), model=model, manoeuvre=man, duration_s=SIMULATED_S
    )
    run()  # the compiled kernel loads (or compiles) its machine code on the first call
    best = best_cpu = math.inf
    for _ in range(REPEATS):
        t0, c0 = time.perf_counter(), time.process_time()
        run()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    n_steps = round(SIMULATED_S / cfg.estimator.sample_period_s) * model.substeps
    return best, best_cpu, model.step_s, n_steps, model.n


def run(results: list[str], before: str | None = None) -> None:
    """Append markdown lines: real-time factors of both kernels, then the start-up split
    (with the checkout in the folder ``before`` beside it, if given)."""
    from beaksense.sim.integrator import COMPILED_BREAK_EVEN_DOF_STEPS, resolve_kernel

    compiled = resolve_kernel("auto") == "compiled"
    results.append("## Simulator speed (2 s grasp, x_c = 240 mm, push 3°)")
    results.append("")
    results.append(
        "| elements | servo | step [ms] | python: µs/step | × real time (CPU) | "
        "compiled: µs/step | × real time (CPU) | speed-up |"
    )
    results.append("|---:|---|---:|---:|---:|---:|---:|---:|")
    per_dof_step = {"python": [], "compiled": []}
    for n in ELEMENTS:
        for rigid in (False, True):
            cells = []
            walls = {}
            for kernel in ("python", "compiled") if compiled else ("python",):
                wall, cpu, step, n_steps, dofs = _time_grasp(n, rigid, kernel)
                walls[kernel] = wall
                per_dof_step[kernel].append(cpu / (n_steps * dofs))
                cells += [
                    f"{wall / n_steps * 1e6:.2f}",
                    f"{SIMULATED_S / wall:.0f} ({SIMULATED_S / cpu:.0f})",
                ]
            if not compiled:
                cells += ["—", "—"]
            ratio = f"{walls['python'] / walls['compiled']:.1f}×" if compiled else "—"
            results.append(
                f"| {n} | {'rigid' if rigid else 'compliant'} | {step * 1e3:.4f} | "
                + " | ".join(cells)
                + f" | {ratio} |"
            )
    results.append("")
    results.append(
        "Target: ≥ 100× real time at 120 elements (compiled). Wall time of the whole "
        f"`simulate_grasp` (trajectory, sensors, recording included), best of {REPEATS} runs "
        "after one warm-up run, model assembly excluded (it is done once per sweep); in "
        "brackets the same from the process's CPU time (less sensitive to other load on "
        f"the machine; load average at the start: {os.getloadavg()[0]:.1f})."
        + ("" if compiled else " numba is not installed: compiled kernel not measured.")
    )
    results.append("")
    if compiled:
        py = statistics.median(per_dof_step["python"])
        co = statistics.median(per_dof_step["compiled"])
        one_off_wall, one_off = numba_start_up_s()
        results.append(
            f"Cost per DOF and step (CPU): python {py * 1e6:.3f} µs, compiled "
            f"{co * 1e6:.4f} µs. numba's one-off cost in a fresh process (import + loading "
            f"the cached kernel, best of {STARTUP_RUNS}): {one_off:.2f} s of CPU "
            f"({one_off_wall:.2f} s wall), repaid after "
            f"{one_off / (py - co):.2e} DOF-steps (`COMPILED_BREAK_EVEN_DOF_STEPS` = "
            f"{COMPILED_BREAK_EVEN_DOF_STEPS:.2g}; "
            f"≈ {one_off / (py - co) / (241 * 1800):.0f} s simulated at 120 elements)."
        )
        results.append("")
    providers(results)
    if before:
        kernel_before_after(results, before)
    startup(results, before)


_KERNEL_TIMING = """
import math, time
from beaksense.config import SensorConfig
from beaksense.sim.integrator import IntegratorParams
from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams
cfg = SensorConfig()
for rigid in (False, True):
    kernel = IntegratorParams(kernel="python")
    m = BeakModel(cfg, SimulationParams(servo=ServoParams(rigid=rigid), integrator=kernel))
    run = lambda: simulate_grasp(cfg, 0.24, math.radians(3.0), model=m, manoeuvre=GraspManoeuvre(),
                                 duration_s=2.0)
    run()
    best = math.inf
    for _ in range(5):
        c0 = time.process_time()
        run()
        best = min(best, time.process_time() - c0)
    print(best / (round(2.0 / cfg.estimator.sample_period_s) * m.substeps))
"""


def kernel_before_after(results: list[str], before: str) -> None:
    """Append the pure kernel's CPU time per step at 120 elements in this tree and in the
    checkout ``before`` (fresh processes taking turns, best of three rounds)."""
    here = str(Path(__file__).resolve().parents[1])
    best = {"here": [math.inf, math.inf], "before": [math.inf, math.inf]}
    for _ in range(3):
        for name, path in (("here", here), ("before", before)):
            out = _python(["-c", _KERNEL_TIMING], path).stdout.split()
            best[name] = [min(a, float(b)) for a, b in zip(best[name], out, strict=True)]
    results.append(
        f"## Pure kernel before/after (120 elements, 2 s grasp, CPU µs/step; before: "
        f"`{Path(before).name}`)"
    )
    results.append("")
    results.append("| servo | before | here | here / before |")
    results.append("|---|---:|---:|---:|")
    for i, servo in enumerate(("compliant", "rigid")):
        b, h = best["before"][i], best["here"][i]
        results.append(f"| {servo} | {b * 1e6:.2f} | {h * 1e6:.2f} | {h / b:.2f} |")
    results.append("")


def providers(results: list[str]) -> None:
    """Append the banded routines of ``scipy.linalg`` against the former ctypes binding
    (``bench_banded.py``), and the rejected dense alternative: one solve with the explicit
    inverse of the iteration matrix against ``dpbtrs``."""
    import timeit

    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_banded

    from beaksense.config import SensorConfig
    from beaksense.sim.banded import get_lapack
    from beaksense.sim.simulator import BeakModel, SimulationParams

    bench_banded.run(results)
    lines = []
    for n in (60, 120, 240):
        model = BeakModel(SensorConfig(), SimulationParams(n_elements=n))
        factor = model.ops.iteration_factor
        U = np.zeros((model.n, model.n))
        for k in range(factor.shape[0]):
            U += np.diag(factor[factor.shape[0] - 1 - k, k:], k)
        S = U.T @ U
        inverse = np.linalg.inv(S)
        b = np.random.default_rng(1).standard_normal(model.n)
        banded = get_lapack()
        work, out = b.copy(), np.empty_like(b)
        solve = banded.bind_solve(factor, work)

        def band_step(work=work, b=b, solve=solve) -> None:
            work[:] = b
            solve()

        def dense_step(out=out, b=b, inverse=inverse) -> None:
            out[:] = b
            np.matmul(inverse, b, out=out)

        t_band = min(timeit.repeat(band_step, number=2000, repeat=5)) / 2000
        t_dense = min(timeit.repeat(dense_step, number=2000, repeat=5)) / 2000
        x = banded.cho_solve(factor, b)
        err = np.max(np.abs(inverse @ b - x)) / np.max(np.abs(x))
        lines.append(
            f"{n} elements: `dpbtrs` {t_band * 1e6:.1f} µs, dense inverse product "
            f"{t_dense * 1e6:.1f} µs, difference {err:.1e} relative (cond S = "
            f"{np.linalg.cond(S):.1e})"
        )
    results.append(
        "Rejected: a dense solve with NumPy alone (explicit inverse of the iteration matrix "
        "S, computed once; one product per step), compliant servo: " + "; ".join(lines) + "."
    )
    results.append("")


def numba_start_up_s(pythonpath: str | None = None) -> tuple[float, float]:
    """Best wall and CPU time [s] that importing numba and loading the cached kernel add
    to a fresh process (a 4-element, 50 ms run with each kernel, difference of the two)."""
    code = (
        "import time; t0 = time.perf_counter(); c0 = time.process_time();"
        "from beaksense.config import SensorConfig;"
        "from beaksense.sim.integrator import IntegratorParams;"
        "from beaksense.sim.servo import Trajectory;"
        "from beaksense.sim.simulator import BeakModel, SimulationParams;"
        "p = SimulationParams(n_elements=4, integrator=IntegratorParams(kernel='{k}'));"
        "BeakModel(SensorConfig(), p).run(Trajectory.hold(0.1), 0.0, 0.05);"
        "print(time.perf_counter() - t0, time.process_time() - c0)"
    )
    pythonpath = pythonpath or str(Path(__file__).resolve().parents[1])
    wall, cpu = {}, {}
    for kernel in ("python", "compiled"):
        runs = [
            _python(["-c", code.format(k=kernel)], pythonpath).stdout.split()
            for _ in range(STARTUP_RUNS)
        ]
        wall[kernel] = min(float(r[-2]) for r in runs)
        cpu[kernel] = min(float(r[-1]) for r in runs)
    return wall["compiled"] - wall["python"], cpu["compiled"] - cpu["python"]


def _python(
    args: list[str], pythonpath: str | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run the venv's Python on ``args`` from an empty folder (so that ``-m`` and ``-c`` do
    not pick up the package from the current directory), with ``PYTHONPATH`` if given and
    ``env`` (default: this process's environment)."""
    env = dict(os.environ if env is None else env)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    with tempfile.TemporaryDirectory() as cwd:
        return subprocess.run(
            [sys.executable, *args],
            capture_output=True,
            text=True,
            check=True,
            env=env,
            timeout=300,
            cwd=cwd,
        )


def import_time_s(stderr: str, skip: frozenset[str] = frozenset()) -> float:
    """Total import time [s] of a ``-X importtime`` log: the sum of the cumulative times of
    the top-level entries (name column indented by one space only), leaving out the
    top-level modules named in ``skip``."""
    total_us = 0
    for line in stderr.splitlines():
        parts = line.split("|")
        if not line.startswith("import time:") or len(parts) != 3:
            continue
        name = parts[2]
        top = name.startswith(" ") and not name.startswith("  ")
        if top and parts[1].strip().isdigit() and name.strip() not in skip:
            total_us += int(parts[1])
    return total_us * 1e-6


def _interpreter_imports(env: dict[str, str]) -> frozenset[str]:
    """The top-level imports of the interpreter's own start-up (``python -c pass``:
    ``encodings``, ``site`` and what ``site`` loads, such as the ``.pth`` files of the
    environment)."""
    log = _python(["-X", "importtime", "-c", "pass"], env=env).stderr
    names = set()
    for line in log.splitlines():
        parts = line.split("|")
        top = len(parts) == 3 and parts[2].startswith(" ") and not parts[2].startswith("  ")
        if line.startswith("import time:") and top and parts[1].strip().isdigit():
            names.add(parts[2].strip())
    return frozenset(names)


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _copy_package(checkout: str, destination: Path) -> str:
    """Copy the ``beaksense`` package of ``checkout`` (without bytecode caches) into
    ``destination``; return the folder to put on ``PYTHONPATH``."""
    shutil.copytree(
        Path(checkout) / "beaksense",
        destination / "beaksense",
        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"),
    )
    return str(destination)


def _startup_table(
    results: list[str], configs: list[tuple[str, str | None, str]], env: dict[str, str]
) -> None:
    """Append the start-up rows of ``configs`` (label, kernel, PYTHONPATH) run in ``env``;
    the configurations take turns in every round, so that a change of the machine's load
    hits them alike."""
    walls, cpus, imports, own = ({c[0]: [] for c in configs} for _ in range(4))
    interpreter = _interpreter_imports(env)
    with tempfile.TemporaryDirectory() as tmp:

        def args(kernel: str | None) -> list[str]:
            out = ["-m", "beaksense.cli", *SIMULATE_ARGS, "--out", str(Path(tmp) / "g.csv")]
            return out + ["--force"] + (["--kernel", kernel] if kernel else [])

        for _, kernel, path in configs:  # warm-up: writes the bytecode caches, if allowed
            _python(args(kernel), path, env)
        for _ in range(STARTUP_RUNS):
            for label, kernel, path in configs:
                t0, c0 = time.perf_counter(), _children_cpu_s()
                _python(args(kernel), path, env)
                walls[label].append(time.perf_counter() - t0)
                cpus[label].append(_children_cpu_s() - c0)
                log = _python(["-X", "importtime", *args(kernel)], path, env).stderr
                imports[label].append(import_time_s(log))
                own[label].append(import_time_s(log, interpreter))
    results.append(
        "| kernel | wall [ms] | CPU [ms] | imports (`-X importtime`) [ms] | "
        "rest: work, CSV, interpreter, exit [ms] | imports / wall | "
        "without the interpreter's own imports [ms] | that / wall |"
    )
    results.append("|---|---:|---:|---:|---:|---:|---:|---:|")
    for label, _, _ in configs:
        # best of the rounds: the machine is shared, and other load only ever adds time
        wall, cpu, imp = min(walls[label]), min(cpus[label]), min(imports[label])
        mine = min(own[label])
        results.append(
            f"| {label} | {wall * 1e3:.0f} | {cpu * 1e3:.0f} | {imp * 1e3:.0f} | "
            f"{(wall - imp) * 1e3:.0f} | {100 * imp / wall:.0f} % | {mine * 1e3:.0f} | "
            f"{100 * mine / wall:.0f} % |"
        )
    results.append("")


def startup(results: list[str], before: str | None = None) -> None:
    """Append the start-up split of ``beaksense simulate`` (default grasp, 2.7 s simulated)
    with each kernel, and of the checkout ``before`` if given.

    Each tree's package is copied to a temporary folder, so that its bytecode caches are
    under control: first as after ``pip install`` (the caches written by a warm-up run, the
    target's case), then compiled from source at every start (``PYTHONDONTWRITEBYTECODE``
    and no cache: a fresh source checkout in an environment that sets it).
    """
    from beaksense.sim.integrator import kernel_for_one_run

    here = str(Path(__file__).resolve().parents[1])
    kernels = ["auto", "python"] + (["compiled"] if kernel_for_one_run(1e12) == "compiled" else [])
    cached_env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    source_env = dict(cached_env, PYTHONDONTWRITEBYTECODE="1")
    before_label = f"before: `{Path(before).name}` (its default)" if before else ""
    load_average = os.getloadavg()[0]
    bare = []
    for _ in range(STARTUP_RUNS):
        t0 = time.perf_counter()
        _python(["-c", "pass"])
        bare.append(time.perf_counter() - t0)
    title = f"## `beaksense {' '.join(SIMULATE_ARGS)}`: start-up vs work"
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"here": _copy_package(here, Path(tmp) / "here")}
        if before:
            trees["before"] = _copy_package(before, Path(tmp) / "before")
        configs = [(k, k, trees["here"]) for k in kernels]
        if before:
            configs.append((before_label, None, trees["before"]))
        results.append(f"{title} (fresh processes, best of {STARTUP_RUNS} rounds)")
        results.append("")
        results.append("With the bytecode caches written (as after `pip install`):")
        results.append("")
        _startup_table(results, configs, cached_env)
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"here": _copy_package(here, Path(tmp) / "here")}
        if before:
            trees["before"] = _copy_package(before, Path(tmp) / "before")
        configs = [("auto", "auto", trees["here"])]
        if before:
            configs.append((before_label, None, trees["before"]))
        results.append(
            "Every module of the package compiled from source at each start "
            "(`PYTHONDONTWRITEBYTECODE=1`, no cache; the installed dependencies keep theirs):"
        )
        results.append("")
        _startup_table(results, configs, source_env)
    results.append(
        f"Load average at the start: {load_average:.1f} (other load stretches the wall "
        "time: where it is well above the CPU time, the machine was busy and the ratios are "
        "low). "
        f"The interpreter alone (`python -c pass`) takes {min(bare) * 1e3:.0f} ms. `auto` runs "
        "the default grasp (≈ 1.2e6 DOF-steps) with the pure kernel: numba's one-off start-up "
        "would cost more than the compiled kernel saves on it. The pure kernel's banded "
        "LAPACK/BLAS calls go to `scipy.linalg` (`beaksense.sim.banded`): the floor of the "
        "imports is NumPy, SciPy's `linalg`, click and the package's own modules; the "
        "compiled kernel adds numba's. The interpreter's own "
        "imports (`encodings`, `site` and what the environment's `.pth` files load, here "
        "an editable install's finder) are part of every Python start; the last two "
        "columns leave them out."
    )
    results.append("")


def accuracy(results: list[str]) -> None:
    """Append the simulator's accuracy checks (not its speed) as markdown lines.

    Statics against eq. 8, free and contact frequencies against the characteristic
    equations, mesh convergence, energy drift and the detector/estimator on simulated grasps.

    Run with ``python benchmarks/bench_sim.py --accuracy``; the tests in
    ``tests/test_sim_*.py`` assert the same quantities.
    """
    import numpy as np
    from scipy import linalg

    from beaksense.config import SensorConfig
    from beaksense.estimation.impact import calibrate_threshold
    from beaksense.estimation.pipeline import run_batch
    from beaksense.model.modes import contact_frequencies, free_cantilever_frequencies
    from beaksense.model.statics import gauge_moments
    from beaksense.sim.fem import build_mesh
    from beaksense.sim.integrator import IntegratorParams
    from beaksense.sim.scenarios import GraspManoeuvre, free_motion_set, simulate_grasp
    from beaksense.sim.servo import ServoParams, Trajectory
    from beaksense.sim.simulator import BeakModel, DampingParams, SimulationParams

    cfg = SensorConfig()
    rigid = SimulationParams(servo=ServoParams(rigid=True))
    results.append("## Simulator accuracy (statics, frequencies, convergence, estimator)")
    results.append("")
    # statics
    worst = 0.0
    for servo in (ServoParams(rigid=True), ServoParams()):
        params = SimulationParams(servo=servo, damping=DampingParams(ratio=0.05))
        push = math.radians(3.0 if servo.rigid else 10.0)
        for x_c in (0.150, 0.2013):
            for att in (0.0, math.radians(45.0), math.radians(-45.0)):
                res = simulate_grasp(
                    cfg,
                    x_c,
                    push,
                    attitude_rad=att,
                    params=params,
                    manoeuvre=GraspManoeuvre(closing_rate_rad_s=0.5, hold_s=1.0),
                )
                rec = res.recording
                thu = float(rec.theta_l[-1] + rec.extras["theta_hub"][-1])
                g1, g2 = gauge_moments(cfg, x_c, res.final_force_n, thu)
                worst = max(worst, abs(rec.gamma1[-1] / g1 - 1), abs(rec.gamma2[-1] / g2 - 1))
    results.append(
        f"- statics vs eq. 8 (x_c 150/201.3 mm, 0°/±45°, rigid+compliant): "
        f"max relative error {100 * worst:.4f} %"
    )
    # modes
    model = BeakModel(cfg, rigid)

    def dense(ab):
        u, n = ab.shape[0] - 1, ab.shape[1]
        A = np.zeros((n, n))
        for k in range(u + 1):
            A += np.diag(ab[u - k, k:], k) + (np.diag(ab[u - k, k:], -k) if k else 0)
        return A

    K, M = dense(model.K_ab), dense(model.M_ab)

    def lowest(K, M, count):
        size = K.shape[0]
        mu = linalg.eigh(M, K, eigvals_only=True, subset_by_index=[size - count, size - 1])
        return np.sort(1 / np.sqrt(mu))

    w = lowest(K, M, 2)
    exact = free_cantilever_frequencies(cfg, 2)
    results.append(
        f"- free cantilever ω1, ω2 = {w[0]:.3f}, {w[1]:.3f} rad/s, errors "
        f"{100 * (w[0] / exact[0] - 1):.2e} %, {100 * (w[1] / exact[1] - 1):.2e} %"
    )
    for ratio in (0.3, 0.5, 0.78, 1.0):
        x_c = ratio * cfg.length_m
        start, weights, _ = model.constraint(x_c)
        g = np.zeros(model.n)
        g[start : start + weights.size] = weights
        Z = linalg.null_space(g[None, :])
        we = lowest(Z.T @ K @ Z, Z.T @ M @ Z, 1)[0]
        ref = contact_frequencies(cfg, x_c, 1)[0]
        results.append(
            f"- contact mode λ = {ratio}: eigen {we:.2f} rad/s vs characteristic "
            f"equation {ref:.2f} rad/s ({100 * (we / ref - 1):+.4f} %)"
        )
    # convergence
    L, EI, rho = cfg.length_m, cfg.flexural_rigidity_nm2, cfg.linear_density_kg_m
    q = rho * cfg.environment.gravity_m_s2
    rows = []
    for n in (15, 30, 60, 120, 240):
        mesh = build_mesh(n, L, EI, rho)
        u = np.zeros(mesh.n_dofs)
        u[2:] = linalg.solve(mesh.stiffness[2:, 2:], -q * mesh.unit_load[2:], assume_a="pos")
        tip = abs(u[-2] / (-q * L**4 / (8 * EI)) - 1)
        mom = abs(mesh.moment_row(0.0) @ u / (-q * L**2 / 2) - 1)
        w1 = lowest(mesh.stiffness[2:, 2:], mesh.mass[2:, 2:], 1)[0]
        rows.append((n, tip, mom, abs(w1 / exact[0] - 1)))
    results.append("")
    results.append("| elements | tip deflection error | clamp moment error | ω1 error |")
    results.append("|---:|---:|---:|---:|")
    for n, tip, mom, w1 in rows:
        results.append(f"| {n} | {tip:.2e} | {mom:.2e} | {w1:.2e} |")
    ns = np.array([r[0] for r in rows], float)
    order_m = np.polyfit(np.log(1 / ns), np.log([r[2] for r in rows]), 1)[0]
    order_w = np.polyfit(np.log(1 / ns[:3]), np.log([r[3] for r in rows[:3]]), 1)[0]
    results.append("")
    results.append(
        f"- fitted orders: clamp moment {order_m:.3f} (all meshes), ω1 {order_w:.3f} "
        "(15/30/60; 120/240 are at float64's floor); tip deflection exact to "
        "round-off (nodal exactness of Hermite elements)"
    )
    # energy
    params = SimulationParams(
        servo=ServoParams(damping_nms_rad=0.0),
        damping=DampingParams(ratio=0.0),
        integrator=IntegratorParams(spectral_radius=1.0),
    )
    m2 = BeakModel(cfg, params)
    q0 = m2.static_state(0.05, 0.6, 0.0)
    run = m2.run(
        Trajectory.hold(0.0),
        0.6,
        5.0,
        initial_state=(q0, np.zeros(m2.n)),
        record_states=True,
        reference_rad=0.0,
    )
    qs, vs = run.states
    E = np.array([m2.mechanical_energy(qs[i], vs[i], 0.0, 0.6, 0.0) for i in range(len(qs))])
    e_eq = m2.mechanical_energy(m2.static_state(0.0, 0.6, 0.0), np.zeros(m2.n), 0.0, 0.6, 0.0)
    results.append(
        f"- energy, compliant hub, θl = 0.6 rad, 5 s: drift "
        f"{100 * np.max(np.abs(E - E[0])) / (E[0] - e_eq):.2e} % of the vibration energy"
    )
    # detector and estimator
    for name, params, push in (
        ("rigid, 3°", rigid, 3.0),
        ("compliant, 10°", SimulationParams(), 10.0),
    ):
        gamma = calibrate_threshold(cfg, [r.recording for r in free_motion_set(cfg, params=params)])
        c = cfg.with_values(estimator__impact_threshold_nm=gamma)
        mdl = BeakModel(cfg, params)
        delays, dx, df = [], [], []
        for x_c in [0.09 + 0.03 * k for k in range(8)] + [0.1013, 0.1377, 0.1955, 0.2561, 0.2893]:
            res = simulate_grasp(cfg, x_c, math.radians(push), model=mdl)
            ev = run_batch(c, res.recording).events[0]
            delays.append(ev.impact_index - res.first_contact_index)
            if ev.valid:
                dx.append(abs(ev.contact_point_m - x_c))
                df.append(abs(ev.force_n / res.final_force_n - 1))
        results.append(
            f"- {name}: γ = {gamma:.4g} N·m; detection delay (samples) "
            f"{min(delays)}–{max(delays)}; max |x_c err| {1e3 * max(dx):.3f} mm, "
            f"max |F err| {100 * max(df):.3f} % ({len(dx)}/{len(delays)} valid)"
        )
    results.append("")


if __name__ == "__main__":
    import argparse
    import platform

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--accuracy", action="store_true", help="accuracy checks, not speed")
    parser.add_argument("--out", type=Path, help="also write the markdown to this file")
    parser.add_argument(
        "--before", help="also the start-up of this (earlier) checkout, in the same run"
    )
    parser.add_argument("--startup", action="store_true", help="only the start-up tables")
    args = parser.parse_args()
    lines: list[str] = [
        "# Simulator benchmarks",
        "",
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}, Python {platform.python_version()}, "
        f"{platform.machine()}, {os.cpu_count()} cores (shared)",
        "",
    ]
    if args.accuracy:
        accuracy(lines)
    elif args.startup:
        startup(lines, args.before)
    else:
        run(lines, args.before)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text, encoding="utf-8")
