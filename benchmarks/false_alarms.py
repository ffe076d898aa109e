"""False alarms and detection delays of the impact detector (``beaksense.estimation.detection``).

Simulates (FE, 120 elements) random free-motion sequences — beak moves up to 2 rad/s,
rests, attitude changes over ±30° — and reads each with several ``typical`` sensor-noise
seeds; counts false alarms of the adaptive and the fixed detector. Then grasps over the
grasp zone, attitudes and closing rates (detection delay in samples after the first
sample at or after first contact), re-arms after a release, a leftover offset, and the
per-sample cost. Writes ``benchmarks/false-alarms.md``. Not part of ``make test``
(minutes).

Usage: ``python benchmarks/false_alarms.py [--out benchmarks/false-alarms.md]
[--minutes 60] [--seeds 3] [--grasp-seeds 10]``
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
from beaksense.estimation.lowpass import lowpass_batch
from beaksense.estimation.pipeline import run_batch
from beaksense.model.free_motion import FreeMotionPredictor, free_motion_model
from beaksense.recording import Recording
from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.sequences import SequenceParams, simulate_free_sequence
from beaksense.sim.servo import Trajectory
from beaksense.sim.simulator import BeakModel, SimulationParams

CONTACT_POINTS_M = (0.09, 0.12, 0.15, 0.18, 0.21, 0.24, 0.27, 0.295)
ATTITUDES_DEG = (0.0, -30.0, 30.0)
PUSH_RAD = math.radians(10.0)
BIAS_NM = 1e-4
FREE_SEED0 = 1000  # the detector was tuned on other sequences (seeds 100–119)


def sensors(seed: int):
    """The ``typical`` sensor model with this seed."""
    return sensor_model_from_options(dict(NOISE_PRESETS["typical"], seed=seed))


def residue(cfg: SensorConfig, rec: Recording) -> np.ndarray:
    """Γ1 − Γ1^p of every sample, the recording taken as one free segment."""
    return run_batch(cfg, rec, threshold_nm=math.inf).residue_nm


def detect(settings: DetectorSettings, r: np.ndarray) -> int:
    return int(ImpactDetector(settings).first_impact(r))  # type: ignore[arg-type]


def margins(settings: DetectorSettings, r: np.ndarray) -> tuple[float, float, float]:
    """Largest statistic / threshold of the level, jump and average tests (< 1: no alarm)."""
    det = ImpactDetector(settings)
    j, tr = det.first_impact(r, trace=True)  # type: ignore[misc]
    e = j + 1
    with np.errstate(invalid="ignore"):
        level = np.nanmax(np.abs(r[:e]) / tr.threshold_nm[:e])
        jump = np.nanmax(np.abs(tr.jump_nm[:e]) / tr.jump_threshold_nm[:e])
        average = np.nanmax(np.abs(tr.average_nm[:e]) / tr.average_threshold_nm[:e])
    return float(level), float(jump), float(average)


# --- free motion ---------------------------------------------------------------------
def free_study(cfg, settings, fixed, minutes, seeds, out):
    model = BeakModel(cfg, SimulationParams())
    n_seq = max(1, round(minutes * 60 / 30.0))
    rows = {"adaptive": 0, "fixed": 0, "adaptive_bias": 0, "adaptive_clean": 0, "pipeline": 0}
    worst = {"level": 0.0, "jump": 0.0, "average": 0.0, "abs": 0.0}
    samples = 0
    t0 = time.perf_counter()
    for i in range(n_seq):
        params = SequenceParams(attitude_max_rate_rad_s=1.0 if i % 2 else 2.0)
        seq = simulate_free_sequence(cfg, FREE_SEED0 + i, params, model=model)
        r = residue(cfg, seq.recording(cfg))
        rows["adaptive_clean"] += detect(settings, r) < r.size
        for s in range(seeds):
            rec = seq.recording(cfg, sensors(10_000 * (i + 1) + s))
            r = residue(cfg, rec)
            samples += r.size
            rows["adaptive"] += detect(settings, r) < r.size
            rows["fixed"] += detect(fixed, r) < r.size
            rows["adaptive_bias"] += detect(settings, r + BIAS_NM) < r.size
            rows["pipeline"] += len(run_batch(cfg, rec).events) > 0  # end to end
            for name, value in zip(("level", "jump", "average"), margins(settings, r), strict=True):
                worst[name] = max(worst[name], value)
            worst["abs"] = max(worst["abs"], float(np.max(np.abs(r))))
        print(f"free sequence {i + 1}/{n_seq}", file=sys.stderr, flush=True)
    dt = cfg.estimator.sample_period_s
    out.append("## False alarms in free motion\n")
    out.append(
        f"{n_seq} random sequences of 30 s ({n_seq * 0.5:.0f} min of FE free motion, 120 "
        f"elements, seeds {FREE_SEED0}–{FREE_SEED0 + n_seq - 1}), each read with {seeds} "
        f"`typical` noise seeds: **{samples * dt / 3600:.2f} h** of noisy residue "
        f"({samples} samples), plus the noise-free reading. Beak: rests of 0.1–1.5 s and "
        "moves between random angles in 0–35°, peak rates 0.2–2 rad/s, half cruise "
        "(smoothstep speed-up over 3–15°), half minimum-jerk; attitude θl: rests of "
        "0.3–3 s and changes over ±30° at up to 2 rad/s (odd sequences 1 rad/s); every "
        "move's peak acceleration ≤ 20 rad/s² (the default grasp at 2 rad/s has 17). "
        "One free segment per sequence (the detector reset at its start, at rest). "
        f"FE + residues took {time.perf_counter() - t0:.0f} s.\n"
    )
    out.append("| detector | records with a false alarm |")
    out.append("| --- | --- |")
    total = n_seq * seeds
    out.append(f"| adaptive, typical noise | {rows['adaptive']} / {total} |")
    out.append(
        f"| adaptive, typical noise + {BIAS_NM * 1e3:.1f} mN·m offset | "
        f"{rows['adaptive_bias']} / {total} |"
    )
    out.append(f"| adaptive, noise-free | {rows['adaptive_clean']} / {n_seq} |")
    out.append(
        "| the whole pipeline (beaksense method: auto-zero, adaptive detector), typical "
        f"noise | {rows['pipeline']} / {total} |"
    )
    gamma = fixed.threshold_nm * 1e3
    out.append(f"| fixed γ = {gamma:g} mN·m, typical noise | {rows['fixed']} / {total} |")
    out.append("")
    out.append(
        f"Largest |r| in free motion: {worst['abs'] * 1e3:.1f} mN·m. Margins (largest "
        "statistic / threshold over all noisy free samples; an alarm needs > 1): level "
        f"{worst['level']:.2f}, jump {worst['jump']:.2f}, average {worst['average']:.2f}.\n"
    )
    return rows


# --- grasps --------------------------------------------------------------------------
def grasp_study(cfg, settings, fixed, grasp_seeds, out):
    model = BeakModel(cfg, SimulationParams())
    out.append("## Detection delay on grasps\n")
    out.append(
        "Delay = detected index − index of the first sample at or after the first "
        "contact (0 = that sample). Compliant servo, push 10°, x_c over the grasp zone, "
        f"attitudes {', '.join(f'{a:g}°' for a in ATTITUDES_DEG)}; noisy: "
        f"{grasp_seeds} `typical` seeds per grasp (one FE run, noise applied again). "
        "median / max over attitudes (and seeds); a negative value would be an alarm "
        "before contact.\n"
    )
    summary = {}
    for rate in (1.0, 0.5, 2.0):
        man = GraspManoeuvre(closing_rate_rad_s=rate)
        table = {}
        for xc in CONTACT_POINTS_M:
            cells = {k: [] for k in ("a0", "an", "f0", "fn", "ab")}
            for att in ATTITUDES_DEG:
                g = simulate_grasp(
                    cfg,
                    xc,
                    PUSH_RAD,
                    attitude_rad=math.radians(att),
                    manoeuvre=man,
                    model=model,
                    duration_s=1.6 / rate,
                )
                k = g.first_contact_index
                r = residue(cfg, g.recording)
                cells["a0"].append(detect(settings, r) - k)
                cells["f0"].append(detect(fixed, r) - k)
                raw = g.raw
                n = raw.t_s.size
                for s in range(grasp_seeds):
                    sig = sensors(500 + s).read(
                        cfg,
                        raw.gamma1_nm,
                        raw.gamma2_nm,
                        raw.theta_motor_rad,
                        np.full(n, raw.theta_l_rad),
                    )
                    rn = residue(cfg, Recording.from_arrays(raw.t_s, *sig))
                    cells["an"].append(detect(settings, rn) - k)
                    cells["fn"].append(detect(fixed, rn) - k)
                    cells["ab"].append(detect(settings, rn + BIAS_NM) - k)
            table[xc] = cells
        summary[rate] = table
        label = "target" if rate == 1.0 else "not a target"
        out.append(f"### Closing at {rate:g} rad/s ({label})\n")
        out.append(
            "| x_c [m] | adaptive noise-free | adaptive typical | adaptive typical + "
            "offset | fixed noise-free | fixed typical |"
        )
        out.append("| --- | --- | --- | --- | --- | --- |")
        for xc, c in table.items():
            out.append(
                f"| {xc:g} | {_mm(c['a0'])} | {_mm(c['an'])} | {_mm(c['ab'])} | "
                f"{_mm(c['f0'])} | {_mm(c['fn'])} |"
            )
        allc = {
            k: [v for c in table.values() for v in c[k]] for k in ("a0", "an", "ab", "f0", "fn")
        }
        out.append(
            f"| **all** | {_mm(allc['a0'])} | {_mm(allc['an'])} | {_mm(allc['ab'])} | "
            f"{_mm(allc['f0'])} | {_mm(allc['fn'])} |"
        )
        out.append("")
        print(f"grasps at {rate} rad/s done", file=sys.stderr, flush=True)
    return summary


def _mm(values) -> str:
    v = np.asarray(values)
    return f"{np.median(v):.0f} / {v.max()}" + (" (early!)" if v.min() < 0 else "")


# --- re-arm after a release ----------------------------------------------------------
def rearm_residue(cfg, rec, rearm_index):
    """The residue the pipeline computes from a re-arm at ``rearm_index`` on."""
    est = cfg.estimator
    theta_l = lowpass_batch(rec.theta_l, est.attitude_filter_rad_s, est.sample_period_s)
    theta_model = rec.theta_m + theta_l
    p = FreeMotionPredictor(free_motion_model(cfg), est.sample_period_s)
    p.reset(float(theta_model[rearm_index]))
    return rec.gamma1[rearm_index:] - p.predict_arrays(theta_model[rearm_index:])


def rearm_study(cfg, settings, fixed, seeds, out):
    model = BeakModel(cfg, SimulationParams())
    rearm = max(1, round(cfg.estimator.rearm_s / cfg.estimator.sample_period_s))
    counts = {"adaptive": 0, "fixed": 0}
    worst, total = 0.0, 0
    for rate in (1.0, 2.0):
        for xc in CONTACT_POINTS_M:
            close = Trajectory.cruise(
                math.radians(30), 0.0, 0.1, rate, math.radians(10), math.radians(10)
            )
            t_open = close.end_time_s + 1.0
            opening = Trajectory.cruise(0.0, math.radians(30), t_open, rate, math.radians(10))
            traj = Trajectory(math.radians(30), close.segments + opening.segments)
            g = simulate_grasp(
                cfg, xc, PUSH_RAD, model=model, trajectory=traj, duration_s=t_open + 2.0
            )
            raw = g.raw
            n = raw.t_s.size
            for s in range(seeds):
                sig = sensors(700 + s).read(
                    cfg,
                    raw.gamma1_nm,
                    raw.gamma2_nm,
                    raw.theta_motor_rad,
                    np.full(n, raw.theta_l_rad),
                )
                rec = Recording.from_arrays(raw.t_s, *sig)
                events = run_batch(cfg, rec).events
                if not events or events[0].release_index is None:
                    continue
                r = rearm_residue(cfg, rec, events[0].release_index + rearm)
                total += 1
                worst = max(worst, float(np.max(np.abs(r))))
                counts["adaptive"] += detect(settings, r) < r.size
                counts["fixed"] += detect(fixed, r) < r.size
    out.append("## Re-arm after a release\n")
    out.append(
        "Grasp (closing at 1 or 2 rad/s, push 10°), hold 1 s, open back to 30° at the same "
        "rate, 2 s more; the pipeline's release and re-arm (rearm_s after it, the "
        "free-motion model restarted at rest while the beam still moves and rings); the "
        f"residue from the re-arm on, {seeds} `typical` noise seeds per grasp, x_c over "
        f"the grasp zone: {total} re-arms, largest |r| after them {worst * 1e3:.1f} mN·m.\n"
    )
    out.append("| detector | re-arms followed by a false alarm |")
    out.append("| --- | --- |")
    out.append(f"| adaptive | {counts['adaptive']} / {total} |")
    out.append(f"| fixed | {counts['fixed']} / {total} |")
    out.append("")
    return counts


# --- cost ----------------------------------------------------------------------------
def cost_study(out):
    # gauge-like noise (0.2 mN·m) that never triggers, so both drivers run to the end
    xs = np.random.default_rng(0).normal(0.0, 2e-4, 200_000).tolist()
    det = ImpactDetector(DetectorSettings())
    step = det.step

    def run():
        for x in xs:
            step(x, True)

    per = min(timeit.repeat(run, number=1, repeat=5)) / len(xs)
    arr = np.asarray(xs)
    assert ImpactDetector(DetectorSettings()).first_impact(arr) == arr.size

    def run_array():
        ImpactDetector(DetectorSettings()).first_impact(arr)

    per_arr = min(timeit.repeat(run_array, number=1, repeat=5)) / arr.size
    out.append("## Cost\n")
    out.append(
        f"`ImpactDetector.step` (adaptive), CPython {sys.version.split()[0]}: "
        f"**{per * 1e6:.2f} µs/sample** (best of 5 × {len(xs)} samples, loop included); "
        f"array twin `first_impact` over the same samples: {per_arr * 1e9:.0f} ns/sample. "
        "The fixed method's step is a comparison (≈ 0.1 µs).\n"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("false-alarms.md"))
    ap.add_argument("--minutes", type=float, default=60.0, help="FE minutes of free motion")
    ap.add_argument("--seeds", type=int, default=3, help="noise seeds per free sequence")
    ap.add_argument("--grasp-seeds", type=int, default=10, help="noise seeds per grasp")
    args = ap.parse_args(argv)
    cfg = SensorConfig()
    settings = DetectorSettings.from_config(cfg)
    fixed = DetectorSettings.from_config(cfg, method="fixed")
    out = ["# Impact detector: false alarms and delays\n"]
    out.append(
        "Generated by `python benchmarks/false_alarms.py` "
        f"(`--minutes {args.minutes:g} --seeds {args.seeds} --grasp-seeds {args.grasp_seeds}`). "
        "Built-in prototype configuration; residue r = Γ1 − Γ1^p as the pipeline computes "
        "it (θ_model = θm + low-passed θl). Adaptive settings "
        "(`DetectorSettings.from_config`):\n"
    )
    out.append("| setting | value |")
    out.append("| --- | --- |")
    for name, value in settings.__dict__.items():
        shown = f"{value:.6g}" if isinstance(value, float) else str(value)
        out.append(f"| {name} | {shown} |")
    out.append(
        f"| (window, delays in samples) | W = {settings.window_samples}, "
        f"D = {settings.delay_samples}, D_m = {settings.average_delay_samples} |"
    )
    out.append("")
    grasp_study(cfg, settings, fixed, args.grasp_seeds, out)
    rearm_study(cfg, settings, fixed, max(1, args.grasp_seeds // 2), out)
    free_study(cfg, settings, fixed, args.minutes, args.seeds, out)
    cost_study(out)
    args.out.write_text("\n".join(out) + "\n", encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
