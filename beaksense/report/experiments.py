"""The experiments of the paper's section V, run on our FE simulator and estimator.

Each ``run_*`` function returns a typed result (:mod:`beaksense.report.results`), and the
time series the figures need where it has them. The run plan is :class:`RunPlan` plus the
constants of :mod:`beaksense.report.plan` (contact points, pushes, holds, the sensor model
:data:`NOISE`); the experiment-like grasps and the sensitivity study are in
:mod:`beaksense.report.grasps`. All are importable from here.

* **Table I / Fig. 2** (:func:`run_table1`) — noise-free 120-element FE beak, rigid servo,
  horizontal, push 3° past first contact (statics: F ≈ 3 EI Δθ / x_c²), x_c = 90…270 mm in
  30 mm steps, 290 and 300 mm; the gravity-aware estimator's settled estimate (the
  pipeline event's last valid estimate) and the K = 0 estimator at the same sample.
* **Fig. 4** (:func:`run_fig4`) — x_c = 240 mm, rigid servo, noise-free, the motor steps
  1°, 2°, … past first contact and holds each position: estimates per hold.
* **Frequencies** (:func:`run_frequencies`) — ω1 of the contact mode over λ ∈ [0.3, 1]
  and over the grasp zone, the cut-off rule ω1,min / 7 and the filter's attenuation.
* **Threshold** (:func:`run_threshold`) — the paper's rule (max free-motion residue
  + 50 %) on noisy free motions.
* **Experiment-like grasps (Table II, Figs. 5–7)** (:func:`run_experiments`) — compliant
  servo (k_s = 0.6 N·m/rad), push 10°, threshold 0.01 N·m, ωc = 15 rad/s, gauge noise,
  ADC, offsets, encoder and IMU noise (:data:`NOISE`), x_c = 120…280 mm in 20 mm steps
  and 295 mm, several seeds; convergence (Fig. 6) as in :mod:`beaksense.report.analysis`.
* **Sensitivity** (:func:`run_sensitivity`) — errors against the gauge-offset level.
* **Noise** (:func:`noise_metrics`) — the noise measured on the Fig. 5 run.
"""

from __future__ import annotations

import math
import platform
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from beaksense import __version__
from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.estimation.impact import SAFETY_MARGIN, free_motion_residue
from beaksense.estimation.lowpass import lowpass_coefficients, steady_noise_fraction
from beaksense.estimation.pipeline import PipelineResult, run_batch
from beaksense.model.modes import (
    contact_frequency_table,
    first_mode_range,
    free_cantilever_frequencies,
)
from beaksense.report import paper
from beaksense.report.analysis import (
    DWELL_S,
    F_ZONE_N,
    X_ZONE_M,
    detection_delay_s,
    k0_estimates,
)
from beaksense.report.grasps import grasp_record, run_experiments, run_sensitivity
from beaksense.report.plan import (
    EXPERIMENT_PUSH_DEG,
    FIG4_HOLD_S,
    FIG4_POINT_M,
    FIG4_STEP_DEG,
    FIG4_STEP_S,
    FIG5_POINT_M,
    FIG6_POINTS_M,
    FIGURE_SEED,
    FREE_MOTION_AMPLITUDE_DEG,
    FREQUENCY_CURVE_POINTS,
    FREQUENCY_LAMBDA_RANGE,
    NOISE,
    NOISE_WINDOW_S,
    SENSITIVITY_OFFSETS_NM,
    TABLE1_POINTS_M,
    TABLE1_PUSH_DEG,
    TABLE2_POINTS_M,
    THRESHOLD_NM,
    ExperimentNoise,
    GraspRun,
    RunPlan,
    experiment_sensors,
    sim_params,
)
from beaksense.report.progress import ProgressBar
from beaksense.report.records import known
from beaksense.report.results import (
    Fig4Hold,
    Fig4Result,
    FreeMotionRun,
    FrequencyResult,
    Meta,
    NoiseResult,
    PaperTable1Values,
    Table1Result,
    Table1Row,
    ThresholdResult,
)
from beaksense.sim.scenarios import (
    NOMINAL_PEAK_RATE_RAD_S,
    GraspManoeuvre,
    SimulationResult,
    simulate_free_motion,
    simulate_grasp,
)
from beaksense.sim.servo import QuinticSegment, Trajectory
from beaksense.sim.simulator import BeakModel


# --------------------------------------------------------------------------- Table I
def _table1_row(cfg: SensorConfig, model: BeakModel, x_c: float, push: float) -> Table1Row:
    """One Table I contact point: both estimators on the same filtered sample."""
    sim = simulate_grasp(cfg, x_c, push, model=model)
    res = run_batch(cfg, sim.recording, threshold_nm=THRESHOLD_NM)
    res0 = run_batch(cfg, sim.recording, gravity_compensation=False, threshold_nm=THRESHOLD_NM)
    x0, f0 = k0_estimates(res, cfg)
    ev = res.events[0] if res.events else None
    f_true = sim.final_force_n
    est: dict[str, float | None] = dict.fromkeys(("x_grav", "f_grav", "x_k0", "f_k0"))
    k0_reason = k0_valid = None
    if ev is not None and ev.valid:
        j = ev.estimate_index
        est["x_grav"], est["f_grav"] = 1e3 * known(ev.contact_point_m), ev.force_n
        # the K = 0 estimator on the same filtered sample (eq. 11 with K = 0)
        est["x_k0"], est["f_k0"] = 1e3 * float(x0[j]), float(f0[j])
        k0_reason = Reason(int(res0.reason[j])).label
        k0_valid = bool(res0.events and res0.events[0].valid)
    errors: dict[str, float | None] = {}
    for key in ("grav", "k0"):
        xe, fe = est[f"x_{key}"], est[f"f_{key}"]
        errors[f"x_{key}_err_mm"] = None if xe is None else xe - 1e3 * x_c
        errors[f"f_{key}_err_n"] = None if fe is None else fe - f_true
        errors[f"f_{key}_err_pct"] = None if fe is None else 100 * (fe / f_true - 1)
    col = paper.table1_at(1e3 * x_c)
    return Table1Row(
        x_mm=1e3 * x_c,
        f_true_n=f_true,
        f_statics_n=3.0 * cfg.flexural_rigidity_nm2 * push / x_c**2,
        n_events=len(res.events),
        detection_delay_ms=None
        if ev is None
        else 1e3 * detection_delay_s(ev, known(sim.first_contact_time_s)),
        x_grav_mm=est["x_grav"],
        f_grav_n=est["f_grav"],
        x_k0_mm=est["x_k0"],
        f_k0_n=est["f_k0"],
        k0_reason=k0_reason,
        k0_pipeline_valid_event=k0_valid,
        **errors,
        paper=None
        if col is None
        else PaperTable1Values(
            x_k0_mm=col.x_k0_mm,
            x_grav_mm=col.x_grav_mm,
            f_true_n=col.f_n,
            f_k0_n=col.f_k0_n,
            f_grav_n=col.f_grav_n,
        ),
    )


def run_table1(cfg: SensorConfig, plan: RunPlan, progress: ProgressBar) -> Table1Result:
    """Table I and Fig. 2: noise-free, rigid servo, 3° push, both estimators."""
    model = BeakModel(cfg, sim_params(plan.n_elements, rigid=True))
    push = math.radians(TABLE1_PUSH_DEG)
    rows = []
    for x_c in TABLE1_POINTS_M:
        progress.step("Table I")
        rows.append(_table1_row(cfg, model, x_c, push))
    ok = [r for r in rows if r.x_grav_mm is not None]
    x_err = [abs(known(r.x_grav_err_mm)) for r in ok]
    columns = paper.TABLE1.values()
    return Table1Result(
        push_deg=TABLE1_PUSH_DEG,
        servo="rigid",
        noise="off",
        rows=rows,
        n_valid=len(ok),
        max_abs_x_err_mm=max(x_err),
        max_abs_f_err_n=max([abs(known(r.f_grav_err_n)) for r in ok]),
        max_abs_f_err_pct=max([abs(known(r.f_grav_err_pct)) for r in ok]),
        max_abs_x_err_pct_l=100 * max(x_err) / (1e3 * cfg.length_m),
        paper_max_abs_x_err_mm=max([abs(c.x_grav_mm - c.x_mm) for c in columns]),
        paper_max_abs_f_err_n=max([abs(c.f_grav_n - c.f_n) for c in columns]),
        paper_max_abs_f_err_pct=max([100 * abs(c.f_grav_n / c.f_n - 1) for c in columns]),
        max_force_vs_statics_pct=max([100 * abs(r.f_true_n / r.f_statics_n - 1) for r in rows]),
    )


# --------------------------------------------------------------------------- Fig. 4
@dataclass(frozen=True)
class Fig4Series:
    """The Fig. 4 run for its figure.

    Attributes
    ----------
    sim, result : the simulation and the pipeline's run
    k0 : tuple of ndarray
        The K = 0 contact point [m] and force [N] on every sample.
    """

    sim: SimulationResult
    result: PipelineResult
    k0: tuple[np.ndarray, np.ndarray]


def _staircase(steps: int) -> tuple[GraspManoeuvre, Trajectory, float]:
    """Close at the nominal rate, push one step, then one step further after each hold."""
    man = GraspManoeuvre()
    one = math.radians(FIG4_STEP_DEG)
    ramp = min(man.ramp_rad, man.open_angle_rad - man.contact_angle_rad)
    base = Trajectory.cruise(
        man.open_angle_rad,
        man.contact_angle_rad - one,
        man.pre_hold_s,
        man.closing_rate_rad_s,
        ramp,
        one,
    )
    segs = list(base.segments)
    angle, t = base.final_rad, base.end_time_s
    for _ in range(steps - 1):
        t += FIG4_HOLD_S
        segs.append(QuinticSegment(t, FIG4_STEP_S, angle, angle - one))
        angle -= one
        t += FIG4_STEP_S
    return man, Trajectory(base.initial_rad, segs), t + FIG4_HOLD_S


def _fig4_hold(
    push_deg: float, j: int | None, sim: SimulationResult, res: PipelineResult, k0: tuple
) -> Fig4Hold:
    """The settled estimates at sample ``j`` (None: no valid estimate in the hold)."""
    if j is None:
        return Fig4Hold(push_deg=push_deg)
    x0, f0 = k0
    return Fig4Hold(
        push_deg=push_deg,
        t_s=float(sim.recording.t[j]),
        f_true_n=float(sim.recording.extras["true_force_n"][j]),
        x_grav_mm=1e3 * float(res.contact_point_m[j]),
        f_grav_n=float(res.force_n[j]),
        x_k0_mm=1e3 * float(x0[j]),
        f_k0_n=float(f0[j]),
    )


def run_fig4(
    cfg: SensorConfig, plan: RunPlan, progress: ProgressBar
) -> tuple[Fig4Result, Fig4Series]:
    """Fig. 4: x_c = 240 mm, the motor steps 1°…N° past contact; estimates per hold."""
    progress.step("Fig. 4 motor steps")
    model = BeakModel(cfg, sim_params(plan.n_elements, rigid=True))
    man, traj, duration = _staircase(plan.fig4_steps)
    sim = simulate_grasp(
        cfg,
        FIG4_POINT_M,
        math.radians(plan.fig4_steps * FIG4_STEP_DEG),
        model=model,
        manoeuvre=man,
        trajectory=traj,
        duration_s=duration,
    )
    res = run_batch(cfg, sim.recording)
    k0 = k0_estimates(res, cfg)
    t = sim.recording.t
    # end of each hold: just before the next step starts (or the end of the run)
    seg_starts = [s.start_time_s for s in traj.segments[len(traj.segments) - plan.fig4_steps + 1 :]]
    ends = [*seg_starts, duration]
    holds = []
    for k, t_end in enumerate(ends, start=1):
        idx = np.flatnonzero((t < t_end - 1e-9) & res.valid)
        holds.append(
            _fig4_hold(k * FIG4_STEP_DEG, int(idx[-1]) if idx.size else None, sim, res, k0)
        )
    return _fig4_result(holds), Fig4Series(sim=sim, result=res, k0=k0)


def _fig4_result(holds: list[Fig4Hold]) -> Fig4Result:
    """Spread and errors over the holds that have an estimate."""
    x_mm = 1e3 * FIG4_POINT_M
    ok = [h for h in holds if h.x_grav_mm is not None]
    if not ok:
        return Fig4Result(x_mm, holds, None, None, None, None, None, None)
    xs = [known(h.x_grav_mm) for h in ok]
    forces = [known(h.f_true_n) for h in ok]
    return Fig4Result(
        x_mm=x_mm,
        holds=holds,
        x_spread_mm=max(xs) - min(xs),
        max_abs_x_err_mm=max([abs(x - x_mm) for x in xs]),
        max_abs_f_err_pct=max([100 * abs(known(h.f_grav_n) / known(h.f_true_n) - 1) for h in ok]),
        f_min_n=min(forces),
        f_max_n=max(forces),
        k0_x_mean_mm=float(np.mean([known(h.x_k0_mm) for h in ok])),
    )


# --------------------------------------------------------------------------- frequencies
@dataclass(frozen=True)
class FrequencySeries:
    """ω1 [rad/s] of the contact mode against λ = x_c / L over the grasp zone."""

    lambda_: np.ndarray
    omega1_rad_s: np.ndarray


def run_frequencies(cfg: SensorConfig) -> tuple[FrequencyResult, FrequencySeries]:
    """ω1 over λ ∈ [0.3, 1] and the grasp zone; the cut-off rule and its attenuation."""
    L = cfg.length_m
    x2 = cfg.gauges.x2_m
    lo, hi, lam_hi = first_mode_range(cfg, *FREQUENCY_LAMBDA_RANGE)
    glo, ghi, _ = first_mode_range(cfg, x2 / L, 1.0)
    wc = cfg.estimator.cutoff_rad_s
    lam = np.linspace(x2 / L, 1.0, FREQUENCY_CURVE_POINTS)
    w1 = contact_frequency_table(cfg, lam, 1)[:, 0]
    free = free_cantilever_frequencies(cfg, 2)
    factor = paper.HEADLINES["cutoff_factor"]
    result = FrequencyResult(
        omega1_min_rad_s=lo,
        omega1_max_rad_s=hi,
        lambda_at_max=lam_hi,
        omega1_at_lambda_1_rad_s=float(contact_frequency_table(cfg, [1.0], 1)[0, 0]),
        free_omega1_rad_s=float(free[0]),
        free_omega2_rad_s=float(free[1]),
        grasp_zone_lambda_min=x2 / L,
        grasp_zone_omega1_min_rad_s=glo,
        grasp_zone_omega1_max_rad_s=ghi,
        cutoff_rad_s=wc,
        cutoff_factor_paper_range=lo / wc,
        cutoff_factor_grasp_zone=glo / wc,
        recommended_cutoff_rad_s=lo / factor,
        recommended_cutoff_grasp_zone_rad_s=glo / factor,
        filter_gain_at_omega1_min=1.0 / math.sqrt(1.0 + (lo / wc) ** 2),
        filter_gain_at_grasp_zone_min=1.0 / math.sqrt(1.0 + (glo / wc) ** 2),
        filter_time_constant_s=1.0 / wc,
    )
    return result, FrequencySeries(lambda_=lam, omega1_rad_s=w1)


# --------------------------------------------------------------------------- threshold
def run_threshold(cfg: SensorConfig, plan: RunPlan, progress: ProgressBar) -> ThresholdResult:
    """Paper IV-A rule (max free-motion residue + 50 %) on experiment-like free motions."""
    amplitude = math.radians(FREE_MOTION_AMPLITUDE_DEG)
    peaks: list[FreeMotionRun] = []
    for i, rate in enumerate(plan.free_rates_rad_s):
        for j, att in enumerate(plan.free_attitudes_deg):
            for k, (a, b) in enumerate(((amplitude, 0.0), (0.0, amplitude))):
                progress.step("threshold check")
                seed = 500 + 100 * i + 10 * j + k
                model = BeakModel(cfg, sim_params(plan.n_elements, False, experiment_sensors(seed)))
                sim = simulate_free_motion(
                    cfg, a, b, peak_rate_rad_s=rate, theta_l_rad=math.radians(att), model=model
                )
                peak = float(np.nanmax(np.abs(free_motion_residue(cfg, sim.recording))))
                peaks.append(FreeMotionRun(rate, att, k == 0, peak))
    worst = max((p.max_residue_nm for p in peaks), default=0.0)
    over = [p for p in peaks if p.max_residue_nm > THRESHOLD_NM]
    return ThresholdResult(
        runs=len(peaks),
        rates_rad_s=list(plan.free_rates_rad_s),
        attitudes_deg=list(plan.free_attitudes_deg),
        max_free_residue_nm=worst,
        calibrated_threshold_nm=(1.0 + SAFETY_MARGIN) * worst,
        used_threshold_nm=THRESHOLD_NM,
        free_runs_over_threshold=len(over),
        over_threshold_runs=over,
        max_residue_at_nominal_rate_nm=max(
            (p.max_residue_nm for p in peaks if p.rate_rad_s <= NOMINAL_PEAK_RATE_RAD_S),
            default=None,
        ),
        runs_detail=peaks,
    )


def noise_metrics(cfg: SensorConfig, kept: dict[float, GraspRun]) -> NoiseResult:
    """Measured raw and filtered noise on the Fig. 5 run (the last second of its hold)."""
    sim, res = kept[FIG5_POINT_M]
    rec = sim.recording
    rest = rec.t < GraspManoeuvre().pre_hold_s - 1e-9
    late = rec.t > rec.t[-1] - NOISE_WINDOW_S  # the end of the hold: filter settled
    a = lowpass_coefficients(cfg.estimator.cutoff_rad_s, cfg.estimator.sample_period_s)[1]
    truth = rec.extras["true_gamma1"][late]
    return NoiseResult(
        **asdict(NOISE),
        raw_gamma1_std_hold_nm=float(np.std(rec.gamma1[late] - truth)),
        filtered_gamma1_std_hold_nm=float(np.std(res.gamma1_filtered_nm[late] - truth)),
        white_noise_filter_ratio=math.sqrt(steady_noise_fraction(a)),
        rest_samples=int(rest.sum()),
        adc_bits_over_full_scale=math.log2(2 * NOISE.gauge_full_scale_nm / NOISE.gauge_adc_step_nm),
        offset_force_error_std_n=math.sqrt(2) * NOISE.gauge_offset_std_nm / cfg.gauges.x2_m,
        fig5_detection_delay_ms=1e3
        * detection_delay_s(res.events[0], known(sim.first_contact_time_s))
        if res.events
        else None,
    )


def run_meta(cfg: SensorConfig, plan: RunPlan, out_dir: str | Path) -> Meta:
    """The run's :class:`~beaksense.report.results.Meta` (without its wall time)."""

    man = GraspManoeuvre()
    return Meta(
        version=__version__,
        quick=plan.quick,
        out_name=str(out_dir),
        n_elements=plan.n_elements,
        simulations=plan.n_simulations(),
        length_mm=1e3 * cfg.length_m,
        settle_s=cfg.estimator.settle_s,
        fig4_hold_s=FIG4_HOLD_S,
        fig5_point_m=FIG5_POINT_M,
        dwell_s=DWELL_S,
        x_zone_mm=1e3 * X_ZONE_M,
        f_zone_n=F_ZONE_N,
        push_duration_s=2 * math.radians(EXPERIMENT_PUSH_DEG) / man.closing_rate_rad_s,
        closing_rate_rad_s=man.closing_rate_rad_s,
        python=platform.python_version(),
    )


__all__ = [
    "EXPERIMENT_PUSH_DEG",
    "FIG4_HOLD_S",
    "FIG4_POINT_M",
    "FIG4_STEP_DEG",
    "FIG4_STEP_S",
    "FIG5_POINT_M",
    "FIG6_POINTS_M",
    "FIGURE_SEED",
    "FREE_MOTION_AMPLITUDE_DEG",
    "FREQUENCY_CURVE_POINTS",
    "FREQUENCY_LAMBDA_RANGE",
    "NOISE",
    "NOISE_WINDOW_S",
    "SENSITIVITY_OFFSETS_NM",
    "TABLE1_POINTS_M",
    "TABLE1_PUSH_DEG",
    "TABLE2_POINTS_M",
    "THRESHOLD_NM",
    "ExperimentNoise",
    "Fig4Series",
    "FrequencySeries",
    "GraspRun",
    "RunPlan",
    "experiment_sensors",
    "grasp_record",
    "noise_metrics",
    "run_experiments",
    "run_fig4",
    "run_frequencies",
    "run_meta",
    "run_sensitivity",
    "run_table1",
    "run_threshold",
]
