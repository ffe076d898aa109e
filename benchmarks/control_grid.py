"""Light setpoints on both servos: worst overshoot, internal peak and settling per grid cell.

The grid of the force controller's light-setpoint targets: F_ref = 0.05, 0.1, 0.3 N at six
contact points 100–285 mm, compliant (k_s = 0.6 N·m/rad, configured as
``servo_compliance_rad_per_nm = 1/0.6``) and rigid servo, ``typical`` noise. Every metric is
on the simulator's true force (``beaksense.report.control.GraspMetrics``):

* overshoot: the largest 5 ms sample after the first contact, max F / F_ref − 1;
* internal peak: the largest force on the integrator's internal steps / F_ref;
* settling: first contact → end of the last 5 ms sample outside F_ref ± 5 %.

Seeds 1000–1002 and the six points are never used for tuning (the tuning grid is
``--points 110,150,190,230,270 --seeds-from 0``); ``--object-stiffness`` puts a
spring-damper object of that stiffness [N/m] at x_c (``inf``: rigid, the default).

    python benchmarks/control_grid.py --out benchmarks/control-grid.md
"""

from __future__ import annotations

import argparse
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

POINTS_MM = (100.0, 140.0, 180.0, 210.0, 250.0, 285.0)
SETPOINTS_N = (0.05, 0.1, 0.3)
TARGET_OVERSHOOT = 0.10
TARGET_PEAK = 1.5
TARGET_SETTLING_S = {"compliant": 0.30, "rigid": 0.40}


def _config(servo: str, overrides: tuple[tuple[str, float], ...] = ()) -> Any:
    from beaksense.config import SensorConfig

    c = 0.0 if servo == "rigid" else 1.0 / 0.6
    return SensorConfig().with_values(estimator__servo_compliance_rad_per_nm=c, **dict(overrides))


def _one(
    job: tuple[str, float, float, int, float, tuple[tuple[str, float], ...]],
) -> dict[str, Any]:
    servo, x_mm, f, seed, stiffness, overrides = job
    import numpy as np

    from beaksense.report.control import GraspMetrics, needs_exact_beam, run_grasp
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import BeakModel, SimulationParams

    cfg = _config(servo, overrides)
    x = x_mm * 1e-3
    kw: dict[str, Any] = {}
    if math.isfinite(stiffness):
        from beaksense.sim.stepped import ObjectModel

        kw["obj"] = ObjectModel(stiffness)
    exact = needs_exact_beam(cfg, x, f) and not math.isfinite(stiffness)
    if exact:
        kw["beam"] = "exact"
        model = None
    else:
        model = BeakModel(cfg, SimulationParams(servo=ServoParams(rigid=servo == "rigid")))
    start = time.perf_counter()
    r = run_grasp(cfg, x, f, seed, model, rigid=servo == "rigid", **kw)
    m = GraspMetrics.of(r, x, f, seed)
    after = r.t_s >= (r.impact_time_s if r.impact_time_s is not None else math.inf)
    return {
        "servo": servo,
        "x_mm": x_mm,
        "f": f,
        "seed": seed,
        "stiffness": stiffness,
        "overshoot": m.overshoot,
        "peak": float(np.max(r.force_peak_n[after])) / f if after.any() else math.nan,
        "settling": m.settling_s,
        "steady": m.steady_error,
        "released": ",".join(r.faults),
        "early": r.detect_time_s is not None
        and (r.impact_time_s is None or r.detect_time_s < r.impact_time_s),
        "beam": "exact" if exact else "linear",
        "cpu_s": time.perf_counter() - start,
    }


def run(
    servos: list[str],
    points_mm: list[float],
    setpoints_n: list[float],
    seeds: list[int],
    stiffnesses: list[float],
    jobs: int,
    overrides: tuple[tuple[str, float], ...] = (),
) -> list[dict[str, Any]]:
    work = [
        (s, x, f, seed, k, overrides)
        for k in stiffnesses
        for s in servos
        for f in setpoints_n
        for x in points_mm
        for seed in seeds
    ]
    if jobs <= 1:
        return [_one(w) for w in work]
    with ProcessPoolExecutor(jobs) as ex:
        return list(ex.map(_one, work, chunksize=2))


def _k(k: float) -> str:
    return "rigid" if not math.isfinite(k) else f"{k:g} N/m"


def markdown(rows: list[dict[str, Any]], command: str) -> str:
    lines = [
        "# Light setpoints on both servos",
        "",
        f"`{command}`",
        "",
        "Worst over the seeds and contact points of each row; overshoot on the 5 ms samples, "
        "internal peak on the integrator's steps, both on the true force.",
        "",
        "| object | servo | F_ref [N] | worst overshoot | worst internal peak / F_ref "
        "| worst settling [s] | worst ss error | released | met |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    keys = sorted({(r["stiffness"], r["servo"], r["f"]) for r in rows})
    for k, s, f in keys:
        sel = [r for r in rows if (r["stiffness"], r["servo"], r["f"]) == (k, s, f)]
        ov = max(r["overshoot"] for r in sel)
        pk = max(r["peak"] for r in sel)
        st = max(r["settling"] for r in sel)
        ss = max(r["steady"] for r in sel)
        rel = sum(bool(r["released"]) for r in sel)
        met = ov <= TARGET_OVERSHOOT and pk <= TARGET_PEAK and st <= TARGET_SETTLING_S[s]
        lines.append(
            f"| {_k(k)} | {s} | {f:g} | {100 * ov:+.1f} % | {pk:.2f} | {st:.3f} | "
            f"{100 * ss:.1f} % | {rel}/{len(sel)} | {'yes' if met and not rel else '**no**'} |"
        )
    lines += [
        "",
        "## Per contact point (worst over the seeds)",
        "",
        "| object | servo | F_ref [N] | x_c [mm] | overshoot | internal peak / F_ref "
        "| settling [s] | beam |",
        "|---|---|---|---|---|---|---|---|",
    ]
    keys4 = sorted({(r["stiffness"], r["servo"], r["f"], r["x_mm"]) for r in rows})
    for k, s, f, x in keys4:
        sel = [r for r in rows if (r["stiffness"], r["servo"], r["f"], r["x_mm"]) == (k, s, f, x)]
        lines.append(
            f"| {_k(k)} | {s} | {f:g} | {x:g} | {100 * max(r['overshoot'] for r in sel):+.1f} % "
            f"| {max(r['peak'] for r in sel):.2f} | {max(r['settling'] for r in sel):.3f} "
            f"| {sel[0]['beam']} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--servos", default="compliant,rigid")
    p.add_argument("--points", default=",".join(f"{x:g}" for x in POINTS_MM), help="mm")
    p.add_argument("--setpoints", default=",".join(f"{f:g}" for f in SETPOINTS_N), help="N")
    p.add_argument("--seeds-from", type=int, default=1000)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--object-stiffness", default="inf", help="N/m, comma-separated")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument(
        "--set", action="append", default=[], help="SECTION__KEY=VALUE configuration override"
    )
    a = p.parse_args()
    overrides = tuple((k, float(v)) for k, v in (item.split("=") for item in a.set))
    rows = run(
        a.servos.split(","),
        [float(v) for v in a.points.split(",")],
        [float(v) for v in a.setpoints.split(",")],
        list(range(a.seeds_from, a.seeds_from + a.seeds)),
        [float(v) for v in a.object_stiffness.split(",")],
        a.jobs,
        overrides,
    )
    import sys

    command = "python benchmarks/control_grid.py " + " ".join(sys.argv[1:])
    text = markdown(rows, command)
    print(text)
    if a.out is not None:
        a.out.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
