"""Speed and verification of the geometrically exact (co-rotational) beam.

Speed: wall time per simulated second of a grasp (x_c = 150 mm, 10° push, both servos)
at 60 / 120 / 240 elements, with the compiled numba kernel and with the vectorised NumPy
path, and the linear FE simulator beside them. Target: ≥ 10× real time at 120 elements
(numba). CPU time is reported next to the wall time because the benchmark machines are
shared: the ratio of the two shows how much of the wall time was waiting for a core.

Verification (``--accuracy``, also run by default): the static errors against the elastica
(tests/reference_elastica.py, ``scipy.integrate.solve_bvp``) at 5, 20 and 40 % of L, the
observed order of convergence, and the first five frequencies against the linear FE.

Run: ``python benchmarks/bench_nonlinear.py [--out benchmarks/nonlinear.md]``.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ELEMENTS = (60, 120, 240)
REPEATS = 7
PUSH_DEG = 10.0
CONTACT_M = 0.15


def _grasp_args(cfg):
    from beaksense.sim.scenarios import GraspManoeuvre

    # close from 13° onto the object at 10°, push 10°, hold 0.5 s: contact most of the time
    return GraspManoeuvre(open_angle_rad=math.radians(13.0), hold_s=0.5)


def _time(n: int, rigid: bool, beam: str, kernel: str, repeats: int) -> dict:
    from beaksense.config import SensorConfig
    from beaksense.sim.scenarios import simulate_grasp
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import BeakModel, SimulationParams

    cfg = SensorConfig()
    params = SimulationParams(n_elements=n, servo=ServoParams(rigid=rigid))
    if beam == "linear":
        model = BeakModel(cfg, params)
    else:
        from beaksense.sim.corotational import CorotationalBeak

        model = CorotationalBeak(cfg, params, kernel=kernel)
    man = _grasp_args(cfg)
    best_wall, best_cpu = math.inf, math.inf
    res = None
    if kernel == "numba":  # load (or compile) the cached kernel outside the timing
        simulate_grasp(cfg, CONTACT_M, math.radians(PUSH_DEG), model=model, manoeuvre=man)
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        res = simulate_grasp(cfg, CONTACT_M, math.radians(PUSH_DEG), model=model, manoeuvre=man)
        best_wall = min(best_wall, time.perf_counter() - w0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    simulated = float(res.raw.t_s[-1])
    iters = getattr(res.raw, "newton_iterations", None)
    return {
        "simulated": simulated,
        "wall": best_wall,
        "cpu": best_cpu,
        "iters": float(np.mean(iters[1:])) if iters is not None else math.nan,
        "force": res.final_force_n,
    }


def speed(results: list[str]) -> None:
    from beaksense.sim import corotational_kernel as ck

    results.append(f"## Speed (grasp at x_c = {CONTACT_M * 1e3:.0f} mm, push {PUSH_DEG:.0f}°)")
    results.append("")
    results.append(
        "| beam | kernel | elements | servo | simulated [s] | wall per sim. s [ms] | "
        "× real time (wall) | × real time (CPU) | Newton it./step |"
    )
    results.append("|---|---|---:|---|---:|---:|---:|---:|---:|")
    kernels = ["numba", "numpy"] if ck.HAVE_NUMBA else ["numpy"]
    ratio = {}
    for n in ELEMENTS:
        for rigid in (True, False):
            servo = "rigid" if rigid else "compliant"
            rows = [("nonlinear", k) for k in kernels]
            if n == 120:
                rows.append(("linear", "scipy"))
            for beam, kernel in rows:
                r = _time(n, rigid, beam, kernel, REPEATS if kernel != "numpy" else 1)
                per_s = r["wall"] / r["simulated"]
                ratio[(n, servo, kernel)] = r["wall"]
                results.append(
                    f"| {beam} | {kernel} | {n} | {servo} | {r['simulated']:.3f} | "
                    f"{per_s * 1e3:.1f} | {1 / per_s:.1f} | {r['simulated'] / r['cpu']:.1f} | "
                    f"{r['iters']:.2f} |"
                )
                print(results[-1], flush=True)
    results.append("")
    if ck.HAVE_NUMBA:
        results.append("numba over NumPy, same run (wall-time ratio):")
        results.append("")
        for n in ELEMENTS:
            for servo in ("rigid", "compliant"):
                q = ratio[(n, servo, "numpy")] / ratio[(n, servo, "numba")]
                results.append(f"- {n} elements, {servo}: {q:.0f}×")
        results.append("")
    results.append(
        f"Best of {REPEATS} runs for numba (after one run that loads the cached machine "
        "code), one run for NumPy; model assembly excluded. Target: ≥ 10× real time at "
        f"120 elements. Load average at the end: {os.getloadavg()[0]:.2f} on "
        f"{os.cpu_count()} cores ({platform.processor() or platform.machine()})."
    )
    results.append("")


def accuracy(results: list[str]) -> None:
    from scipy.linalg import eigh

    from beaksense.config import SensorConfig
    from beaksense.sim.corotational import CorotationalBeak, static_equilibrium
    from beaksense.sim.fem import build_mesh
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import SimulationParams
    from tests.reference_elastica import grasp_elastica
    from tests.test_sim_nonlinear import CASES, THETA_C, X_C, _tangent_and_mass, rod

    cfg = SensorConfig()
    results.append("## Statics against the elastica (solve_bvp), x_c = 200 mm, rigid servo")
    results.append("")
    results.append(
        "| attitude | push | tip defl. / L | s_c − x_c [mm] | elements | tip | Γ1 | Γ2 | "
        "force | s_c [m] |"
    )
    results.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    order_rows = []
    for att, push, _ in CASES:
        ref, _ = grasp_elastica(
            rod(cfg), math.radians(att) - THETA_C, THETA_C, X_C, math.radians(push)
        )
        errs = []
        for n in (30, 60, 120, 240):
            params = SimulationParams(n_elements=n, servo=ServoParams(rigid=True))
            s = static_equilibrium(cfg, X_C, math.radians(push), math.radians(att), params=params)
            e = (
                abs(s.tip_deflection_m / ref.tip_deflection() - 1),
                abs(s.gamma1_nm / ref.moment(0.0) - 1),
                abs(s.gamma2_nm / ref.moment(cfg.gauges.x2_m) - 1),
                abs(s.contact_force_n / ref.lam - 1),
                abs(s.contact_arc_length_m - ref.s_c),
            )
            errs.append(e)
            results.append(
                f"| {att:.0f}° | {push:.1f}° | {ref.tip_deflection() / cfg.length_m:.3f} | "
                f"{(ref.s_c - X_C) * 1e3:.3f} | {n} | " + " | ".join(f"{x:.1e}" for x in e) + " |"
            )
        errs_a = np.array(errs)
        orders = np.log2(errs_a[:-1] / errs_a[1:])
        order_rows.append((att, push, orders))
    results.append("")
    results.append("Relative errors (tip deflection, moments, force); s_c absolute [m].")
    results.append("")
    results.append("Observed order of convergence (Γ1, force, s_c) between successive meshes:")
    results.append("")
    for att, push, orders in order_rows:
        txt = "; ".join(
            f"{a}→{2 * a}: " + ", ".join(f"{orders[i, j]:.2f}" for j in (1, 3, 4))
            for i, a in enumerate((30, 60, 120))
        )
        results.append(f"- {att:.0f}°, {push:.1f}°: {txt}")
    results.append("")
    results.append("## Small-amplitude frequencies against the linear Hermite FE (120 elements)")
    results.append("")
    results.append("| servo | mode | co-rotational [rad/s] | linear FE [rad/s] | rel. difference |")
    results.append("|---|---:|---:|---:|---:|")
    for rigid in (True, False):
        params = SimulationParams(n_elements=120, servo=ServoParams(rigid=rigid))
        K, M = _tangent_and_mass(CorotationalBeak(cfg, params, kernel="numpy"))
        w_nl = np.sqrt(eigh(K, M, eigvals_only=True, subset_by_index=[0, 4]))
        mesh = build_mesh(120, cfg.length_m, cfg.flexural_rigidity_nm2, cfg.linear_density_kg_m)
        first = 2 if rigid else 1
        Kl, Ml = mesh.stiffness[first:, first:].copy(), mesh.mass[first:, first:].copy()
        if not rigid:
            Kl[0, 0] += params.servo.stiffness_nm_rad
            Ml[0, 0] += params.servo.hub_inertia_kg_m2
        w_fe = np.sqrt(eigh(Kl, Ml, eigvals_only=True, subset_by_index=[0, 4]))
        for j in range(5):
            results.append(
                f"| {'rigid' if rigid else 'compliant'} | {j + 1} | {w_nl[j]:.3f} | "
                f"{w_fe[j]:.3f} | {w_nl[j] / w_fe[j] - 1:+.1e} |"
            )
    results.append("")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "nonlinear.md")
    ap.add_argument("--speed-only", action="store_true")
    ap.add_argument("--accuracy-only", action="store_true")
    args = ap.parse_args()
    results = ["# Geometrically exact beam: speed and verification", ""]
    results.append("Written by `python benchmarks/bench_nonlinear.py`.")
    results.append("")
    if not args.accuracy_only:
        speed(results)
    if not args.speed_only:
        accuracy(results)
    args.out.write_text("\n".join(results) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
