"""Accuracy of the contact-frequency witness on simulated grasps (prints Markdown tables).

For each servo (the simulator's default compliant one, and the rigid one as a control of
the clamped-base equation), attitude (0 and 30°) and contact point x_c (0.09…0.295 m), one
FE grasp (10° push compliant, 3° rigid) is run once; the ``typical`` sensor noise is then
applied with several seeds (one FE run serves all of them) and also left off. The impact is
the pipeline's detection on the noisy log (``run_batch``), and the witness is fitted on the
``buffer_samples`` samples from it and checked against the true x_c with a 2 mm σ.

Columns: ω1 from the characteristic equation at the true x_c; relative error of the fitted
ω (median and largest magnitude over attitudes × seeds); error of the candidate nearest the
truth [mm] (median and largest |·|, all fits, then reliable fits only); fraction of fits
flagged reliable; fraction of the reliable fits consistent with the truth; fraction of
the reliable fits flagged inconsistent with the 20 mm-off estimate; noise-free
relative error and nearest-candidate error at attitudes 0 and 30°.

Usage: ``python tools/frequency_accuracy.py [--seeds 0 1 2 3 4] [--servo compliant rigid]``
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from beaksense.config import load_config
from beaksense.estimation.frequency import FrequencyEstimator, FrequencySettings
from beaksense.estimation.pipeline import run_batch
from beaksense.model.modes import contact_frequencies
from beaksense.recording import Recording
from beaksense.sim.scenarios import simulate_grasp
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams

CONTACT_POINTS_M = (0.09, 0.11, 0.13, 0.15, 0.17, 0.19, 0.21, 0.23, 0.25, 0.27, 0.29, 0.295)
ATTITUDES_DEG = (0.0, 30.0)
STATIC_STD_M = 0.002


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--servo", nargs="+", default=["compliant", "rigid"])
    ap.add_argument("--model-rel-std", type=float, default=None, help="override the setting")
    ap.add_argument("--factor", type=float, default=1.0, help="model_frequency_factor")
    args = ap.parse_args()
    cfg = load_config()
    overrides = {"model_frequency_factor": args.factor}
    if args.model_rel_std is not None:
        overrides["model_rel_std"] = args.model_rel_std
    est = FrequencyEstimator.from_config(cfg, FrequencySettings(**overrides))
    print(f"settings: {est.settings}")
    sensors = {
        s: sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": s}) for s in args.seeds
    }
    fit_s: list[float] = []
    for servo in args.servo:
        rigid = servo == "rigid"
        params = SimulationParams(servo=ServoParams(rigid=rigid))
        model = BeakModel(cfg, params)
        push = math.radians(3.0 if rigid else 10.0)
        print(f"\n### {servo} servo ({math.degrees(push):.0f}° push), seeds {args.seeds}\n")
        print(
            "| x_c mm | ω1 rad/s | ω err % med | max | near err mm med | max | max (reliable) "
            "| reliable | consistent | flags ±20 mm | noise-free ω err % (0°, 30°) "
            "| noise-free err mm |"
        )
        print("|" + "---|" * 12)
        for xc in CONTACT_POINTS_M:
            w1 = float(contact_frequencies(cfg, xc, 1)[0])
            noisy, clean = [], []
            for att in ATTITUDES_DEG:
                r = simulate_grasp(
                    cfg,
                    xc,
                    push,
                    attitude_rad=math.radians(att),
                    params=params,
                    model=model,
                    duration_s=1.2,
                )
                raw = r.raw
                theta_l = np.full(raw.t_s.size, raw.theta_l_rad)
                for seed in [None, *args.seeds]:
                    if seed is None:
                        g1, g2 = raw.gamma1_nm, raw.gamma2_nm
                        thm, thl = raw.theta_motor_rad, theta_l
                    else:
                        g1, g2, thm, thl = sensors[seed].read(
                            cfg, raw.gamma1_nm, raw.gamma2_nm, raw.theta_motor_rad, theta_l
                        )
                    events = run_batch(cfg, Recording.from_arrays(raw.t_s, g1, g2, thm, thl)).events
                    k = events[0].impact_index
                    t0 = time.perf_counter()
                    w = est.witness_at(g1, g2, k, xc, STATIC_STD_M)
                    fit_s.append(time.perf_counter() - t0)
                    wrong = xc + (0.02 if xc <= cfg.length_m - 0.02 else -0.02)
                    row = (
                        100.0 * (w.omega_rad_s / w1 - 1.0),
                        1e3 * (w.nearest_candidate_m(xc) - xc),
                        w.reliable,
                        w.consistent,
                        w.checked(wrong, STATIC_STD_M, est.settings.k_sigma).consistent is False,
                    )
                    (clean if seed is None else noisy).append(row)
            rel = [r[0] for r in noisy]
            err = [abs(r[1]) if math.isfinite(r[1]) else math.inf for r in noisy]
            err_ok = [e for e, r in zip(err, noisy, strict=True) if r[2]]
            n_ok = len(err_ok)
            cons = sum(bool(r[3]) for r in noisy if r[2])
            flags = sum(r[4] for r in noisy if r[2])
            print(
                f"| {xc * 1e3:.0f} | {w1:.1f} | {statistics.median(rel):+.1f} "
                f"| {max(rel, key=abs):+.1f} | {statistics.median(err):.1f} | {max(err):.1f} "
                f"| {max(err_ok) if err_ok else math.nan:.1f} | {n_ok}/{len(noisy)} "
                f"| {cons}/{n_ok} | {flags}/{n_ok} | {clean[0][0]:+.1f}, {clean[1][0]:+.1f} "
                f"| {clean[0][1]:+.1f}, {clean[1][1]:+.1f} |"
            )
    fit_s.sort()
    print(
        f"\nwitness_at per event: median {1e3 * statistics.median(fit_s):.2f} ms, "
        f"max {1e3 * fit_s[-1]:.2f} ms ({len(fit_s)} events)"
    )


if __name__ == "__main__":
    main()
