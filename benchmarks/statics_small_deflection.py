"""The elastica statics beside the linear ones at small deflection, on three sensor families.

For each family (the prototype, a 0.2 m × 3 mm aluminium rod, the carbon rod of
docs/design/carbon.toml; ``tests/sensor_families.py``), noise-free grasps over the grasp
zone (8 contact points, 85–295 mm on the prototype) at attitudes −45° to 45°, with pushes
that give linear tip deflections from 0.5 % to 10 % of L, from three sources: the synthetic
grasp (``beaksense.synthetic.synthetic_grasp``, rigid servo) and the finite-element
simulator (``beaksense.sim.scenarios.simulate_grasp``, linear beam) with a rigid and a
compliant servo. Each grasp is estimated with ``statics = "linear"`` and ``"elastica"``;
the table gives the largest differences of the settled estimates by tip deflection (the
settled linear estimate's F u² (3L − u)/(6 EI L)):

* elastica − linear, at θu = 0 (where the exact statics reduce to the linear ones) and at
  every attitude (where they do not: the weight's axial component and the free beam's own
  moments);
* elastica − the closed-form small-deflection limit of the exact statics
  (``tests/reference_small_deflection.py``) for the settled linear estimate.

And on the geometrically exact simulator (prototype, rigid servo, auto-zero off so that
the gauges read absolute moments): both statics against the simulator's own contact.

Nothing is asserted. Run with
``python benchmarks/statics_small_deflection.py [--out benchmarks/statics-small-deflection.md]``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.estimation.pipeline import run_batch
from beaksense.sim.scenarios import simulate_grasp
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import SimulationParams
from beaksense.synthetic import synthetic_grasp
from tests.reference_small_deflection import SmallDeflectionBeam
from tests.sensor_families import FAMILIES

TIP_FRACTIONS = (0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.075, 0.10)
ATTITUDES_DEG = (-45.0, -30.0, -15.0, 0.0, 15.0, 30.0, 45.0)
FE_ATTITUDES_DEG = (-45.0, 0.0, 45.0)
BINS = (0.02, 0.10)
N_POINTS = 8


def _points(cfg: SensorConfig) -> np.ndarray:
    x2, L = cfg.gauges.x2_m, cfg.length_m
    return np.linspace(x2 + max(0.006, 0.02 * L), L - 0.005, N_POINTS)


def _reference(cfg: SensorConfig) -> SmallDeflectionBeam:
    rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    return SmallDeflectionBeam(cfg.length_m, cfg.gauges.x2_m, cfg.flexural_rigidity_nm2, rho_g)


def _recordings(cfg: SensorConfig, source: str):
    """(recording, run config, θu at first contact [deg]) of every grasp of ``source``."""
    L = cfg.length_m
    attitudes = ATTITUDES_DEG if source == "synthetic" else FE_ATTITUDES_DEG
    for s_c in _points(cfg):
        for fraction in TIP_FRACTIONS:
            push = fraction * 2.0 * L / (3.0 * L - s_c)  # rigid: F = 3 EI Δθ / x_c²
            for att in attitudes:
                if source == "synthetic":
                    g = synthetic_grasp(cfg, float(s_c), push, math.radians(att))
                    yield g.recording, cfg, att
                    continue
                rigid = source == "FE, rigid servo"
                params = SimulationParams(servo=ServoParams(rigid=rigid))
                run = cfg.with_values(
                    estimator__servo_compliance_rad_per_nm=0.0
                    if rigid
                    else 1.0 / params.servo.stiffness_nm_rad
                )
                sim = simulate_grasp(
                    run, float(s_c), push, attitude_rad=math.radians(att), params=params
                )
                yield sim.recording, run, att


def _measure(name: str, cfg: SensorConfig, source: str) -> dict[str, float]:
    ref = _reference(cfg)
    L, ei = cfg.length_m, cfg.flexural_rigidity_nm2
    worst: dict[str, float] = defaultdict(float)
    for rec, run, att in _recordings(cfg, source):
        lin, ela = (
            run_batch(run.with_values(estimator__statics=s), rec).events
            for s in ("linear", "elastica")
        )
        if not (lin and ela and lin[-1].valid and ela[-1].valid) or (
            lin[-1].release_time_s is not None
        ):
            worst["skipped"] += 1
            continue
        a, b = lin[-1], ela[-1]
        v = a.force_n * a.contact_point_m**2 * (3 * L - a.contact_point_m) / (6 * ei * L)
        dx = abs(b.contact_point_m - a.contact_point_m) * 1e3
        df = abs(b.force_n / a.force_n - 1.0) * 100
        idx = b.estimate_index
        theta = float(rec.theta_u[idx]) + run.estimator.servo_compliance_rad_per_nm * float(
            rec.gamma1[idx]
        )
        s_ref, f_ref = ref.invert(a.contact_point_m, a.force_n, theta)
        rx = abs(b.contact_point_m - s_ref) * 1e3
        rf = abs(b.force_n / f_ref - 1.0) * 100
        worst["grasps"] += 1
        for limit in BINS:
            if v > limit:
                continue
            key = f"{limit:g}"
            for label, value in (("dx", dx), ("df", df), ("rx", rx), ("rf", rf)):
                worst[f"{label}@{key}"] = max(worst[f"{label}@{key}"], value)
                if att == 0.0:
                    worst[f"{label}0@{key}"] = max(worst[f"{label}0@{key}"], value)
            worst[f"n@{key}"] += 1
    print(name, source, dict(worst), flush=True)
    return worst


def _exact_simulator() -> list[str]:
    """Both statics against the geometrically exact simulator (prototype, rigid servo)."""
    cfg = FAMILIES["prototype"].with_values(
        estimator__method="beaksense", estimator__offset_memory_s=0.0
    )
    params = SimulationParams(servo=ServoParams(rigid=True))
    L, ei = cfg.length_m, cfg.flexural_rigidity_nm2
    worst: dict[str, float] = defaultdict(float)
    for s_c in (0.12, 0.2, 0.28):
        for push_deg in (0.5, 1.0, 2.0, 4.0):
            for att in FE_ATTITUDES_DEG:
                sim = simulate_grasp(
                    cfg,
                    s_c,
                    math.radians(push_deg),
                    attitude_rad=math.radians(att),
                    params=params,
                    beam="nonlinear",
                )
                s_true, f_true = float(sim.contact_arc_length_m[-1]), sim.final_force_n
                v = f_true * s_true**2 * (3 * L - s_true) / (6 * ei * L)
                for statics in ("linear", "elastica"):
                    res = run_batch(cfg.with_values(estimator__statics=statics), sim.recording)
                    if res.reason[-1] != Reason.VALID:  # the held state: the last sample
                        continue
                    for limit in BINS:
                        if v <= limit:
                            k = f"{statics}@{limit:g}"
                            dx = abs(float(res.contact_point_m[-1]) - s_true)
                            df = abs(float(res.force_n[-1]) / f_true - 1)
                            worst["x" + k] = max(worst["x" + k], dx)
                            worst["f" + k] = max(worst["f" + k], df)
    lines = [
        "## On the geometrically exact simulator",
        "",
        'Prototype, co-rotational beam (`beam="nonlinear"`), rigid servo, noise-free, '
        "auto-zero off; contacts at 120, 200, 280 mm, pushes 0.5°–4°, θu = −45°, 0°, 45°; "
        "the estimate of the last sample (the held state) against the simulator's contact "
        "arc length and force there:",
        "",
        "| tip deflection ≤ | linear point (mm) | linear force (%) | elastica point (mm) "
        "| elastica force (%) |",
        "|---|---|---|---|---|",
    ]
    for limit in BINS:
        k = f"{limit:g}"
        lines.append(
            f"| {100 * limit:g} % | {1e3 * worst['xlinear@' + k]:.3f} | "
            f"{100 * worst['flinear@' + k]:.3f} | {1e3 * worst['xelastica@' + k]:.3f} | "
            f"{100 * worst['felastica@' + k]:.3f} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).with_name("statics-small-deflection.md")
    )
    args = parser.parse_args()
    lines = [
        "# Elastica beside linear statics at small deflection",
        "",
        "`python benchmarks/statics_small_deflection.py` (noise-free; worst over the grid; "
        "tip deflection = the settled linear estimate's F u² (3L − u)/(6 EI L) / L).",
        "",
        "Columns: *elastica − linear* at θu = 0 and at every attitude −45°…45° (settled "
        "estimates, point in mm, force in %); *elastica − closed form*: against the "
        "small-deflection limit of the exact statics for the same linear estimate "
        "(`tests/reference_small_deflection.py`). θu is the attitude at first contact.",
        "",
        "At θu ≠ 0 the elastica − linear difference is the physics, not an error of the "
        "table: the exact statics keep the weight's axial component acting through the "
        "deflection, first order in the load and in ρ g L³/EI (0.087 on the prototype, "
        "≈ 0.006 on the two rods), which the linear statics leave out. The closed form is "
        "the small-deflection limit only; at 10 % of L its column holds the first "
        "large-deflection terms.",
        "",
        "| family | source | tip ≤ | grasps | elastica − linear, θu = 0 | "
        "elastica − linear, ±45° | elastica − closed form, ±45° |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, cfg in FAMILIES.items():
        for source in ("synthetic", "FE, rigid servo", "FE, compliant servo"):
            w = _measure(name, cfg, source)
            for limit in BINS:
                k = f"{limit:g}"
                lines.append(
                    f"| {name} | {source} | {100 * limit:g} % | {int(w['n@' + k])} | "
                    f"{w['dx0@' + k]:.3f} mm / {w['df0@' + k]:.3f} % | "
                    f"{w['dx@' + k]:.3f} mm / {w['df@' + k]:.3f} % | "
                    f"{w['rx@' + k]:.3f} mm / {w['rf@' + k]:.3f} % |"
                )
    lines += ["", *_exact_simulator(), ""]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
