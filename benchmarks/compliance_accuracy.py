"""The object's compliance on the contact events: accuracy over stiffness, contact point, servo.

Each run is a regulated grasp (F_ref = 0.2 N, ``typical`` noise) of a spring object of
stiffness k at x_c on the FE beak (``beaksense.sim.stepped.ObjectModel``); the event's
``object_compliance_m_per_n`` is compared with 1/k. Target: within max(10 %, 2 mm/N).

    python benchmarks/compliance_accuracy.py --out benchmarks/compliance-accuracy.md
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

STIFFNESS_N_PER_M = (20.0, 200.0, 2000.0)
POINTS_MM = (100.0, 140.0, 180.0, 210.0, 250.0, 285.0)
FORCE_N = 0.2


def _one(job: tuple[str, float, float, int]) -> dict[str, Any]:
    servo, k, x_mm, seed = job
    from beaksense.config import SensorConfig
    from beaksense.report.control import run_grasp
    from beaksense.sim.stepped import ObjectModel

    c = 0.0 if servo == "rigid" else 1.0 / 0.6
    cfg = SensorConfig().with_values(estimator__servo_compliance_rad_per_nm=c)
    r = run_grasp(cfg, x_mm * 1e-3, FORCE_N, seed, rigid=servo == "rigid", obj=ObjectModel(k))
    ev = r.events[0] if r.events else None
    est = ev.object_compliance_m_per_n if ev is not None else None
    std = ev.object_compliance_std_m_per_n if ev is not None else None
    true = 1.0 / k
    tol = max(0.1 * true, 0.002)
    err = math.nan if est is None else est - true
    return {
        "servo": servo,
        "k": k,
        "x_mm": x_mm,
        "seed": seed,
        "est": est,
        "std": std,
        "err": err,
        "tol": tol,
        "ok": est is not None and abs(err) <= tol,
        "in2sigma": est is not None and std is not None and abs(err) <= 2.0 * std,
    }


def markdown(rows: list[dict[str, Any]], command: str) -> str:
    lines = [
        "# Object compliance on the contact events",
        "",
        f"`{command}`",
        "",
        f"Regulated grasps at F_ref = {FORCE_N:g} N, typical noise, a spring object of "
        "stiffness k; error = estimate − 1/k; tolerance max(10 %, 2 mm/N).",
        "",
        "| servo | k [N/m] | 1/k [mm/N] | worst |error| [mm/N] (x_c) | median |error| "
        "| within tolerance | within 2σ | no estimate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for servo in dict.fromkeys(r["servo"] for r in rows):
        for k in sorted({r["k"] for r in rows}):
            sel = [r for r in rows if r["servo"] == servo and r["k"] == k]
            have = [r for r in sel if r["est"] is not None]
            none = len(sel) - len(have)
            if have:
                worst = max(have, key=lambda r: abs(r["err"]))
                errs = sorted(abs(r["err"]) for r in have)
                med = errs[len(errs) // 2]
                w = f"{1e3 * abs(worst['err']):.1f} ({worst['x_mm']:g} mm)"
            else:
                w, med = "—", math.nan
            lines.append(
                f"| {servo} | {k:g} | {1e3 / k:.2f} | {w} | {1e3 * med:.1f} | "
                f"{sum(r['ok'] for r in sel)}/{len(sel)} | "
                f"{sum(r['in2sigma'] for r in sel)}/{len(sel)} | {none} |"
            )
    lines += [
        "",
        "| servo | k [N/m] | x_c [mm] | errors per seed [mm/N] | tolerance [mm/N] |",
        "|---|---|---|---|---|",
    ]
    for servo in dict.fromkeys(r["servo"] for r in rows):
        for k in sorted({r["k"] for r in rows}):
            for x in sorted({r["x_mm"] for r in rows}):
                sel = [r for r in rows if (r["servo"], r["k"], r["x_mm"]) == (servo, k, x)]
                es = ", ".join("—" if r["est"] is None else f"{1e3 * r['err']:+.1f}" for r in sel)
                lines.append(f"| {servo} | {k:g} | {x:g} | {es} | {1e3 * sel[0]['tol']:.1f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--seeds-from", type=int, default=1000)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--servos", default="compliant,rigid")
    p.add_argument("--jobs", type=int, default=2)
    a = p.parse_args()
    work = [
        (s, k, x, seed)
        for s in a.servos.split(",")
        for k in STIFFNESS_N_PER_M
        for x in POINTS_MM
        for seed in range(a.seeds_from, a.seeds_from + a.seeds)
    ]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(_one, work, chunksize=2))
    command = "python benchmarks/compliance_accuracy.py " + " ".join(sys.argv[1:])
    text = markdown(rows, command)
    print(text)
    if a.out is not None:
        a.out.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
