"""One wild sample in a simulated grasp: is it flagged, and does it change anything?

The FE simulator's grasp (``beaksense.sim.scenarios.simulate_grasp``, x_c = 240 mm, push
3°, its default sensors) with white noise of σ = 2e-4 N·m added to each gauge (fixed
seed) is the clean record. One sample of it is then made wild: gauge 1, gauge 2 or both
offset by a ∈ ±{0.005 … 0.7} N·m (log-spaced), or the motor angle θm by a ∈ ±{0.05 … 1}
rad, at six phases: free motion before the contact (40 samples before the clean run's
impact), the contact's first estimating sample, the impact transient (3 and 8 samples
after the impact; for the paper method still settling), the held contact (three quarters
into the clean run's estimating samples) and the end of the hold (8 samples before the
clean run's settled estimate, which the paper method's low-pass still carries). Each
record runs through both estimator methods (``beaksense``, ``paper``) and both paths
(``run_batch``, the batch API behind ``beaksense estimate``; ``run_streaming``, the
per-sample path of live sessions).

Counted against the clean run of the same method and path: the events (must be the same
number), phantom events (an impact more than 3 samples from every clean one), whether the
wild sample was flagged (``non_finite_input``), and the shift of the settled contact point
and force. A run is a **gap** when the events differ, a phantom appears, the settled
estimate's validity or reason changes, or it moves by more than the estimator's σ (the
larger of the event's own 1σ and the spread of the settled estimates over five noise
seeds of the clean record). An unflagged wild sample that changes nothing beyond σ is
not a gap: it is within what the beam (its modes, the impact threshold) can do in a sample.

Writes benchmarks/wild-samples.md. Usage: ``python benchmarks/wild_samples.py [--quick]``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

import beaksense.estimation.pipeline as pl
from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.recording import Recording

OUT = Path(__file__).resolve().parent / "wild-samples.md"
NOISE_NM = 2e-4
CHANNELS = ("gauge 1", "gauge 2", "both gauges", "motor angle")
PHASES = (
    "free motion",
    "first estimate",
    "impact transient",
    "late transient",
    "held contact",
    "end of hold",
)
METHODS = ("beaksense", "paper")
PATHS = ("batch", "streaming")
PHANTOM_SAMPLES = 3
#: Offsets of one gauge between the noise and the held contact's jump level [N·m]
BELOW_LEVEL_NM = (-0.004, -0.003, -0.002, 0.002, 0.003, 0.004)


def with_method(cfg: SensorConfig, method: str) -> SensorConfig:
    return dataclasses.replace(cfg, estimator=dataclasses.replace(cfg.estimator, method=method))


def noisy(r: Recording, seed: int) -> Recording:
    """The record with white noise of σ = NOISE_NM on each gauge."""
    rng = np.random.default_rng(seed)
    return dataclasses.replace(
        r,
        gamma1=r.gamma1 + rng.normal(0.0, NOISE_NM, r.t.size),
        gamma2=r.gamma2 + rng.normal(0.0, NOISE_NM, r.t.size),
    )


def amplitudes(channel: str, n: int) -> list[float]:
    lo, hi = (0.05, 1.0) if channel == "motor angle" else (0.005, 0.7)
    mags = np.geomspace(lo, hi, n)
    return [float(s * m) for m in mags for s in (1.0, -1.0)]


def inject(r: Recording, channel: str, i: int, a: float) -> Recording:
    cols = {
        "gauge 1": ("gamma1",),
        "gauge 2": ("gamma2",),
        "both gauges": ("gamma1", "gamma2"),
        "motor angle": ("theta_m",),
    }[channel]
    out = {}
    for c in cols:
        x = getattr(r, c).copy()
        x[i] += a
        out[c] = x
    return dataclasses.replace(r, **out)


def run(cfg: SensorConfig, r: Recording, path: str) -> pl.PipelineResult:
    return pl.run_batch(cfg, r) if path == "batch" else pl.run_streaming(cfg, r)


def settled(res: pl.PipelineResult) -> tuple[float, float, bool, str]:
    e = res.events[0]
    x = math.nan if e.contact_point_m is None else e.contact_point_m
    f = math.nan if e.force_n is None else e.force_n
    return x, f, e.valid, e.reason


def sample_index(clean: pl.PipelineResult, phase: str) -> int:
    impact = clean.events[0].impact_index
    if phase == "free motion":
        return impact - 40
    if phase == "first estimate":
        return int(np.flatnonzero(clean.phase == pl.Phase.ESTIMATING)[0])
    if phase == "impact transient":
        return impact + 3
    if phase == "late transient":
        return impact + 8
    if phase == "end of hold":
        return int(clean.events[0].estimate_index) - 8
    est = np.flatnonzero(clean.phase == pl.Phase.ESTIMATING)
    return int(est[(3 * est.size) // 4])


def rule_levels(cfg: SensorConfig, r: Recording, i: int) -> tuple[float, float]:
    """The smallest one-sample offset of gauge 1 and of gauge 2 alone [N·m] that the rule
    in force at sample ``i`` holds (from the state after sample i − 1 of the clean run):
    in a contact 11σ of C + floor along that gauge, or the onset's bound
    2‖M_ref‖ + 3√2 EI |Δθ| / x_low + 11 √floor if lower (``ContactPlausibility.jump``; at
    the first estimating sample C is the reference's |M|², |Δθ| the beam's rotation
    into sample i); in
    free motion the beaksense detector's h + κ in the innovations' covariance, the paper
    method's γ on gauge 1's residue (it never looks at gauge 2 in free motion)."""
    p = pl.StreamingPipeline(cfg)
    pl.step_samples(p, r.t[:i], [c[:i] for c in (r.gamma1, r.gamma2, r.theta_m, r.theta_l)])
    if p.phase == pl.Phase.ESTIMATING and p.contact_check.started:
        c = p.contact_check
        h2, b = c._h2, math.sqrt(c._bound2)
        return min(math.sqrt(h2 / c._w11), b), min(math.sqrt(h2 / c._w22), b)
    if p.phase == pl.Phase.SETTLING:
        ref = p._contact_ref  # beaksense: the impact sample's moments
        if cfg.estimator.method == "paper":
            if i < p._phase_until:  # no per-sample rule while settling
                return math.inf, math.inf
            g1, g2, tm, tl = p._last_raw
            ref = p._contact_moments(g1, g2, tm + tl)
        if ref is None:
            return math.inf, math.inf
        # the first estimating sample against the reference: C = |M|² + floor
        floor = p._contact_floor()
        s2 = ref[0] ** 2 + ref[1] ** 2
        h2 = p.contact_check._h2
        bound = (
            2.0 * math.sqrt(s2)
            + p._closing_step_nm(float(r.theta_m[i] + r.theta_l[i]))
            + math.sqrt(h2 * floor)
        )
        level = min(math.sqrt(h2 * (s2 + floor)), bound)
        return level, level
    if cfg.estimator.method == "paper":
        return p.threshold_nm, math.inf
    d = p.detector
    level = d._h + d._kappa
    w11, _, w22 = d._wm
    return level / math.sqrt(w11), level / math.sqrt(w22)


def main() -> None:
    quick = "--quick" in sys.argv
    from beaksense.sim.scenarios import simulate_grasp

    base = SensorConfig()
    sim = simulate_grasp(base, 0.24, math.radians(3.0)).recording
    rec = noisy(sim, 0)
    n_amp = 4 if quick else 8
    rows: list[dict] = []
    levels: dict[tuple[str, str], tuple[float, float]] = {}
    below: list[tuple[str, str, str, float, float]] = []
    for method in METHODS:
        cfg = with_method(base, method)
        for path in PATHS:
            clean = run(cfg, rec, path)
            assert len(clean.events) == 1 and clean.events[0].valid, clean.events
            x0, f0, _, _ = settled(clean)
            spread = np.array([settled(run(cfg, noisy(sim, s), path))[:2] for s in range(1, 6)])
            e0 = clean.events[0]
            sx = max(e0.contact_point_std_m or 0.0, float(np.std(spread[:, 0], ddof=1)))
            sf = max(e0.force_std_n or 0.0, float(np.std(spread[:, 1], ddof=1)))
            impacts0 = [e.impact_index for e in clean.events]
            for phase in PHASES:
                i = sample_index(clean, phase)
                if path == "streaming":
                    levels[(method, phase)] = rule_levels(cfg, rec, i)
                for channel in CHANNELS:
                    for a in amplitudes(channel, n_amp):
                        res = run(cfg, inject(rec, channel, i, a), path)
                        phantom = sum(
                            min(abs(e.impact_index - k) for k in impacts0) > PHANTOM_SAMPLES
                            for e in res.events
                        )
                        same_n = len(res.events) == len(clean.events)
                        dx = df = math.nan
                        changed = True
                        if same_n:
                            x, f, valid, reason = settled(res)
                            dx, df = abs(x - x0), abs(f - f0)
                            changed = not valid or reason != e0.reason or dx > sx or df > sf
                        flagged = bool(res.reason[i] == Reason.NON_FINITE_INPUT)
                        gap = (not same_n) or phantom > 0 or changed
                        rows.append(
                            dict(
                                method=method,
                                path=path,
                                phase=phase,
                                channel=channel,
                                a=a,
                                events=len(res.events),
                                phantom=phantom,
                                flagged=flagged,
                                dx=dx,
                                df=df,
                                sx=sx,
                                sf=sf,
                                gap=gap,
                            )
                        )
            if path == "batch":  # under the rule's level: what it lets through
                for phase in ("held contact", "end of hold"):
                    i = sample_index(clean, phase)
                    for channel in ("gauge 1", "gauge 2"):
                        for a in BELOW_LEVEL_NM:
                            res = run(cfg, inject(rec, channel, i, a), path)
                            if res.reason[i] == Reason.NON_FINITE_INPUT:
                                continue
                            x, f, _, _ = settled(res)
                            below.append((method, phase, channel, a, abs(x - x0) / sx))
            print(method, path, "σx", sx, "σF", sf, flush=True)
    write(rows, levels, quick, below)


def _fmt_amps(values: list[float], unit: str) -> str:
    return ", ".join(f"{v:+.3g}" for v in sorted(values)) + f" {unit}" if values else "–"


def write(
    rows: list[dict],
    levels: dict[tuple[str, str], tuple[float, float]],
    quick: bool,
    below: list[tuple[str, str, str, float, float]],
) -> None:
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["method"], r["path"], r["phase"], r["channel"])].append(r)
    sig = {(r["method"], r["path"]): (r["sx"], r["sf"]) for r in rows}
    lines = [
        "# One wild sample in a simulated grasp",
        "",
        "`python benchmarks/wild_samples.py` (the module docstring has the set-up). The FE "
        "grasp at 240 mm with σ = 2e-4 N·m of gauge noise; one sample off by a: gauges "
        "±0.005…0.7 N·m, motor angle ±0.05…1 rad (8 log-spaced magnitudes, both signs), "
        "at six phases, both methods, both paths. A gap: the events differ from the "
        "clean run's, a phantom event, or the settled estimate changes (validity, reason) "
        "or moves by more than the estimator's σ.",
        "",
        "Estimator σ (the larger of the event's 1σ and the spread over 5 noise seeds): "
        + "; ".join(
            f"{m} {p}: σx = {sx * 1e3:.3g} mm, σF = {sf * 1e3:.3g} mN"
            for (m, p), (sx, sf) in sig.items()
        )
        + ".",
        "",
        "| method | path | phase | wild | runs | flagged | events ≠ clean | phantom "
        "| max shift x [mm] | max shift F [mN] | gaps | gap amplitudes | unflagged amplitudes |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    total = gaps = 0
    for (m, p, ph, ch), rs in groups.items():
        unit = "rad" if ch == "motor angle" else "N·m"
        n_gap = sum(r["gap"] for r in rs)
        total += len(rs)
        gaps += n_gap
        dxs = [r["dx"] for r in rs if r["dx"] == r["dx"]]
        dfs = [r["df"] for r in rs if r["df"] == r["df"]]
        lines.append(
            f"| {m} | {p} | {ph} | {ch} | {len(rs)} | {sum(r['flagged'] for r in rs)} "
            f"| {sum(r['events'] != 1 for r in rs)} | {sum(r['phantom'] for r in rs)} "
            f"| {max(dxs, default=math.nan) * 1e3:.3g} | {max(dfs, default=math.nan) * 1e3:.3g} "
            f"| {n_gap} | {_fmt_amps([r['a'] for r in rs if r['gap']], unit)} "
            f"| {_fmt_amps([r['a'] for r in rs if not r['flagged']], unit)} |"
        )
    lines += ["", f"**{gaps} gap(s) in {total} runs.**", ""]
    lines += [
        "The rule's own level at each injected sample (`rule_levels`): the smallest offset "
        "of one gauge alone that it holds, from the state of the clean run before the "
        "sample. Below it a wild sample is, to the rule, a change the beam can make in a "
        "sample (its modes in C, the closing in a contact's first samples, the impact "
        "threshold in free motion), and it is not held; "
        "the gauge noise is σ_M = 2e-4 N·m. The paper method has no per-sample rule while "
        "settling (∞), and never looks at gauge 2 in free motion.",
        "",
        "| method | phase | gauge 1 [N·m] | gauge 2 [N·m] | gauge 1 [σ_M] |",
        "|---|---|---|---|---|",
        *(
            f"| {m} | {ph} | {a:.3g} | {b:.3g} | {a / NOISE_NM:.3g} |"
            for (m, ph), (a, b) in levels.items()
        ),
        "",
        "Under the level nothing is held, and such a sample enters the fit as a genuine "
        "one would: one gauge off by "
        + ", ".join(f"{a * 1e3:+.0f}" for a in BELOW_LEVEL_NM)
        + " mN·m (10–20 σ_M) in the batch path, the largest shift of the settled point "
        "among the samples not held, in the estimator's σx:",
        "",
        "| method | phase | gauge | not held | max shift [σx] |",
        "|---|---|---|---|---|",
    ]
    worst: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    for m, ph, ch, _, shift in below:
        worst[(m, ph, ch)].append(shift)
    for (m, ph, ch), shifts in worst.items():
        lines.append(
            f"| {m} | {ph} | {ch} | {len(shifts)} of {len(BELOW_LEVEL_NM)} | {max(shifts):.2f} |"
        )
    lines.append("")
    text = "\n".join(lines)
    if not quick:
        OUT.write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
