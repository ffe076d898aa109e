"""False alarms and detection delays of the impact detector, on the project's FE beak.

Simulates (FE, 120 elements, the compliant servo) random free-motion sequences — beak
moves up to 2 rad/s, rests, attitude changes over ±30° — and reads each with several
``typical`` sensor-noise seeds (plus residual gauge offsets): the records with any event
are false alarms, for the beaksense method (the innovations CUSUM) and the paper's fixed
threshold. Then grasps over the grasp zone, attitudes and closing rates: the delay in
samples after the first sample at or after first contact. Writes
``benchmarks/false-alarms.md``. Not part of ``make test`` (minutes).

The free sequences use seeds from 1000 on; the detector was designed on other data (the
validation set's tuning records and FE sequences of seeds 100–119).

Usage: ``python benchmarks/false_alarms.py [--out benchmarks/false-alarms.md]
[--minutes 60] [--seeds 3] [--grasp-seeds 5]``
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import timeit
from pathlib import Path

import numpy as np

from beaksense.config import SensorConfig
from beaksense.estimation.detection import DetectorSettings, ImpactDetector
from beaksense.estimation.pipeline import run_batch
from beaksense.recording import Recording
from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.sequences import SequenceParams, simulate_free_sequence
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams

CONTACT_POINTS_M = (0.09, 0.12, 0.15, 0.18, 0.21, 0.24, 0.27, 0.295)
ATTITUDES_DEG = (0.0, -30.0, 30.0)
PUSH_RAD = math.radians(10.0)
OFFSET_STD_NM = 1e-4
FREE_SEED0 = 1000
SEQUENCE_S = 60.0


def configured(cfg: SensorConfig, method: str) -> SensorConfig:
    """The estimator configured with the simulated servo (k_s, c_s, J_hub)."""
    servo = ServoParams()
    return cfg.with_values(
        estimator__method=method,
        estimator__servo_compliance_rad_per_nm=1.0 / servo.stiffness_nm_rad,
        estimator__servo_damping_nms_per_rad=servo.damping_nms_rad,
        estimator__hub_inertia_kg_m2=servo.hub_inertia_kg_m2,
    )


def reading(cfg: SensorConfig, rec_fn, seed: int) -> Recording:
    rng = np.random.default_rng(10_000 + seed)
    opts = dict(NOISE_PRESETS["typical"], seed=seed)
    opts["gauge1_offset_nm"], opts["gauge2_offset_nm"] = rng.normal(0.0, OFFSET_STD_NM, 2)
    return rec_fn(sensor_model_from_options(opts))


def free_study(cfg: SensorConfig, minutes: float, seeds: int, out: list[str]) -> None:
    model = BeakModel(cfg, SimulationParams(servo=ServoParams()))
    cfgs = {m: configured(cfg, m) for m in ("beaksense", "paper")}
    n_seq = max(1, round(minutes * 60 / SEQUENCE_S))
    alarms = {"beaksense": 0, "paper": 0, "clean": 0}
    times: list[str] = []
    samples = 0
    t0 = time.perf_counter()
    for i in range(n_seq):
        params = SequenceParams(
            duration_s=SEQUENCE_S, attitude_max_rate_rad_s=1.0 if i % 2 else 2.0
        )
        seq = simulate_free_sequence(cfg, FREE_SEED0 + i, params, model=model)
        alarms["clean"] += bool(run_batch(cfgs["beaksense"], seq.recording(cfg)).events)
        for s in range(seeds):
            rec = reading(cfg, lambda m, seq=seq: seq.recording(cfg, m), 100 * (i + 1) + s)
            samples += len(rec)
            for method in ("beaksense", "paper"):
                events = run_batch(cfgs[method], rec).events
                alarms[method] += bool(events)
                if events and method == "beaksense":
                    times.append(f"seq {FREE_SEED0 + i} seed {s}: {events[0].impact_time_s:.2f} s")
        print(f"free sequence {i + 1}/{n_seq}", file=sys.stderr, flush=True)
    hours = samples * cfg.estimator.sample_period_s / 3600
    out.append("## False alarms in free motion\n")
    out.append(
        f"{n_seq} random sequences of {SEQUENCE_S:g} s of FE free motion (120 elements, the "
        f"compliant servo, seeds {FREE_SEED0}–{FREE_SEED0 + n_seq - 1}), each read with "
        f"{seeds} `typical` noise seeds and residual gauge offsets of σ "
        f"{OFFSET_STD_NM * 1e3:g} mN·m: **{hours:.2f} h** of noisy records ({samples} "
        "samples), plus the noise-free reading. Beak: rests of 0.1–1.5 s and moves "
        "between random angles in 0–35°, peak rates 0.2–2 rad/s; attitude θl: rests of "
        "0.3–3 s and changes over ±30° at up to 2 rad/s (odd sequences 1 rad/s); every "
        "move's peak acceleration ≤ 20 rad/s². The estimators are configured with the "
        f"simulated servo. {time.perf_counter() - t0:.0f} s.\n"
    )
    out.append("| estimator | records with a false alarm |")
    out.append("| --- | --- |")
    total = n_seq * seeds
    out.append(
        f"| beaksense (innovations CUSUM), typical noise | {alarms['beaksense']} / {total} |"
    )
    out.append(f"| beaksense, noise-free | {alarms['clean']} / {n_seq} |")
    gamma = cfg.estimator.impact_threshold_nm * 1e3
    out.append(f"| paper (fixed γ = {gamma:g} mN·m), typical noise | {alarms['paper']} / {total} |")
    out.append("")
    if times:
        out.append("beaksense alarms: " + "; ".join(times) + "\n")


def grasp_study(cfg: SensorConfig, grasp_seeds: int, out: list[str]) -> None:
    model = BeakModel(cfg, SimulationParams(servo=ServoParams()))
    cfgs = {m: configured(cfg, m) for m in ("beaksense", "paper")}
    out.append("## Detection delay on grasps\n")
    out.append(
        "Delay = detected index − index of the first sample at or after the first contact "
        "(0 = that sample; negative: an alarm before contact). Compliant servo, push 10°, "
        f"attitudes {', '.join(f'{a:g}°' for a in ATTITUDES_DEG)}, {grasp_seeds} `typical` "
        "seeds per grasp; median / max over attitudes and seeds.\n"
    )
    for rate in (1.0, 2.0):
        out.append(f"### Closing at {rate:g} rad/s\n")
        out.append("| x_c [m] | beaksense noise-free | beaksense typical | paper typical |")
        out.append("| --- | --- | --- | --- |")
        man = GraspManoeuvre(closing_rate_rad_s=rate, hold_s=0.4)
        for x_c in CONTACT_POINTS_M:
            cells = {"clean": [], "beaksense": [], "paper": []}
            for att in ATTITUDES_DEG:
                sim = simulate_grasp(
                    cfg, x_c, PUSH_RAD, attitude_rad=math.radians(att), manoeuvre=man, model=model
                )
                k0 = sim.first_contact_index
                ev = run_batch(cfgs["beaksense"], sim.recording).events
                cells["clean"].append(ev[0].impact_index - k0 if ev else math.inf)
                raw = sim.raw
                n = raw.t_s.size

                def rec_fn(m, raw=raw, n=n):
                    g1, g2, tm, tl = m.read(
                        cfg,
                        raw.gamma1_nm,
                        raw.gamma2_nm,
                        raw.theta_motor_rad,
                        np.full(n, raw.theta_l_rad),
                    )
                    return Recording.from_arrays(raw.t_s, g1, g2, tm, tl)

                for s in range(grasp_seeds):
                    rec = reading(cfg, rec_fn, 7000 + s)
                    for method in ("beaksense", "paper"):
                        ev = run_batch(cfgs[method], rec).events
                        cells[method].append(ev[0].impact_index - k0 if ev else math.inf)

            def fmt(v):
                a = np.asarray(v, dtype=float)
                return "missed" if np.any(np.isinf(a)) else f"{np.median(a):.0f} / {a.max():.0f}"

            out.append(
                f"| {x_c:g} | {fmt(cells['clean'])} | {fmt(cells['beaksense'])} "
                f"| {fmt(cells['paper'])} |"
            )
        out.append("")


def cost(cfg: SensorConfig, out: list[str]) -> None:
    det = ImpactDetector(DetectorSettings.from_config(configured(cfg, "beaksense")))
    rng = np.random.default_rng(0)
    nu = (rng.standard_normal((20000, 2)) * 1e-4).tolist()
    n = len(nu)
    per = min(timeit.repeat(lambda: [det.step(a, b) for a, b in nu], number=1, repeat=5)) / n
    out.append(
        f"`ImpactDetector.step` (innovations CUSUM), CPython {sys.version.split()[0]}: "
        f"{per * 1e6:.2f} µs per sample (best of 5 over {n} samples).\n"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("false-alarms.md"))
    ap.add_argument("--minutes", type=float, default=60.0, help="FE minutes of free motion")
    ap.add_argument("--seeds", type=int, default=3, help="noise seeds per free sequence")
    ap.add_argument("--grasp-seeds", type=int, default=5, help="noise seeds per grasp")
    args = ap.parse_args(argv)
    cfg = SensorConfig()
    out = [
        "# Impact detector: false alarms and delays\n",
        f"Generated by `python benchmarks/false_alarms.py --minutes {args.minutes:g} "
        f"--seeds {args.seeds} --grasp-seeds {args.grasp_seeds}` (the built-in prototype, "
        "the project's FE simulator). The independent check, on PyElastica's rod, is "
        "docs/results/validation.md.\n",
    ]
    free_study(cfg, args.minutes, args.seeds, out)
    grasp_study(cfg, args.grasp_seeds, out)
    cost(cfg, out)
    args.out.write_text("\n".join(out), encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
