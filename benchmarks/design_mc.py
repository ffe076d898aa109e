"""`beaksense design`'s predicted 1σ and `beaksense optimise`'s pick against a Monte Carlo of
the estimator on FE grasps.

For each sensor family of ``validation/cosserat/families`` (the prototype, a 0.2 m × 3 mm
aluminium rod sampled at 1 ms, a 0.4 m carbon tube sampled at 2 ms) and three contact points
(10, 50 and 90 % of the grasp zone), the project's FE simulator
(:func:`beaksense.sim.scenarios.simulate_grasp`, compiled kernel when numba is installed)
runs the paper's grasp once — 1 s of free motion (the auto-zero's learning time that
``beaksense design`` assumes), the impact at 1 rad/s, the push, a 2 s hold — and the
configured estimator (impact detection, auto-zero, tracker: ``run_batch``) reads it with
``--grasps`` noise draws (the ``typical`` preset with the family's full scale, residual
offsets of 0.1 mN·m per gauge; :func:`beaksense.design.montecarlo.check_design`). Three
cases: the compliant servo (``ServoParams()``: k_s = 0.6 N·m/rad, the estimator configured
with its 1/k_s, c_s and hub inertia) with the 10° push of ``design``'s default; a rigid
servo with a 3° push; the compliant servo with the estimator left at each family's file
(a rigid servo's model: what a user who does not configure the servo runs). Then
``optimise`` on the prototype's band 90–240 mm (5.5 g at most), its pick and the
prototype read on the geometrically exact (co-rotational) FE beam, where the bias of the
statics is real, with the elastica statics and with the linear ones.
Finally the closed forms in isolation: both estimator methods on noisy steady-state
moments (no detection, no auto-zero).

Usage: ``python benchmarks/design_mc.py [--grasps 400] [--out benchmarks/design-mc.md]``
(about 7 minutes on one core). Not part of ``make test``; ``tests/test_design.py`` runs the
compliant case with 80 grasps per point.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from beaksense.config import SensorConfig, load_config
from beaksense.design.accuracy import (
    NoiseLevels,
    PushForce,
    predicted_errors,
    scaled_sensor_model,
    sensor_model_from_name,
)
from beaksense.design.montecarlo import (
    RESIDUAL_OFFSET_NM,
    DesignCheck,
    check_design,
    estimator_config_for_servo,
    grasp_manoeuvre,
    monte_carlo_errors,
)
from beaksense.design.optimise import optimise_design, section_scale
from beaksense.estimation.pipeline import run_batch
from beaksense.sim.scenarios import simulate_grasp
from beaksense.sim.servo import ServoParams

HERE = Path(__file__).resolve().parent
FAMILIES = HERE.parent / "validation" / "cosserat" / "families"
NAMES = ("prototype", "aluminium-rod", "carbon-tube")
FRACTIONS = (0.1, 0.5, 0.9)
BAND_M = (0.09, 0.24)
FREE_MOTION_S = 1.0


def family(name: str) -> SensorConfig:
    return load_config(FAMILIES / f"{name}.toml")


def _ratio(r: float, e: float) -> str:
    return f"{r:.3f} ± {r * e:.3f}"


def sigma_table(checks: dict[str, list[DesignCheck]]) -> list[str]:
    """Predicted against Monte Carlo σ, per family and point."""
    lines = [
        "| family | x_c [mm] | F [N] | σx pred [mm] | σx MC [mm] | ratio x | σF pred [mN] "
        "| σF MC [mN] | ratio F | reported σx pred / MC [mm] | false impacts | extra events "
        "| valid |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, rows in checks.items():
        for c in rows:
            m = c.mc
            lines.append(
                f"| {name} | {c.point_m * 1e3:.1f} | {c.force_n:.3f} | {c.point_std_m * 1e3:.4f} "
                f"| {m.point_std_m * 1e3:.4f} | {_ratio(c.point_ratio, c.point_ratio_error)} "
                f"| {c.force_std_n * 1e3:.4f} | {m.force_std_n * 1e3:.4f} "
                f"| {_ratio(c.force_ratio, c.force_ratio_error)} "
                f"| {c.reported_point_std_m * 1e3:.3f} / {m.reported_point_std_m * 1e3:.3f} "
                f"| {len(m.false_impacts)} | {len(m.extra_events)} | {m.estimates}/{m.grasps} |"
            )
    return lines


def worst(checks: dict[str, list[DesignCheck]]) -> tuple[float, float, int]:
    ratios = [r for rows in checks.values() for c in rows for r in (c.point_ratio, c.force_ratio)]
    false = sum(
        len(c.mc.false_impacts) + len(c.mc.extra_events) for v in checks.values() for c in v
    )
    return min(ratios), max(ratios), false


def run_family_checks(
    servo: ServoParams, push_deg: float, grasps: int, configure_servo: bool = True
) -> dict:
    sensors = sensor_model_from_name("typical")
    out = {}
    for name in NAMES:
        cfg = family(name)
        x2, L = cfg.grasp_zone_m
        t0 = time.perf_counter()
        out[name] = check_design(
            cfg,
            sensors,
            [x2 + f * (L - x2) for f in FRACTIONS],
            math.radians(push_deg),
            servo=servo,
            grasps=grasps,
            free_motion_s=FREE_MOTION_S,
            configure_servo=configure_servo,
        )
        print(f"{name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return out


def optimise_section(grasps: int) -> list[str]:
    """The optimiser's pick against the prototype on the geometrically exact FE beam."""
    sensors = sensor_model_from_name("typical")
    noise = NoiseLevels.from_sensor_model(sensors)
    servo = ServoParams()
    lines: list[str] = []
    points = [BAND_M[0], 0.5 * (BAND_M[0] + BAND_M[1]), BAND_M[1]]
    for statics in ("elastica", "linear"):
        ref = estimator_config_for_servo(SensorConfig(), servo).with_values(
            estimator__statics=statics
        )
        res = optimise_design(
            ref, noise, BAND_M, max_mass_kg=ref.beam.mass * (1 + 1e-9), free_motion_s=FREE_MOTION_S
        )
        best = res.best
        assert best is not None
        # the same gauges on the pick's section: noise, ADC step and range scale with E Z
        scale = section_scale(best.config(ref), ref)
        pick = best.config(ref).with_values(gauges__range_nm=ref.gauges.range_nm * scale)
        lines += [
            "",
            f"**Statics {statics!r}.** `optimise` picks {best.material.upper()} "
            f"d = {best.diameter_m * 1e3:.2f} mm, L = {best.length_m * 1e3:.1f} mm, "
            f"x2 = {best.x2_m * 1e3:.2f} mm ({best.mass_kg * 1e3:.2f} g): worst predicted total "
            f"error {best.worst_total_error_m * 1e3:.3f} mm (σ {best.worst_point_std_m * 1e3:.3f},"
            f" bias {best.worst_bias_m * 1e3:.3f}) against the prototype's "
            f"{res.reference.worst_total_error_m * 1e3:.3f} mm (σ "
            f"{res.reference.worst_point_std_m * 1e3:.3f}, bias "
            f"{res.reference.worst_bias_m * 1e3:.3f}).",
            "",
            "| design | x_c [mm] | σx pred [mm] | bias pred [mm] | total pred [mm] | σx MC [mm] "
            "| bias MC [mm] | total MC (RMS) [mm] | bias on the linear FE beam [mm] "
            "| false impacts | valid |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        totals = {}
        for label, cfg, own in (
            ("pick", pick, scaled_sensor_model(sensors, scale)),
            ("prototype", ref, sensors),
        ):
            checks = check_design(
                cfg,
                own,
                points,
                math.radians(10.0),
                servo=servo,
                grasps=grasps,
                first_seed=10_000,
                free_motion_s=FREE_MOTION_S,
                beam="nonlinear",
            )
            totals[label] = max(c.total_m for c in checks)
            for c in checks:
                m = c.mc
                linear_fe = linear_beam_bias(cfg, c.point_m, servo)
                lines.append(
                    f"| {label} | {c.point_m * 1e3:.1f} | {c.point_std_m * 1e3:.3f} "
                    f"| {c.point_bias_m * 1e3:+.3f} | {c.predicted_total_m * 1e3:.3f} "
                    f"| {m.point_std_m * 1e3:.3f} | {m.point_bias_m * 1e3:+.3f} "
                    f"| {c.total_m * 1e3:.3f} | {linear_fe * 1e3:+.3f} "
                    f"| {len(m.false_impacts) + len(m.extra_events)} | {m.estimates}/{m.grasps} |"
                )
            print(f"optimise {statics} {label} done", file=sys.stderr, flush=True)
        lines += [
            "",
            f"Worst RMS error over the three points, Monte Carlo: pick {totals['pick'] * 1e3:.3f} "
            f"mm, prototype {totals['prototype'] * 1e3:.3f} mm.",
        ]
    return lines


def linear_beam_bias(cfg: SensorConfig, point_m: float, servo: ServoParams) -> float:
    """The settled point's error on the small-deflection (linear) FE beam, noise-free."""
    configured = estimator_config_for_servo(cfg, servo)
    sim = simulate_grasp(
        configured, point_m, math.radians(10.0), manoeuvre=grasp_manoeuvre(FREE_MOTION_S)
    )
    e = [e for e in run_batch(configured, sim.recording).events if e.valid][-1]
    return float(e.contact_point_m - point_m)


def steady_state_section(seeds: int) -> list[str]:
    """The closed forms in isolation: noisy steady-state moments, offsets known."""
    sensors = sensor_model_from_name("typical")
    noise = NoiseLevels.from_sensor_model(sensors)
    lines = [
        "| family | method | x_c [mm] | σx pred [mm] | σx MC [mm] | ratio | σF pred [mN] "
        "| σF MC [mN] | ratio |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in NAMES:
        cfg = estimator_config_for_servo(family(name), ServoParams())
        x2, L = cfg.grasp_zone_m
        for method in ("paper", "beaksense"):
            for frac in FRACTIONS:
                a = x2 + frac * (L - x2)
                F = float(PushForce().force_n(cfg.flexural_rigidity_nm2, a))
                sx, sf = (float(v) for v in predicted_errors(cfg, noise, a, F, method=method))
                mc = monte_carlo_errors(cfg, sensors, a, F, seeds=seeds, method=method)
                lines.append(
                    f"| {name} | {method} | {a * 1e3:.1f} | {sx * 1e3:.4f} "
                    f"| {mc.point_std_m * 1e3:.4f} | {mc.point_std_m / sx:.3f} "
                    f"| {sf * 1e3:.4f} | {mc.force_std_n * 1e3:.4f} | {mc.force_std_n / sf:.3f} |"
                )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grasps", type=int, default=400, help="noise draws per point")
    parser.add_argument("--out", type=Path, default=HERE / "design-mc.md")
    args = parser.parse_args()
    n = args.grasps
    t0 = time.perf_counter()
    compliant = run_family_checks(ServoParams(), 10.0, n)
    rigid = run_family_checks(ServoParams(rigid=True), 3.0, n // 2)
    unconfigured = run_family_checks(ServoParams(), 10.0, n // 4, configure_servo=False)
    lo_c, hi_c, false_c = worst(compliant)
    lo_r, hi_r, false_r = worst(rigid)
    lo_u, hi_u, false_u = worst(unconfigured)
    se = 100.0 / math.sqrt(2 * n)
    lines = [
        "# `beaksense design` and `optimise` against a Monte Carlo of the estimator",
        "",
        f"Generated by `python benchmarks/design_mc.py --grasps {n}`. The FE simulator runs "
        "each grasp once (1 s of free motion, the impact at 1 rad/s, the push, a 2 s hold); "
        "the configured estimator (impact detection, auto-zero, tracker) reads it with "
        f"{n} noise draws per point (the `typical` preset with the family's `range_nm` as full "
        f"scale, residual offsets of σ {RESIDUAL_OFFSET_NM * 1e3:g} mN·m per gauge, each point "
        "its own seeds). Predicted: `beaksense design` for the same sensor, servo, push and "
        "1 s of free motion (`design_errors`). Ratio = Monte Carlo / predicted ± the Monte "
        f"Carlo's own standard error (≈ ±{se:.1f} % for a Gaussian sample of {n}, from each "
        "sample's kurtosis). *Reported*: the 1σ the estimator gives with its settled estimate "
        "(the model's own 0.15 mm and 0.3 % in quadrature): predicted / mean over the grasps. "
        "False impacts: events before the first contact; extra events: more than one from the "
        "first contact on.",
        "",
        "## Compliant servo, 10° push",
        "",
        "`ServoParams()` (k_s = 0.6 N·m/rad, c_s = 0.01 N·m·s/rad, J = 2e-6 kg·m²), the "
        "estimator configured with its `servo_compliance_rad_per_nm` = 1/k_s, "
        "`servo_damping_nms_per_rad` and `hub_inertia_kg_m2`, as a user of that sensor would.",
        "",
        *sigma_table(compliant),
        "",
        f"Ratios {lo_c:.3f}–{hi_c:.3f}; false impacts and extra events: {false_c}.",
        "",
        "## Rigid servo, 3° push",
        "",
        f"{n // 2} draws per point. The estimator's free-motion model is then the rigid "
        "servo's: the hub's acceleration read from the IMU's angle through a filter of "
        "`observer_filter_rad_s`, so the auto-zero's open-loop residues carry the IMU's "
        "noise 10× (prototype) to 200× (carbon tube) the gauges' noise per sample. The "
        "prediction has their linear share (the offsets' covariance through the model); "
        "the auto-zero clips each gauge's residue on its own at 3× their joint RMS, which "
        "cuts the larger gauge's more often and so decorrelates the two offsets: the force "
        "and the far points, which read the offsets' difference, then spread more than "
        "predicted (`beaksense design` warns above 30×). The false impacts are right after "
        "the detector arms (0.2 s), at rest: the auto-zero's reported offset 1σ (white noise "
        "only) is smaller than the offsets' real error, so the detector's allowance for it "
        "is too small.",
        "",
        *sigma_table(rigid),
        "",
        f"Ratios {lo_r:.3f}–{hi_r:.3f}; false impacts and extra events: {false_r}.",
        "",
        "## Compliant servo, estimator not configured for it",
        "",
        f"{n // 4} draws per point. The simulated servo is `ServoParams()` again, but the "
        "estimator (and the prediction) run each family's file as it is: "
        "`servo_compliance_rad_per_nm` = 0, a rigid servo. The free-motion model then misses "
        "the hub's yield while the beak closes: the auto-zero learns the model's error "
        "with the offsets and the detector sees it, so the spread grows on the stiff rods "
        "(whose moments the servo's yield dominates) and the carbon tube false-alarms; the "
        "soft prototype barely notices.",
        "",
        *sigma_table(unconfigured),
        "",
        f"Ratios {lo_u:.3f}–{hi_u:.3f}; false impacts and extra events: {false_u}.",
        "",
        "## `optimise`: its pick against the prototype",
        "",
        f"`optimise` on the prototype configured for the compliant servo, band "
        f"{BAND_M[0] * 1e3:.0f}–{BAND_M[1] * 1e3:.0f} mm, at most the prototype's 5.5 g, "
        "objective the worst predicted total error √(bias² + σ²) of x_c. Both designs read "
        f"on the geometrically exact FE beam (co-rotational, frictionless sliding contact: "
        f"the truth is the contact's arc length at the end), {n // 2} draws per point. The "
        "last column is the same grasp on the small-deflection (linear) FE beam, noise-free: "
        "against it the elastica statics seem biased by up to −0.7 mm at the far end, the "
        "linear FE beam's own error at 8–10 % tip deflection, not the estimator's. The "
        "pick carries the same gauges: its noise, ADC step and full scale in N·m are the "
        "prototype's times (E Z)/(E Z)_ref, as `optimise` assumes.",
        *optimise_section(n // 2),
        "",
        "## The closed forms in isolation",
        "",
        f"Noisy steady-state moments (8 time constants of the averaging), offsets known, "
        f"{n} seeds, both methods (`monte_carlo_errors`): the formulas alone, no detection, "
        "no auto-zero.",
        "",
        *steady_state_section(n),
        "",
        f"Total run time: {time.perf_counter() - t0:.0f} s.",
    ]
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
