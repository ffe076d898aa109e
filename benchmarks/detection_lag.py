"""Why detections are late: the gauges' own lag behind the contact force, on a validation set.

The validation's *detectable* time (``beaksense.report.validation``) is reached when the
contact force's moment about the hub, averaged over 10 ms, reaches 5σ of the gauge noise.
The gauges do not carry that moment at once: at first touch the beam's inertia (and a
compliant servo's, which lets the hub turn) takes up the force, and a penalty contact on a
rigid object bounces before it holds. This script measures, for each grasp of a set, the
time at which the *gauges* carry the contact: the noise-free first gauge less the
open-loop free-motion model (:class:`beaksense.estimation.observer.FreeMotionObserver`
without correction; its mean residue over the 0.1 s before first contact removed),
averaged over the same 10 ms, reaches the same 5σ. That is the earliest any detector
driven by the gauges could know of the contact at that level.

It also prints the observer's signature of a step added to the gauges: the per-sample SNR
of the innovations it causes, from the first sample (where the angle noise, through the
model, masks it) to the steady state (where it equals the gauges' own SNR); and, for the
late grasps, the SNR a matched filter would have at detectable + 40 ms if it knew the
contact's onset and its whole signature (the most any test on the innovations can have).

The detection delays (noisy worst over seeds, and noise-free) are read from the committed
validation output (``docs/results/validation.json``, ``docs/results/fresh/validation.json``).

A second part checks the settled error of the grasps on a pitching body: the tracker's
moments M1 = Γ1 + ρg cos θc L²/2 (and M2) remove the weight but not the d'Alembert load of
the beam turning with the hub, −A(x) θ̈ (A(x) the rigid beam's inertia beyond x,
:class:`beaksense.model.free_motion.FreeMotionModel`). Each such grasp is read noise-free
as it is and with A(x) θ̈ (and B(x) p θ̈l for a pitch axis p behind the joint) added back
to the gauges from first contact on, θ̈ the true absolute hub acceleration (the
simulator's hub angle plus θl, differentiated twice): an ideal correction, which shows what
the missing load costs (the estimator is run with ``body_load = "off"`` there; its own
correction, from the body-motion observer, is measured in docs/validation.md). Then, on one
tuning record, the same correction from the measured
angles (θm + θl, noisy IMU), θ̈ from a critically damped filter of bandwidth ω_f. Writes
``benchmarks/detection-lag.md``; runs in about two minutes.

Usage: ``python benchmarks/detection_lag.py [--out benchmarks/detection-lag.md]``
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy import signal

from beaksense.estimation.observer import FreeMotionObserver, observer_design
from beaksense.estimation.pipeline import run_batch
from beaksense.model.free_motion import FreeMotionModel
from beaksense.recording import Recording
from beaksense.report.validation import (
    DETECTABLE_SIGMAS,
    DETECTABLE_WINDOW_S,
    detectable_time_s,
    gauge_noise_nm,
    load_set,
    measure_grasp,
    method_config,
)

ROOT = Path(__file__).resolve().parents[1]
SETS = (
    ("validation/cosserat", "docs/results/validation.json"),
    ("validation/cosserat-fresh", "docs/results/fresh/validation.json"),
)
#: Records whose worst noisy delay exceeds this are listed [s] (the median target).
LIST_ABOVE_S = 0.025
#: The delay target [s]: the matched filter's SNR is given at detectable + this.
TARGET_S = 0.040
#: The tuning record on which the measured-angle correction is tried.
PITCH_PROBE = "carbon-tube-g01"
#: Bandwidths of the θ̈ filter tried there [rad/s].
PITCH_FILTERS_RAD_S = (100.0, 200.0, 400.0)


def inertial_moments(cfg, theta_rad, after, T: float, pivot_m: float = 0.0, theta_l_rad=None):
    """(A(0) θ̈ + B(0) p θ̈l, A(x2) θ̈ + B(x2) p θ̈l) [N·m] from ``after`` on: the rigid
    beam's d'Alembert load of the hub's rotation θ̈ (``theta_rad`` differentiated twice)
    and, for a body pitching about an axis ``pivot_m`` behind the joint, of the hub's
    transverse acceleration p θ̈l (the free-motion model's pivot term)."""
    m1 = FreeMotionModel.from_config(cfg)
    m2 = FreeMotionModel.from_config(cfg, cfg.gauges.x2_m)
    acc = np.gradient(np.gradient(theta_rad, T), T)
    c1 = m1.rigid_inertia_kg_m2 * acc
    c2 = m2.rigid_inertia_kg_m2 * acc
    if pivot_m > 0.0 and theta_l_rad is not None:
        lin = pivot_m * np.gradient(np.gradient(theta_l_rad, T), T)
        c1 = c1 + m1.gravity_arm_kg * lin
        c2 = c2 + m2.gravity_arm_kg * lin
    return np.where(after, c1, 0.0), np.where(after, c2, 0.0)


def filtered_acceleration(theta_rad, T: float, omega_rad_s: float):
    """θ̈ [rad/s²] through ω²s²/(s + ω)² (bilinear), from θ − θ[0]."""
    w = omega_rad_s
    b, a, _ = signal.cont2discrete(([w * w, 0.0, 0.0], [1.0, 2.0 * w, w * w]), T, "bilinear")
    return signal.lfilter(np.ravel(b), a, theta_rad - theta_rad[0])


def settled(record, cfg, rec, noise: str, seed: int, extra=None):
    """The beaksense method's GraspOutcome on ``rec`` (gauges plus ``extra`` moments)."""
    if extra is not None:
        rec = Recording.from_arrays(
            rec.t, rec.gamma1 + extra[0], rec.gamma2 + extra[1], rec.theta_m, rec.theta_l
        )
    return measure_grasp(record, "beaksense", noise, seed, run_batch(cfg, rec))


def pitch_lines(sets) -> list[str]:
    """The pitching-body part (module docstring)."""
    lines = [
        "## Settled error on a pitching body: the hub's inertial load",
        "",
        "Noise-free; *ideal*: the rigid beam's d'Alembert load A(x) θ̈ added back to the "
        "gauges from first contact on, θ̈ the true absolute hub acceleration, and for a "
        "pitch axis p behind the joint B(x) p θ̈l, the hub's transverse acceleration (an "
        "estimator would need both from the measured angles).",
        "",
        "| record | split | pitch [°] / [Hz] | object | settled \\|x\\| as is / ideal [mm] | "
        "settled \\|F\\| as is / ideal [%] |",
        "|---|---|---|---|---|---|",
    ]
    probe = None
    for vset in sets:
        for r in vset.records:
            if r.kind != "grasp" or not r.spec.get("pitch_deg", 0.0) > 0.0:
                continue
            # the estimator without its own body load (body_load = "off"): what the missing
            # load costs, and what the true one added back gives
            cfg = method_config(r.cfg, "beaksense", body_load="off")
            a = r.arrays
            T = cfg.estimator.sample_period_s
            after = a["t"] >= float(r.truth["first_contact_s"])
            rec = r.recording("off", 0)
            base = settled(r, cfg, rec, "off", 0)
            ideal = settled(
                r,
                cfg,
                rec,
                "off",
                0,
                inertial_moments(
                    cfg,
                    a["theta_hub"] + a["theta_l"],
                    after,
                    T,
                    float(r.cfg.estimator.body_pivot_m),
                    a["theta_l"],
                ),
            )
            lines.append(
                f"| {r.name} | {r.split} | {r.spec['pitch_deg']:.1f} / {r.spec['pitch_hz']:.1f} | "
                f"{r.spec['object_frame']} | {1e3 * abs(base.settled_point_error_m):.2f} / "
                f"{1e3 * abs(ideal.settled_point_error_m):.2f} | "
                f"{100 * abs(base.settled_force_relative_error):.2f} / "
                f"{100 * abs(ideal.settled_force_relative_error):.2f} |"
            )
            if r.name == PITCH_PROBE:
                probe = (r, cfg, after, T)
    if probe is None:
        return lines
    r, cfg, after, T = probe
    a1 = FreeMotionModel.from_config(cfg).rigid_inertia_kg_m2
    a2 = FreeMotionModel.from_config(cfg, cfg.gauges.x2_m).rigid_inertia_kg_m2
    lines += [
        "",
        f"{PITCH_PROBE}, the correction from the measured angles θm + θl, θ̈ through "
        "ω_f² s²/(s + ω_f)²: settled error and its 1σ (noise-free; `typical` seeds 0, 1).",
        "",
        "| ω_f [rad/s] | noise-free \\|x\\| [mm] | typical \\|x\\| (1σ) [mm] | "
        "typical \\|F\\| [%] |",
        "|---|---|---|---|",
    ]
    for w in (0.0, *PITCH_FILTERS_RAD_S):
        cells = []
        for noise, seed in (("off", 0), ("typical", 0), ("typical", 1)):
            rec = r.recording(noise, seed)
            extra = None
            if w > 0.0:
                acc = filtered_acceleration(rec.theta_m + rec.theta_l, T, w)
                extra = (np.where(after, a1 * acc, 0.0), np.where(after, a2 * acc, 0.0))
            cells.append(settled(r, cfg, rec, noise, seed, extra))
        off, *noisy = cells
        lines.append(
            f"| {'none' if w == 0.0 else f'{w:.0f}'} | "
            f"{1e3 * abs(off.settled_point_error_m):.2f} | "
            + ", ".join(
                f"{1e3 * abs(o.settled_point_error_m):.2f} ({1e3 * o.point_std_m:.2f})"
                for o in noisy
            )
            + " | "
            + ", ".join(f"{100 * abs(o.settled_force_relative_error):.2f}" for o in noisy)
            + " |"
        )
    return lines


def gauge_detectable_s(record, cfg) -> float:
    """The first time the noise-free first gauge's contact signal (gauge − open-loop
    free-motion model), averaged over the detectability window, reaches the detectability
    level (nan if never)."""
    a = record.arrays
    t = a["t"]
    T = cfg.estimator.sample_period_s
    obs = FreeMotionObserver(cfg)
    theta_t = a["theta_m"] + a["theta_l"]
    obs.reset(theta_t[0], a["theta_l"][0])
    res = np.empty(t.size)
    for k in range(t.size):
        res[k] = obs.step(
            theta_t[k], a["gamma1"][k], a["gamma2"][k], True, a["theta_l"][k], correct=False
        )[0]
    first = float(record.truth["first_contact_s"])
    before = (t < first) & (t >= first - 0.1)
    res = res - (res[before].mean() if before.any() else 0.0)
    res[t < first] = 0.0
    return detectable_time_s(t, res, gauge_noise_nm("typical"), T)


def matched_snr(record, cfg, at_s: float) -> float:
    """√(Σ νᵀS⁻¹ν) of the noise-free observer's innovations ν from first contact to
    ``at_s``: the SNR of a matched filter that knew the contact's onset and its whole
    signature, the most any test on the innovations (white, covariance S) can have."""
    a = record.arrays
    t = a["t"]
    obs = FreeMotionObserver(cfg)
    theta_t = a["theta_m"] + a["theta_l"]
    obs.reset(theta_t[0], a["theta_l"][0])
    s_inv = np.linalg.inv(np.array(obs.design.innovation_covariance))
    first = float(record.truth["first_contact_s"])
    total = 0.0
    for k in range(t.size):
        if t[k] > at_s + 1e-9:
            break
        nu = np.array(obs.step(theta_t[k], a["gamma1"][k], a["gamma2"][k], True, a["theta_l"][k]))
        if t[k] >= first - 1e-9:
            total += float(nu @ s_inv @ nu)
    return math.sqrt(total)


def step_signature(cfg, lags: int) -> list[float]:
    """Per-sample SNR [σ] of the innovations after a 1 mN·m step at gauge 1 (and the
    matching one at gauge 2 for a contact at the middle of the grasp zone), lag 0 … lags."""
    d = observer_design(cfg)
    phi, c, k = np.array(d.phi), np.array(d.c), np.array(d.k)
    s_inv = np.linalg.inv(np.array(d.innovation_covariance))
    x2 = cfg.gauges.x2_m
    xc = 0.5 * (x2 + cfg.length_m)
    y0 = np.array([1.0, (xc - x2) / xc]) * 1e-3
    closed = phi - k @ c
    acc = np.zeros(phi.shape[0])
    out = []
    for _ in range(lags + 1):
        g = y0 - c @ acc
        out.append(math.sqrt(float(g @ s_inv @ g)))
        acc = closed @ acc + k @ y0
    m = np.array(d.dc_gain) @ y0
    out.append(math.sqrt(float(m @ s_inv @ m)))
    return out


def delays(path: Path) -> dict[str, tuple[float, float]]:
    """(worst noisy delay, noise-free delay) [s] per record, the beaksense method."""
    data = json.loads(path.read_text(encoding="utf-8"))
    noisy: dict[str, float] = {}
    off: dict[str, float] = {}
    for o in data["grasps"]:
        if o["method"] != "beaksense" or not o["must_detect"] or o["missed"]:
            continue
        d = o["delay_s"]
        if o["noise"] == "off":
            off[o["record"]] = d
        else:
            noisy[o["record"]] = max(d, noisy.get(o["record"], -math.inf))
    return {r: (noisy[r], off.get(r, math.nan)) for r in noisy}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "detection-lag.md"))
    args = ap.parse_args()
    lines = [
        "# Detection delay: the gauges' lag behind the contact force",
        "",
        "Generated by `python benchmarks/detection_lag.py` (noise-free records of the "
        "validation sets; the delays are those of the committed validation output). "
        f"*detectable*: the contact force's moment about the hub, averaged over "
        f"{1e3 * DETECTABLE_WINDOW_S:g} ms, reaches {DETECTABLE_SIGMAS:g}σ of the gauge "
        "noise (the validation's reference); *gauges*: the noise-free first gauge less the "
        "open-loop free-motion model, averaged alike, reaches the same level — the earliest a "
        "detector driven by the gauges can see the contact at that level; *lag* = gauges − "
        "detectable; *detector* = delay − lag, the detector's own share.",
        "",
    ]
    signatures: dict[str, list[float]] = {}
    rows = []
    sets = []
    for set_dir, result in SETS:
        vset = load_set(ROOT / set_dir)
        sets.append(vset)
        known = delays(ROOT / result)
        for r in vset.records:
            if r.kind != "grasp" or r.name not in known:
                continue
            cfg = method_config(r.cfg, "beaksense")
            key = f"{r.family}, {r.spec.get('servo', 'compliant')} servo"
            if key not in signatures:
                signatures[key] = step_signature(cfg, 20)
            t = r.arrays["t"]
            det = detectable_time_s(
                t,
                r.arrays["contact_moment"],
                gauge_noise_nm("typical"),
                cfg.estimator.sample_period_s,
            )
            lag = gauge_detectable_s(r, cfg) - det
            noisy, off = known[r.name]
            snr = matched_snr(r, cfg, det + TARGET_S) if noisy > LIST_ABOVE_S else math.nan
            rows.append((r, lag, noisy, off, snr))
    lines += [
        "## The observer's signature of a step",
        "",
        "Per-sample SNR of the innovations after a 1 mN·m step added to gauge 1 (5σ of the "
        "gauge noise; gauge 2 as for a contact at the middle of the grasp zone), at lags 0, 1, "
        "2, 5, 10 and 20 samples and in steady state (which equals the gauges' own SNR):",
        "",
        "| sensor | lag 0 | 1 | 2 | 5 | 10 | 20 | steady |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, s in signatures.items():
        lines.append(
            f"| {key} | "
            + " | ".join(f"{s[i]:.2f}" for i in (0, 1, 2, 5, 10, 20))
            + f" | {s[-1]:.2f} |"
        )
    lines += [
        "",
        f"## Grasps with a worst noisy delay above {1e3 * LIST_ABOVE_S:g} ms",
        "",
        "| record | split | closing [rad/s] | object [N/m] | servo | x_c [mm] | delay noisy max / "
        "noise-free [ms] | lag [ms] | detector noisy / noise-free [ms] | matched SNR at "
        f"+{1e3 * TARGET_S:g} ms [σ] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r, lag, noisy, off, snr in rows:
        if not noisy > LIST_ABOVE_S:
            continue
        s = r.spec
        lines.append(
            f"| {r.name} | {r.split} | {s['speed_rad_s']:.2f} | "
            f"{s['object_stiffness_n_per_m']:.0f} | {s['servo']} | "
            f"{1e3 * s['contact_point_m']:.0f} | {1e3 * noisy:.0f} / {1e3 * off:.0f} | "
            f"{1e3 * lag:.0f} | {1e3 * (noisy - lag):.0f} / {1e3 * (off - lag):.0f} | {snr:.1f} |"
        )
    lines += [
        "",
        "## Per split",
        "",
        "| split | grasps | lag median / max [ms] | detector (noisy) median / max [ms] |",
        "|---|---|---|---|",
    ]
    for split in ("tuning", "held-out", "fresh"):
        sel = [(lag, noisy) for r, lag, noisy, _, _ in rows if r.split == split]
        if not sel:
            continue
        lag = np.array([x[0] for x in sel])
        own = np.array([x[1] - x[0] for x in sel])
        lines.append(
            f"| {split} | {len(sel)} | {1e3 * np.median(lag):.0f} / {1e3 * lag.max():.0f} | "
            f"{1e3 * np.median(own):.0f} / {1e3 * own.max():.0f} |"
        )
    lines += ["", *pitch_lines(sets)]
    Path(args.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
