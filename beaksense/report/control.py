"""Force-control study: the closed-loop targets over contact points, setpoints and seeds.

Each run is :func:`beaksense.sim.closed_loop.simulate_force_control` on the FE beak with the
``typical`` sensor noise; every metric is computed on the simulator's ground-truth contact
force, never on the estimate:

* **steady-state error**: mean true force over the last 0.2 s of the hold, relative to the
  setpoint, |F̄/F_ref − 1|;
* **settling time**: from the first contact (ground truth) to the end of the last
  5 ms sample outside F_ref ± 5 %;
* **overshoot**: largest true force (at the 5 ms samples) after the impact, relative to the
  setpoint, max F / F_ref − 1; the *impact spike* is the same on the internal steps of
  the integrator (sub-sample peaks), reported on its own;
* **force limit**: the largest true force on the internal steps against ``force_limit_n``;
* **setpoint steps**: the hold at F_lo steps up to F_hi and back down; settling and
  overshoot are measured after each step relative to the new setpoint (overshoot of a
  step down is the undershoot below it);
* **moving object**: during the hold the object moves along the beak by +5 mm and −5 mm
  (one sine period of 1 s); reported are the largest deviation from the setpoint during
  the motion and the steady-state error after it.

Large deflection: with ``[estimator] statics = "auto"`` the estimator stays valid up to a
linear tip deflection of 56 % of L (:func:`beaksense.control.schedule.
validity_limit_fraction`), so the controller's cap is there, not at the paper's 10 %. The
grasps whose setpoint deflects the tip by more than 10 % of L (where the linear FE beam's
small-deflection hypothesis fails) run on the geometrically exact beam
(:class:`beaksense.sim.closed_loop.SteppedExactBeak`, frictionless sliding contact). Pairs
(x_c, F_ref) beyond the estimator's validity, or where the object slides off the tip, are
listed apart with the reason and the largest force the controller regulates there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from beaksense.config import SensorConfig
from beaksense.control.grasp import (
    DEFLECTION_SETPOINT_FRACTION,
    MOMENT_RANGE_FRACTION,
    MOTOR_RANGE_FRACTION,
    SETPOINT_FRACTION,
    ControlSettings,
    GraspController,
    approach_rate_rad_s,
)
from beaksense.control.schedule import (
    DEFLECTION_LIMIT_FRACTION,
    deflection_limited_force_n,
    motor_limited_force_n,
    validity_limit_fraction,
)
from beaksense.errors import SimulationError
from beaksense.report.progress import ProgressBar
from beaksense.sim.closed_loop import (
    DEFAULT_CONTACT_ANGLE_RAD,
    ClosedLoopResult,
    configured_for_servo,
    object_motion,
    simulate_force_control,
)
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams

#: Targets: steady-state error, settling time [s], overshoot (fractions of F_ref).
TARGET_STEADY_ERROR = 0.05
TARGET_SETTLING_S = 0.30
TARGET_OVERSHOOT = 0.10
BAND = 0.05
STEADY_WINDOW_S = 0.2
#: The figure's setpoint (under the deflection cap at every contact point).
TRACE_FORCE_N = 0.1
#: The figure's second setpoint (beyond the 10 %-deflection cap from 170 mm on).
TRACE_LARGE_FORCE_N = 0.6

#: The full study's grid.
CONTACT_POINTS_M = (0.09, 0.13, 0.17, 0.21, 0.25, 0.29)
SETPOINTS_N = (0.1, 0.3, 0.6, 1.0)
STEP_POINTS_M = (0.09, 0.19, 0.29)
MOVING_POINTS_M = (0.12, 0.19, 0.26)


def _controller(cfg: SensorConfig) -> Any:

    return GraspController(ControlSettings.from_config(cfg), 0.0)


def setpoint_cap_n(cfg: SensorConfig, contact_point_m: float) -> float:
    """The controller's largest setpoint at x_c [N] (force limit, the estimator's validity
    with ``[estimator] statics``, the gauges' range, the motor's travel from the study's
    contact angle to ``min_angle_rad``)."""
    return float(_controller(cfg).setpoint_cap_n(contact_point_m, DEFAULT_CONTACT_ANGLE_RAD))


def cap_reason(cfg: SensorConfig, contact_point_m: float) -> str:
    """Which of the controller's caps binds at x_c."""
    s = _controller(cfg).settings
    limit = validity_limit_fraction(cfg.estimator.statics)
    caps = {
        f"the force limit (80 % of {s.force_limit_n:g} N)": SETPOINT_FRACTION * s.force_limit_n,
        f"beyond the estimator's validity (tip deflection > {100 * limit:.0f} % of L)": (
            DEFLECTION_SETPOINT_FRACTION
            * deflection_limited_force_n(
                contact_point_m, cfg.length_m, cfg.flexural_rigidity_nm2, limit
            )
        ),
        f"the gauges' range (F x_c > 90 % of {s.moment_range_nm:g} N·m)": (
            MOMENT_RANGE_FRACTION * s.moment_range_nm / contact_point_m
        ),
        f"the motor's travel (from contact at {math.degrees(DEFAULT_CONTACT_ANGLE_RAD):g}° "
        f"to min_angle_rad = {s.min_angle_rad:g} rad)": (
            MOTOR_RANGE_FRACTION
            * motor_limited_force_n(
                contact_point_m,
                DEFAULT_CONTACT_ANGLE_RAD - s.min_angle_rad,
                s.flexural_rigidity_nm2,
                s.compliance_rad_per_nm,
            )
        ),
    }
    return min(caps, key=lambda k: caps[k])


def feasible(cfg: SensorConfig, contact_point_m: float, force_n: float) -> bool:
    """The setpoint is under the controller's caps at x_c."""
    return force_n <= setpoint_cap_n(cfg, contact_point_m)


def needs_exact_beam(cfg: SensorConfig, contact_point_m: float, force_n: float) -> bool:
    """The setpoint deflects the tip by more than 10 % of L (linear estimate): beyond the
    linear FE beam's small-deflection hypothesis."""
    f10 = deflection_limited_force_n(
        contact_point_m, cfg.length_m, cfg.flexural_rigidity_nm2, DEFLECTION_LIMIT_FRACTION
    )
    return force_n > f10


def _params(seed: int, rigid: bool = False, noise: str = "typical") -> SimulationParams:
    sensors = sensor_model_from_options({**NOISE_PRESETS[noise], "seed": seed})
    return SimulationParams(servo=ServoParams(rigid=rigid), sensors=sensors)


def settling_after(
    t_s: np.ndarray, force_n: np.ndarray, start_s: float, end_s: float, ref_n: float
) -> float:
    """Time from ``start_s`` to the end of the last sample in [start, end) outside ref ± 5 %."""
    sel = (t_s >= start_s) & (t_s < end_s)
    idx = np.nonzero(sel)[0]
    out = idx[np.abs(force_n[idx] - ref_n) > BAND * ref_n]
    if out.size == 0:
        return 0.0
    T = float(t_s[1] - t_s[0])
    return float(t_s[out[-1]] + T - start_s)


@dataclass
class GraspMetrics:
    """Targets of one regulated grasp (fractions of F_ref; times in s)."""

    contact_point_m: float
    force_n: float
    seed: int
    steady_error: float
    settling_s: float
    overshoot: float
    impact_spike: float
    peak_force_n: float
    force_limit_n: float
    released: bool
    beam: str = "linear"

    @classmethod
    def of(cls, r: ClosedLoopResult, x: float, f: float, seed: int) -> GraspMetrics:
        t, F = r.t_s, r.force_true_n
        t_imp = r.impact_time_s if r.impact_time_s is not None else math.inf
        end = float(t[-1]) + 1e-9
        hold = (t >= end - STEADY_WINDOW_S) & (t <= end)
        after = t >= t_imp
        return cls(
            contact_point_m=x,
            force_n=f,
            seed=seed,
            steady_error=abs(float(np.mean(F[hold])) / f - 1.0),
            settling_s=settling_after(t, F, t_imp, end, f),
            overshoot=float(np.max(F[after])) / f - 1.0 if after.any() else math.nan,
            impact_spike=float(np.max(r.force_peak_n[after])) / f - 1.0
            if after.any()
            else math.nan,
            peak_force_n=float(np.max(r.force_peak_n)),
            force_limit_n=r.force_limit_n,
            released=bool(r.faults),
        )


@dataclass
class StepMetrics:
    """Targets after each setpoint step of one run."""

    contact_point_m: float
    seed: int
    up_settling_s: float
    up_overshoot: float
    down_settling_s: float
    down_overshoot: float
    steady_error: float


@dataclass
class MovingMetrics:
    """Regulation while the object moves ±5 mm along the beak."""

    contact_point_m: float
    seed: int
    max_deviation: float
    steady_error: float
    released: bool


def run_grasp(
    cfg: SensorConfig,
    x: Any,
    f: float,
    seed: int,
    model: BeakModel | None = None,
    rigid: bool = False,
    **kw: Any,
) -> ClosedLoopResult:
    """One regulated grasp: approach, regulate to ``f`` and hold (2.3 s in all); ``x`` is
    x_c [m] or x_c(t); ``beam="exact"`` (keyword) runs the geometrically exact beak."""
    servo = model.params.servo if model is not None else ServoParams(rigid=rigid)
    params = SimulationParams(servo=servo, sensors=_params(seed).sensors)
    kw.setdefault("duration_s", grasp_duration_s(cfg, f))
    return simulate_force_control(cfg, x, f, params=params, model=model, **kw)


#: A regulated grasp's hold after the contact [s] (the metrics' window is its end).
HOLD_AFTER_CONTACT_S = 1.3


def grasp_duration_s(cfg: SensorConfig, f: float, hold_s: float = HOLD_AFTER_CONTACT_S) -> float:
    """Length of a study's grasp [s]: 0.1 s at rest, the approach from 15° to the contact at
    10° at the controller's approach rate for ``f`` (:func:`beaksense.control.grasp.
    approach_rate_rad_s`; the setpoint and the servo set it), and ``hold_s``."""

    rate = approach_rate_rad_s(ControlSettings.from_config(cfg), f)
    return 0.2 + math.radians(5.0) / rate + hold_s


def grasp_metrics(
    cfg: SensorConfig, x: float, f: float, seed: int, model: BeakModel | None = None
) -> GraspMetrics:
    """:class:`GraspMetrics` of one run."""
    return GraspMetrics.of(run_grasp(cfg, x, f, seed, model), x, f, seed)


def step_metrics(
    cfg: SensorConfig, x: float, seed: int, model: BeakModel | None = None
) -> StepMetrics:
    """Hold at F_lo, step up to F_hi at 1.6 s, back down at 2.4 s (F_hi = min(0.3 N, cap))."""
    cap = DEFLECTION_SETPOINT_FRACTION * deflection_limited_force_n(
        x, cfg.length_m, cfg.flexural_rigidity_nm2
    )
    hi = min(0.3, 0.95 * cap)
    lo = hi / 2.0
    t_up, t_down, end = 1.6, 2.4, 3.2
    r = run_grasp(
        cfg, x, lo, seed, model, duration_s=end, setpoint_steps=[(t_up, hi), (t_down, lo)]
    )
    t, F = r.t_s, r.force_true_n
    up = (t >= t_up) & (t < t_down)
    down = t >= t_down
    hold = t >= end - STEADY_WINDOW_S
    return StepMetrics(
        contact_point_m=x,
        seed=seed,
        up_settling_s=settling_after(t, F, t_up, t_down, hi),
        up_overshoot=float(np.max(F[up])) / hi - 1.0,
        down_settling_s=settling_after(t, F, t_down, end + 1e-9, lo),
        down_overshoot=1.0 - float(np.min(F[down])) / lo,
        steady_error=abs(float(np.mean(F[hold])) / lo - 1.0),
    )


def moving_metrics(
    cfg: SensorConfig, x: float, seed: int, model: BeakModel | None = None
) -> MovingMetrics:
    """Regulate 0.3 N (or the cap), then move the object +5/−5 mm over 1 s from t = 1.6 s."""
    cap = DEFLECTION_SETPOINT_FRACTION * deflection_limited_force_n(
        x + 0.005, cfg.length_m, cfg.flexural_rigidity_nm2
    )
    f = min(0.3, 0.95 * cap)
    start, period, end = 1.6, 1.0, 3.0
    r = run_grasp(cfg, object_motion(x, 0.005, start, period), f, seed, model, duration_s=end)
    t, F = r.t_s, r.force_true_n
    moving = (t >= start) & (t < start + period)
    hold = t >= end - STEADY_WINDOW_S
    return MovingMetrics(
        contact_point_m=x,
        seed=seed,
        max_deviation=float(np.max(np.abs(F[moving] / f - 1.0))),
        steady_error=abs(float(np.mean(F[hold])) / f - 1.0),
        released=bool(r.faults),
    )


@dataclass
class CappedPair:
    """An (x_c, F_ref) pair the controller cannot regulate: why, and the largest force it
    regulates there instead [N]."""

    contact_point_m: float
    force_n: float
    reason: str
    reachable_n: float


@dataclass
class ControlStudy:
    """All runs of the study."""

    grasps: list[GraspMetrics] = field(default_factory=list)
    steps: list[StepMetrics] = field(default_factory=list)
    moving: list[MovingMetrics] = field(default_factory=list)
    capped: list[CappedPair] = field(default_factory=list)
    seeds: int = 0
    rigid: list[GraspMetrics] = field(default_factory=list)
    rigid_seeds: int = 0
    rigid_closing_rate_rad_s: float = math.nan
    traces: dict[float, ClosedLoopResult] = field(default_factory=dict)
    traces_large: dict[float, ClosedLoopResult] = field(default_factory=dict)


def study_runs(
    seeds: int,
    rigid_seeds: int = 0,
    contact_points_m: Sequence[float] = CONTACT_POINTS_M,
    setpoints_n: Sequence[float] = SETPOINTS_N,
    step_points_m: Sequence[float] = STEP_POINTS_M,
    moving_points_m: Sequence[float] = MOVING_POINTS_M,
) -> int:
    """The most closed-loop runs :func:`run_study` makes with these arguments (every
    (x_c, F_ref) pair counted, feasible or not), counted without planning them."""
    pairs = len(contact_points_m) * len(setpoints_n)
    return seeds * (pairs + len(step_points_m) + len(moving_points_m)) + rigid_seeds * pairs


def run_study(
    cfg: SensorConfig | None = None,
    seeds: int = 10,
    contact_points_m: Sequence[float] = CONTACT_POINTS_M,
    setpoints_n: Sequence[float] = SETPOINTS_N,
    step_points_m: Sequence[float] = STEP_POINTS_M,
    moving_points_m: Sequence[float] = MOVING_POINTS_M,
    progress: bool = False,
    rigid_seeds: int = 0,
) -> ControlStudy:
    """Run the study (compliant servo, configured, ``typical`` noise, seeds 0…seeds−1);
    with ``rigid_seeds`` the regulated grasps again on a rigid servo, configured rigid
    (seeds 0…rigid_seeds−1). Each grasp lasts for its approach (the setpoint's and the
    servo's approach rate) and 1.3 s of hold.

    Grasps beyond 10 % tip deflection run on the geometrically exact beam; a grasp whose
    object slides off the tip there is listed as capped (``"slides off the tip"``)."""
    # start-up: the co-rotational beam loads numba when installed
    from beaksense.sim.corotational import CorotationalBeak

    base = cfg or SensorConfig()
    # every grasp's configuration states its servo's compliance, as a calibrated beak's
    # would: the compliant servo's lowers the motor's reach (the caps)
    cfg = configured_for_servo(base, ServoParams())
    cap_cfg = cfg
    pairs = [(x, f) for x in contact_points_m for f in setpoints_n]
    ok = [(x, f) for x, f in pairs if feasible(cap_cfg, x, f)]
    study = ControlStudy(
        capped=[
            CappedPair(x, f, cap_reason(cap_cfg, x), setpoint_cap_n(cap_cfg, x))
            for x, f in pairs
            if (x, f) not in ok
        ],
        seeds=seeds,
        rigid_seeds=rigid_seeds,
        rigid_closing_rate_rad_s=cfg.control.closing_rate_rad_s,
    )
    total = seeds * (len(ok) + len(step_points_m) + len(moving_points_m))
    total += rigid_seeds * len(ok)
    bar = ProgressBar(total, progress)
    model = BeakModel(cfg, _params(0))
    exact = CorotationalBeak(cfg, _params(0))
    slid: set[tuple[float, float]] = set()
    for seed in range(seeds):
        for x, f in ok:
            bar.step(f"grasp x_c = {x * 1e3:.0f} mm, F = {f} N, seed {seed}")
            if (x, f) in slid:
                continue
            try:
                if needs_exact_beam(cfg, x, f):
                    r = run_grasp(cfg, x, f, seed, beam="exact", model=exact)  # type: ignore[arg-type]
                else:
                    r = run_grasp(cfg, x, f, seed, model)
            except SimulationError as e:
                if "slid off the tip" not in str(e):
                    raise
                slid.add((x, f))
                continue
            metrics = GraspMetrics.of(r, x, f, seed)
            metrics.beam = "exact" if needs_exact_beam(cfg, x, f) else "linear"
            study.grasps.append(metrics)
            if seed == 0 and f == TRACE_FORCE_N:
                study.traces[x] = r
            if seed == 0 and f == TRACE_LARGE_FORCE_N:
                study.traces_large[x] = r
        for x in step_points_m:
            study.steps.append(step_metrics(cfg, x, seed, model))
            bar.step(f"setpoint steps x_c = {x * 1e3:.0f} mm, seed {seed}")
        for x in moving_points_m:
            study.moving.append(moving_metrics(cfg, x, seed, model))
            bar.step(f"moving object x_c = {x * 1e3:.0f} mm, seed {seed}")
    for x, f in sorted(slid):
        study.grasps = [g for g in study.grasps if (g.contact_point_m, g.force_n) != (x, f)]
        study.capped.append(CappedPair(x, f, "the object slides off the tip", math.nan))
    if rigid_seeds:
        rigid_params = _params(0, rigid=True)
        cfg = configured_for_servo(base, rigid_params.servo)
        rigid_models = (BeakModel(cfg, rigid_params), CorotationalBeak(cfg, rigid_params))
        for seed in range(rigid_seeds):
            for x, f in ok:
                use_exact = needs_exact_beam(cfg, x, f)
                kw: dict[str, Any] = {"beam": "exact"} if use_exact else {}
                model_r = rigid_models[1] if use_exact else rigid_models[0]
                try:
                    r = run_grasp(cfg, x, f, seed, model_r, **kw)  # type: ignore[arg-type]
                except SimulationError as e:
                    if "slid off the tip" not in str(e):
                        raise
                    continue
                m = GraspMetrics.of(r, x, f, seed)
                m.beam = "exact" if use_exact else "linear"
                study.rigid.append(m)
                bar.step(f"rigid servo x_c = {x * 1e3:.0f} mm, F = {f} N, seed {seed}")
    return study


def _dist(values: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    return float(np.median(a)), float(np.max(a))


def target_rows(
    study: ControlStudy, grasps: Sequence[GraspMetrics] | None = None
) -> list[tuple[str, str, float, float, bool, str]]:
    """(target, limit, median, worst, met, runs outside the limit) rows of the table; with
    ``grasps`` only the regulated-grasp rows of those runs (e.g. ``study.rigid``)."""
    g = study.grasps if grasps is None else grasps
    s = study.steps if grasps is None else []
    m = study.moving if grasps is None else []
    rows: list[tuple[str, str, float, float, bool, str]] = []

    def add(name: str, limit: str, values: Sequence[float], bound: float) -> None:
        med, worst = _dist(values)
        n_out = sum(v > bound for v in values)
        rows.append((name, limit, med, worst, worst <= bound, f"{n_out}/{len(values)}"))

    add("steady-state error (mean F, last 0.2 s)", "≤ 5 %", [r.steady_error for r in g], 0.05)
    add("settling to ±5 % after impact [s]", "≤ 0.30 s", [r.settling_s for r in g], 0.30)
    add("overshoot max F / F_ref − 1 (5 ms samples)", "≤ 10 %", [r.overshoot for r in g], 0.10)
    add(
        "impact spike (internal steps) / F_ref − 1", "(info)", [r.impact_spike for r in g], math.inf
    )
    add(
        "largest force / force_limit_n",
        "< 1",
        [r.peak_force_n / r.force_limit_n for r in g],
        1.0 - 1e-12,
    )
    if s:
        add("step up: settling [s]", "≤ 0.30 s", [r.up_settling_s for r in s], 0.30)
        add("step up: overshoot", "≤ 10 %", [r.up_overshoot for r in s], 0.10)
        add("step down: settling [s]", "≤ 0.30 s", [r.down_settling_s for r in s], 0.30)
        add("step down: undershoot", "≤ 10 %", [r.down_overshoot for r in s], 0.10)
        add("after the steps: steady-state error", "≤ 5 %", [r.steady_error for r in s], 0.05)
    if m:
        add("moving ±5 mm: largest deviation", "(info)", [r.max_deviation for r in m], math.inf)
        add("moving ±5 mm: steady-state error after", "≤ 5 %", [r.steady_error for r in m], 0.05)
        n_rel = sum(r.released for r in m)
        rows.append(
            (
                "moving ±5 mm: runs released (contact lost)",
                "0",
                0.0,
                float(n_rel),
                n_rel == 0,
                f"{n_rel}/{len(m)}",
            )
        )
    return rows


def _fmt(name: str, value: float) -> str:
    if "[s]" in name:
        return f"{value:.3f}"
    if "released" in name:
        return f"{value:.0f}"
    if "force_limit" in name:
        return f"{value:.3f}"
    return f"{100 * value:+.1f} %"


def markdown_table(study: ControlStudy, grasps: Sequence[GraspMetrics] | None = None) -> str:
    """The target table (median and worst over every run) as markdown (``grasps``: see
    :func:`target_rows`)."""
    lines = [
        "| target | required | median | worst | runs outside | met |",
        "|---|---|---|---|---|---|",
    ]
    for name, limit, med, worst, met, n_out in target_rows(study, grasps):
        ok = "yes" if met else "**no**"
        if limit == "(info)":
            ok, n_out = "—", "—"
        lines.append(
            f"| {name} | {limit} | {_fmt(name, med)} | {_fmt(name, worst)} | {n_out} | {ok} |"
        )
    return "\n".join(lines)


def per_point_table(study: ControlStudy, grasps: Sequence[GraspMetrics] | None = None) -> str:
    """Worst settling and overshoot per (x_c, F_ref) over the seeds (of ``grasps``, the
    study's compliant-servo grasps by default)."""
    grasps = study.grasps if grasps is None else grasps
    keys = sorted({(r.contact_point_m, r.force_n) for r in grasps})
    lines = [
        "| x_c [mm] | F_ref [N] | beam | worst ss error | worst settling [s] | worst overshoot |",
        "|---|---|---|---|---|---|",
    ]
    for x, f in keys:
        rs = [r for r in grasps if r.contact_point_m == x and r.force_n == f]
        lines.append(
            f"| {x * 1e3:.0f} | {f:g} | {rs[0].beam} | "
            f"{100 * max(r.steady_error for r in rs):.1f} % | "
            f"{max(r.settling_s for r in rs):.3f} | {100 * max(r.overshoot for r in rs):+.1f} % |"
        )
    return "\n".join(lines)


def force_figure(study: ControlStudy) -> Any:
    """True and estimated contact force vs time after the impact for every contact point of
    the study, at F_ref = :data:`TRACE_FORCE_N` and :data:`TRACE_LARGE_FORCE_N` (seed 0;
    the second on the exact beam where the tip deflection passes 10 % of L)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 7.5), constrained_layout=True)
    axes = fig.subplots(2, 1)
    for ax, traces, f in (
        (axes[0], study.traces, TRACE_FORCE_N),
        (axes[1], study.traces_large, TRACE_LARGE_FORCE_N),
    ):
        for x, r in sorted(traces.items()):
            t0 = r.impact_time_s or 0.0
            (line,) = ax.plot(r.t_s - t0, r.force_true_n, label=f"x_c = {x * 1e3:.0f} mm")
            ax.plot(r.t_s - t0, r.force_est_n, ":", color=line.get_color(), lw=0.8)
        ax.axhline(f, color="k", lw=0.6)
        ax.axhspan(f * (1 - BAND), f * (1 + BAND), color="0.9", zorder=0)
        ax.set_xlim(-0.1, 1.0)
        ax.set_ylim(0.0, 1.3 * f)
        ax.set_xlabel("time after impact [s]")
        ax.set_ylabel("contact force [N]")
        ax.set_title(
            f"F_ref = {f} N, compliant servo, typical noise, ±5 % band "
            "(solid: true, dotted: estimated)"
        )
        if traces:
            ax.legend(fontsize=8)
    return fig


def write_report(study: ControlStudy, out_dir: Path, command: str) -> Path:
    """Write ``control.md`` and ``control-force.png`` into ``out_dir``; return the md path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    fig = force_figure(study)
    fig.savefig(out_dir / "control-force.png", dpi=120)
    capped = [
        f"| {c.contact_point_m * 1e3:.0f} | {c.force_n:g} | {c.reason} | "
        + ("—" if math.isnan(c.reachable_n) else f"{c.reachable_n:.3f}")
        + " |"
        for c in sorted(study.capped, key=lambda c: (c.contact_point_m, c.force_n))
    ]
    n_exact = sum(r.beam == "exact" for r in study.grasps)
    lines = [
        "# Force control: measured targets",
        "",
        f"Reproduce: `{command}`",
        "",
        f"Compliant servo (k_s = 0.6 N·m/rad), `typical` sensor noise, {study.seeds} seeds, "
        f"{len(study.grasps)} regulated grasps ({n_exact} of them on the geometrically exact "
        f"beam: tip deflection over 10 % of L), {len(study.steps)} setpoint-step runs, "
        f"{len(study.moving)} moving-object runs. Metrics on the simulator's true force.",
        "",
        markdown_table(study),
        "",
        "## Pairs the controller caps",
        "",
        "| x_c [mm] | F_ref [N] | reason | largest regulated force [N] |",
        "|---|---|---|---|",
        *(capped or ["| — | — | none | — |"]),
        "",
        "## Worst case per contact point and setpoint",
        "",
        per_point_table(study),
        "",
    ]
    if study.rigid:
        rate = study.rigid_closing_rate_rad_s
        lines += [
            f"## Rigid servo ({study.rigid_seeds} seeds, configured rigid: the approach at "
            f"{rate:g} rad/s at most, slower for the stiffer plant)",
            "",
            markdown_table(study, study.rigid),
            "",
            per_point_table(study, study.rigid),
            "",
        ]
    lines += ["![force vs time](control-force.png)", ""]
    text = "\n".join(lines)
    path = out_dir / "control.md"
    path.write_text(text, encoding="utf-8")
    return path


__all__ = [
    "CappedPair",
    "ControlStudy",
    "GraspMetrics",
    "MovingMetrics",
    "StepMetrics",
    "cap_reason",
    "feasible",
    "force_figure",
    "grasp_duration_s",
    "grasp_metrics",
    "markdown_table",
    "moving_metrics",
    "needs_exact_beam",
    "run_study",
    "setpoint_cap_n",
    "step_metrics",
    "target_rows",
    "write_report",
]
