"""The force loop's fault matrix: every fault at approach, impact and hold, on both harnesses.

Each cell is one grasp (typical noise, one seed per cell) with one fault
(:mod:`beaksense.sim.faults`) placed in one phase, on

* ``sim``: the closed-loop simulator (:func:`beaksense.sim.closed_loop.
  simulate_force_control`, commands handed over in memory), and
* ``emulator``: the FE board on the protocol's lines against the live host session
  (:func:`beaksense.sim.board.run_loopback`: ``beaksense live --control force``'s code on a
  simulated clock).

Reported per fault and phase over the contact points × setpoints: the worst peak true force
(the integrator's internal steps) against the bound min(force_limit_n, max(1.5 F_ref,
F_ref + 0.05 N)), the cells above it, and the final states (``hold``: in contact within
±5 % of the setpoint at the end; ``contact``: in contact, off it; ``open: <why>``: released
or releasing, and why).

    python benchmarks/fault_matrix.py --out benchmarks/fault-matrix.md
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

POINTS_MM = (100.0, 170.0, 230.0, 285.0)
SETPOINTS_N = (0.05, 0.2, 0.4)
PHASES = ("approach", "impact", "hold")
DURATION_S = 4.5
SEED0 = 500


def _bound(f: float, limit: float) -> float:
    return min(limit, max(1.5 * f, f + 0.05))


def _config() -> Any:
    from beaksense.config import SensorConfig

    return SensorConfig().with_values(estimator__servo_compliance_rad_per_nm=1.0 / 0.6)


def _final(mode: int, faults: list[str], force_end: float, f: float) -> str:
    if mode == 2:
        return "hold" if abs(force_end / f - 1.0) <= 0.05 else "contact"
    if mode == 1:
        return "approach"
    why = faults[-1] if faults else "request"
    return f"open: {why}"


def _one(job: tuple[str, str, str, float, float, int]) -> dict[str, Any]:
    harness, kind, phase, x_mm, f, seed = job
    import numpy as np

    from beaksense.sim.faults import Fault
    from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import SimulationParams

    cfg = _config()
    params = SimulationParams(
        servo=ServoParams(),
        sensors=sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": seed}),
    )
    faults = [] if kind == "none" else [Fault(kind, phase=phase)]
    limit = cfg.control.force_limit_n
    start = time.perf_counter()
    if harness == "sim":
        from beaksense.sim.closed_loop import simulate_force_control

        r = simulate_force_control(
            cfg, x_mm * 1e-3, f, params=params, duration_s=DURATION_S, faults=faults
        )
        peak = float(np.max(r.force_peak_n))
        ctrl_mode = r.final_mode
        fault_list = list(r.faults)
        end = float(np.mean(r.force_true_n[-20:]))
    else:
        from beaksense.sim.board import run_loopback

        lb = run_loopback(cfg, x_mm * 1e-3, f, DURATION_S, params=params, faults=faults)
        peak = float(max(lb.report.force_n))
        ctrl = lb.session.controller
        ctrl_mode = 0 if ctrl is None else int(ctrl.mode)
        fault_list = list(lb.session.faults)
        end = float(np.mean(lb.report.force_n[-20:]))
    return {
        "harness": harness,
        "kind": kind,
        "phase": phase,
        "x_mm": x_mm,
        "f": f,
        "peak_n": peak,
        "bound_n": _bound(f, limit),
        "final": _final(ctrl_mode, fault_list, end, f),
        "cpu_s": time.perf_counter() - start,
    }


def run(
    harnesses: list[str],
    kinds: list[str],
    phases: list[str],
    points: list[float],
    setpoints: list[float],
    jobs: int,
    seed0: int = SEED0,
) -> list[dict[str, Any]]:
    work = []
    for h in harnesses:
        for k in kinds:
            for p in phases if k != "none" else ["-"]:
                for i, x in enumerate(points):
                    for j, f in enumerate(setpoints):
                        work.append((h, k, p, x, f, seed0 + 10 * i + j))
    if jobs <= 1:
        return [_one(w) for w in work]
    with ProcessPoolExecutor(jobs) as ex:
        return list(ex.map(_one, work, chunksize=4))


def markdown(rows: list[dict[str, Any]], title: str, command: str) -> str:
    out = [
        f"# {title}",
        "",
        f"`{command}`",
        "",
        f"Compliant servo (k_s = 0.6 N·m/rad, configured), typical noise, x_c = "
        f"{', '.join(f'{x:g}' for x in sorted({r['x_mm'] for r in rows}))} mm × F_ref = "
        f"{', '.join(f'{f:g}' for f in sorted({r['f'] for r in rows}))} N, one seed per cell. "
        "Peak: the largest true force on the integrator's internal steps over the run; bound "
        "= min(force_limit_n, max(1.5 F_ref, F_ref + 0.05 N)).",
        "",
    ]
    for h in dict.fromkeys(r["harness"] for r in rows):
        sel = [r for r in rows if r["harness"] == h]
        n_over = sum(r["peak_n"] > r["bound_n"] for r in sel)
        out += [
            f"## {h}: {n_over} of {len(sel)} runs above the bound",
            "",
            "| fault | phase | worst peak / bound | worst peak [N] (x_c, F_ref) | runs above "
            "| final states |",
            "|---|---|---|---|---|---|",
        ]
        keys = list(dict.fromkeys((r["kind"], r["phase"]) for r in sel))
        for k, p in keys:
            cell = [r for r in sel if (r["kind"], r["phase"]) == (k, p)]
            worst = max(cell, key=lambda r: r["peak_n"] / r["bound_n"])
            above = sum(r["peak_n"] > r["bound_n"] for r in cell)
            finals = Counter(r["final"] for r in cell)
            fin = ", ".join(f"{s} {n}" for s, n in sorted(finals.items()))
            out.append(
                f"| {k} | {p} | {worst['peak_n'] / worst['bound_n']:.2f} | "
                f"{worst['peak_n']:.3f} ({worst['x_mm']:g} mm, {worst['f']:g} N) | "
                f"{above}/{len(cell)} | {fin} |"
            )
        out.append("")
    return "\n".join(out)


def main() -> None:
    from beaksense.sim.faults import FAULT_KINDS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--title", default="Fault matrix")
    p.add_argument("--harness", default="sim,emulator")
    p.add_argument("--faults", default="none," + ",".join(FAULT_KINDS))
    p.add_argument("--phases", default=",".join(PHASES))
    p.add_argument("--points", default=",".join(f"{x:g}" for x in POINTS_MM))
    p.add_argument("--setpoints", default=",".join(f"{f:g}" for f in SETPOINTS_N))
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument(
        "--seed0", type=int, default=SEED0, help="noise seed of the first cell (another draw)"
    )
    a = p.parse_args()
    rows = run(
        a.harness.split(","),
        a.faults.split(","),
        a.phases.split(","),
        [float(v) for v in a.points.split(",")],
        [float(v) for v in a.setpoints.split(",")],
        a.jobs,
        a.seed0,
    )
    command = "python benchmarks/fault_matrix.py " + " ".join(sys.argv[1:])
    text = markdown(rows, a.title, command)
    print(text)
    if a.out is not None:
        a.out.write_text(text, encoding="utf-8")
    cpu = sum(r["cpu_s"] for r in rows)
    print(f"{len(rows)} runs, {cpu:.0f} s of CPU", file=sys.stderr)


if __name__ == "__main__":
    main()
