"""The experiments of the paper's section V, run on our FE simulator and estimator.

Each ``run_*`` function returns a typed result (:mod:`beaksense.report.results`), and the
time series the figures need where it has them. The run plan is :class:`RunPlan` plus the
module constants (contact points, pushes, holds, the sensor model :data:`NOISE`).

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
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.estimation.impact import SAFETY_MARGIN, free_motion_residue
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
    ConvergenceDelays,
    convergence_delays,
    detection_delay_s,
    k0_estimates,
)
from beaksense.report.progress import ProgressBar
from beaksense.report.records import Stats
from beaksense.report.results import (
    ExperimentsResult,
    Fig4Hold,
    Fig4Result,
    Fig6Row,
    FreeMotionRun,
    FrequencyResult,
    GraspRecord,
    Meta,
    NoiseResult,
    PaperTable1Values,
    PaperTable2Values,
    PointSummary,
    SeedSummary,
    SensitivityLevel,
    SensitivityResult,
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
from beaksense.sim.sensors import GaugeModel, SensorModel
from beaksense.sim.servo import QuinticSegment, ServoParams, Trajectory
from beaksense.sim.simulator import BeakModel, SimulationParams

#: Table I contact points [m]: the paper's 90…270 mm in 30 mm steps, its 290 mm column
#: and the 300 mm of its text.
TABLE1_POINTS_M: tuple[float, ...] = (0.09, 0.12, 0.15, 0.18, 0.21, 0.24, 0.27, 0.29, 0.30)
#: Table II contact points [m].
TABLE2_POINTS_M: tuple[float, ...] = tuple(x / 1e3 for x in paper.TABLE2_X_MM)
#: Push past first contact for Table I (rigid servo; statics: F ≈ 3 EI Δθ / x_c²) [°].
TABLE1_PUSH_DEG = 3.0
#: Push past first contact in the experiments (paper V) [°].
EXPERIMENT_PUSH_DEG = paper.HEADLINES["push_deg"]
#: Impact threshold of every run, the paper's γ [N·m].
THRESHOLD_NM = paper.HEADLINES["threshold_nm"]
#: Fig. 4 contact point [m].
FIG4_POINT_M = 0.24
#: Fig. 6 contact points [m] (four of Table II's, spread over the grasp zone).
FIG6_POINTS_M: tuple[float, ...] = (0.14, 0.20, 0.24, 0.28)
#: Fig. 5 contact point [m].
FIG5_POINT_M = 0.24
#: The noise seed whose Fig. 5 and Fig. 6 runs are kept for the figures.
FIGURE_SEED = 0
#: Motor step between the positions of Fig. 4 [°].
FIG4_STEP_DEG = 1.0
#: Hold time per motor position in Fig. 4 [s].
FIG4_HOLD_S = 1.5
#: Duration of each motor step in Fig. 4 [s].
FIG4_STEP_S = 0.3
#: λ = x_c / L range of the paper's frequency statement.
FREQUENCY_LAMBDA_RANGE: tuple[float, float] = (0.3, 1.0)
#: Number of λ samples of the ω1 curve of the frequency figure.
FREQUENCY_CURVE_POINTS = 120
#: Amplitude of the free motions of the threshold check [°].
FREE_MOTION_AMPLITUDE_DEG = 25.0
#: The last part of a hold over which the filtered noise is measured [s].
NOISE_WINDOW_S = 1.0
#: Offset levels of the sensitivity study [N·m] (full run only).
SENSITIVITY_OFFSETS_NM: tuple[float, ...] = (0.0, 1e-4, 3e-4, 1e-3)


@dataclass(frozen=True)
class ExperimentNoise:
    """The experiment-like sensor model (gauge values in N·m).

    The paper gives no noise figure for its gauges; these are our assumption (the report's
    sensor-model section): an INA125-class amplifier, a 12-bit ADC over the full scale,
    calibration residual offsets of about one ADC step, the prototype's encoder and a small
    IMU. ``encoder_quantisation`` is 1.0 (on) or 0.0, a number as in ``metrics.json``.
    """

    gauge_noise_std_nm: float = 5e-4
    gauge_offset_std_nm: float = 1e-4
    gauge_adc_step_nm: float = 1e-4
    gauge_full_scale_nm: float = 0.2
    imu_noise_std_deg: float = 0.05
    encoder_quantisation: float = 1.0


#: The experiment-like sensor model of every noisy run.
NOISE = ExperimentNoise()


@dataclass(frozen=True)
class RunPlan:
    """What a run computes; ``quick`` shrinks the sweeps, never the model.

    Attributes
    ----------
    quick : bool
    n_elements : int
        FE elements (120 in both runs, as the paper's Adams model).
    seeds : int
        Noise seeds of the experiment-like grasps.
    fig4_steps : int
        Motor positions (1°, 2°, …) in Fig. 4.
    free_rates_rad_s, free_attitudes_deg : tuple
        Free motions used to check the 0.01 N·m threshold against the paper's rule.
    sensitivity_seeds : int
        Seeds per offset level of the sensitivity study (0 = skipped).
    """

    quick: bool
    n_elements: int = 120
    seeds: int = 20
    fig4_steps: int = 5
    free_rates_rad_s: tuple[float, ...] = (0.5, 1.0, 2.0)
    free_attitudes_deg: tuple[float, ...] = (0.0, -30.0, 30.0)
    sensitivity_seeds: int = 5

    @classmethod
    def make(cls, quick: bool) -> RunPlan:
        """The full plan, or the quick one (fewer seeds, steps, free motions; no sweep)."""
        if not quick:
            return cls(quick=False)
        return cls(
            quick=True,
            seeds=3,
            fig4_steps=3,
            free_rates_rad_s=(1.0, 2.0),
            free_attitudes_deg=(0.0,),
            sensitivity_seeds=0,
        )

    @property
    def n_free_motions(self) -> int:
        """Free motions of the threshold check (opening and closing at each rate, attitude)."""
        return 2 * len(self.free_rates_rad_s) * len(self.free_attitudes_deg)

    def n_simulations(self) -> int:
        """Number of FE runs (for the progress bar)."""
        n = len(TABLE1_POINTS_M) + 1 + self.n_free_motions
        n += self.seeds * len(TABLE2_POINTS_M)
        n += self.sensitivity_seeds * len(TABLE2_POINTS_M) * len(SENSITIVITY_OFFSETS_NM)
        return n


class GraspRun(NamedTuple):
    """A simulated grasp and the pipeline's run on it (kept for the figures)."""

    sim: SimulationResult
    result: PipelineResult


# --------------------------------------------------------------------------- helpers
def _sim_params(
    n_elements: int, rigid: bool, sensors: SensorModel | None = None
) -> SimulationParams:
    return SimulationParams(
        n_elements=n_elements,
        servo=ServoParams(rigid=rigid),
        sensors=sensors if sensors is not None else SensorModel(),
    )


def experiment_sensors(seed: int, offset_std_nm: float | None = None) -> SensorModel:
    """The experiment-like :class:`~beaksense.sim.sensors.SensorModel` of one seed.

    Gauge offsets are drawn once per seed (N(0, σ_o²) per gauge, from a generator seeded
    with ``seed``), as a calibration residual that stays for the whole grasp.

    Parameters
    ----------
    seed : int
        Noise seed.
    offset_std_nm : float, optional
        σ_o of the offsets [N·m] (default: :data:`NOISE`'s).
    """
    sigma_o = NOISE.gauge_offset_std_nm if offset_std_nm is None else offset_std_nm
    rng = np.random.default_rng(10_000 + seed)
    o1, o2 = (float(v) for v in rng.normal(0.0, 1.0, 2) * sigma_o)
    common = {
        "noise_std_nm": NOISE.gauge_noise_std_nm,
        "adc_step_nm": NOISE.gauge_adc_step_nm,
        "full_scale_nm": NOISE.gauge_full_scale_nm,
    }
    return SensorModel(
        gauge1=GaugeModel(offset_nm=o1, **common),
        gauge2=GaugeModel(offset_nm=o2, **common),
        encoder_quantisation=bool(NOISE.encoder_quantisation),
        imu_noise_std_rad=math.radians(NOISE.imu_noise_std_deg),
        seed=seed,
    )


def _experiment_config(cfg: SensorConfig) -> SensorConfig:
    """``cfg`` with the paper's impact threshold."""
    return cfg.with_values(estimator__impact_threshold_nm=THRESHOLD_NM)


def _max_abs(values: Sequence[float]) -> float | None:
    return max(abs(v) for v in values) if values else None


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
        est["x_grav"], est["f_grav"] = 1e3 * ev.contact_point_m, ev.force_n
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
        else 1e3 * detection_delay_s(ev, sim.first_contact_time_s),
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
    model = BeakModel(cfg, _sim_params(plan.n_elements, rigid=True))
    push = math.radians(TABLE1_PUSH_DEG)
    rows = []
    for x_c in TABLE1_POINTS_M:
        progress.step("Table I")
        rows.append(_table1_row(cfg, model, x_c, push))
    ok = [r for r in rows if r.x_grav_mm is not None]
    x_err = [abs(r.x_grav_err_mm) for r in ok]
    columns = paper.TABLE1.values()
    return Table1Result(
        push_deg=TABLE1_PUSH_DEG,
        servo="rigid",
        noise="off",
        rows=rows,
        n_valid=len(ok),
        max_abs_x_err_mm=max(x_err),
        max_abs_f_err_n=max([abs(r.f_grav_err_n) for r in ok]),
        max_abs_f_err_pct=max([abs(r.f_grav_err_pct) for r in ok]),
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
    model = BeakModel(cfg, _sim_params(plan.n_elements, rigid=True))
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
    xs = [h.x_grav_mm for h in ok]
    forces = [h.f_true_n for h in ok]
    return Fig4Result(
        x_mm=x_mm,
        holds=holds,
        x_spread_mm=max(xs) - min(xs),
        max_abs_x_err_mm=max([abs(x - x_mm) for x in xs]),
        max_abs_f_err_pct=max([100 * abs(h.f_grav_n / h.f_true_n - 1) for h in ok]),
        f_min_n=min(forces),
        f_max_n=max(forces),
        k0_x_mean_mm=float(np.mean([h.x_k0_mm for h in ok])),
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
                model = BeakModel(
                    cfg, _sim_params(plan.n_elements, False, experiment_sensors(seed))
                )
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


# --------------------------------------------------------------------------- experiments
def grasp_record(cfg: SensorConfig, sim: SimulationResult, res: PipelineResult) -> GraspRecord:
    """One experiment-like grasp: detection, settled estimate, errors, delays.

    The grasp's event is the first one detected at or after the true first contact (one
    sample of slack); an earlier event is a false alarm.
    """
    x_c = sim.contact_point_m
    f_true = sim.final_force_n
    first = sim.first_contact_index
    base = {
        "x_mm": 1e3 * x_c,
        "f_true_n": f_true,
        "n_events": len(res.events),
        "false_alarm": any(e.impact_index < first - 1 for e in res.events),
    }
    ev = next((e for e in res.events if e.impact_index >= first - 1), None)
    if ev is None:
        return GraspRecord(**base, detected=False, valid=False)
    delay = detection_delay_s(ev, sim.first_contact_time_s)
    estimate = {}
    if ev.valid:
        estimate = {
            "x_est_mm": 1e3 * ev.contact_point_m,
            "f_est_n": ev.force_n,
            "x_err_mm": 1e3 * (ev.contact_point_m - x_c),
            "f_err_n": ev.force_n - f_true,
            "f_err_pct": 100 * (ev.force_n / f_true - 1),
            "n_valid_estimates": ev.n_valid_estimates,
        }
    deflection = sim.recording.extras["true_tip_deflection_m"]
    return GraspRecord(
        **base,
        detected=True,
        valid=ev.valid,
        detection_delay_ms=1e3 * delay,
        detection_delay_samples=round(delay / cfg.estimator.sample_period_s, 6),
        **estimate,
        delays_s=convergence_delays(cfg, res, ev.impact_index, x_c, f_true),
        max_tip_deflection_pct_l=100 * float(np.max(np.abs(deflection))) / cfg.length_m,
    )


def _seed_summary(seed: int, row: Sequence[GraspRecord]) -> SeedSummary:
    ok = [g for g in row if g.valid]
    xe = [abs(g.x_err_mm) for g in ok]
    return SeedSummary(
        seed=seed,
        n_valid=len(ok),
        n_detected=sum(g.detected for g in row),
        n_false_alarms=sum(g.false_alarm for g in row),
        max_abs_x_err_mm=max(xe) if xe else None,
        mean_abs_x_err_mm=float(np.mean(xe)) if xe else None,
        max_abs_f_err_n=_max_abs([g.f_err_n for g in ok]),
        max_abs_f_err_pct=_max_abs([g.f_err_pct for g in ok]),
    )


def _point_summary(x_c: float, col: Sequence[GraspRecord]) -> PointSummary:
    """One Table II contact point over the seeds (``col[0]``: the figure seed's grasp)."""
    ok = [g for g in col if g.valid]
    p = paper.table2_at(1e3 * x_c)
    return PointSummary(
        x_mm=1e3 * x_c,
        f_true_n=col[0].f_true_n,
        x_est_mm=Stats.of(g.x_est_mm for g in ok),
        abs_x_err_mm=Stats.of(abs(g.x_err_mm) for g in ok),
        f_est_n=Stats.of(g.f_est_n for g in ok),
        abs_f_err_n=Stats.of(abs(g.f_err_n) for g in ok),
        detection_delay_ms=Stats.of(g.detection_delay_ms for g in col),
        max_tip_deflection_pct_l=col[0].max_tip_deflection_pct_l,
        seed0=col[0],
        paper=PaperTable2Values(
            x_est_mm=p.x_est_mm,
            x_err_mm=abs(p.x_est_mm - p.x_mm),
            f_true_n=p.f_n,
            f_est_n=p.f_est_n,
            f_err_n=round(abs(p.f_est_n - p.f_n), 6),
        ),
    )


def _delay_stats(key: str, delays: Sequence[ConvergenceDelays | None]) -> Stats:
    """Statistics of one delay over grasps (a grasp without delays counts as None)."""
    return Stats.of([None if d is None else getattr(d, key) for d in delays])


def _fig6_rows(figure_row: Sequence[GraspRecord]) -> list[Fig6Row]:
    """The Fig. 6 contact points of the figure seed's grasps (looked up by contact point)."""
    rows = []
    for x_c in FIG6_POINTS_M:
        g = figure_row[TABLE2_POINTS_M.index(x_c)]
        rows.append(Fig6Row(1e3 * x_c, g.f_true_n, g.delays_s))
    return rows


def _detection_fields(grasps: Sequence[GraspRecord]) -> dict[str, Any]:
    """The :class:`ExperimentsResult` fields on detection, over every grasp."""
    return {
        "n_valid": sum([g.valid for g in grasps]),
        "n_detected": sum([g.detected for g in grasps]),
        "n_false_alarms": sum([g.false_alarm for g in grasps]),
        "n_multi_event": sum([g.n_events > 1 for g in grasps]),
        "detection_delay_ms": Stats.of([g.detection_delay_ms for g in grasps]),
    }


def _spread_over_seeds_fields(per_seed: Sequence[SeedSummary]) -> dict[str, Any]:
    """The :class:`ExperimentsResult` fields spreading each seed's errors over the seeds."""
    return {
        "max_abs_x_err_mm": Stats.of([s.max_abs_x_err_mm for s in per_seed]),
        "mean_abs_x_err_mm": Stats.of([s.mean_abs_x_err_mm for s in per_seed]),
        "max_abs_f_err_n": Stats.of([s.max_abs_f_err_n for s in per_seed]),
        "max_abs_f_err_pct": Stats.of([s.max_abs_f_err_pct for s in per_seed]),
    }


def _worst_fields(grasps: Sequence[GraspRecord], length_mm: float) -> dict[str, Any]:
    """The :class:`ExperimentsResult` fields of the worst grasp (errors of valid ones)."""
    ok = [g for g in grasps if g.valid]
    x_err = [abs(g.x_err_mm) for g in ok]
    return {
        "worst_abs_x_err_mm": max(x_err),
        "worst_abs_x_err_pct_l": 100 * max(x_err) / length_mm,
        "worst_abs_f_err_n": max([abs(g.f_err_n) for g in ok]),
        "worst_abs_f_err_pct": max([abs(g.f_err_pct) for g in ok]),
        "max_tip_deflection_pct_l": max([g.max_tip_deflection_pct_l for g in grasps]),
    }


def _delay_fields(grasps: Sequence[GraspRecord], fig6: Sequence[Fig6Row]) -> dict[str, Any]:
    """The :class:`ExperimentsResult` fields on convergence (Fig. 6 positions, all grasps)."""
    delays = [g.delays_s for g in grasps]
    return {
        "fig6": list(fig6),
        "fig6_delay_both_s": _delay_stats("filtered_both", [r.delays for r in fig6]),
        "fig6_delay_x_s": _delay_stats("filtered_x", [r.delays for r in fig6]),
        "delay_filtered_both_s": _delay_stats("filtered_both", delays),
        "delay_filtered_x_s": _delay_stats("filtered_x", delays),
        "delay_pipeline_both_s": _delay_stats("pipeline_both", delays),
    }


def _experiments_result(
    c: SensorConfig, plan: RunPlan, grasps: list[list[GraspRecord]], stiffness_nm_rad: float
) -> ExperimentsResult:
    """Aggregate the grasps (``grasps[seed][point]``) into Table II and Fig. 6 metrics."""
    per_seed = [_seed_summary(seed, row) for seed, row in enumerate(grasps)]
    columns = [[row[i] for row in grasps] for i in range(len(TABLE2_POINTS_M))]
    all_rows = [g for row in grasps for g in row]
    return ExperimentsResult(
        seeds=plan.seeds,
        points_mm=[1e3 * x for x in TABLE2_POINTS_M],
        push_deg=EXPERIMENT_PUSH_DEG,
        servo_stiffness_nm_rad=stiffness_nm_rad,
        threshold_nm=THRESHOLD_NM,
        grasps=len(TABLE2_POINTS_M) * plan.seeds,
        **_detection_fields(all_rows),
        per_seed=per_seed,
        points=[_point_summary(x, col) for x, col in zip(TABLE2_POINTS_M, columns, strict=True)],
        **_spread_over_seeds_fields(per_seed),
        **_worst_fields(all_rows, 1e3 * c.length_m),
        **_delay_fields(all_rows, _fig6_rows(grasps[FIGURE_SEED])),
        paper_mean_abs_x_err_mm=float(
            np.mean([abs(p.x_est_mm - p.x_mm) for p in paper.TABLE2.values()])
        ),
    )


def run_experiments(
    cfg: SensorConfig, plan: RunPlan, progress: ProgressBar
) -> tuple[ExperimentsResult, dict[float, GraspRun]]:
    """Table II / Figs. 5–7: experiment-like grasps over seeds.

    Returns
    -------
    result : ExperimentsResult
    kept : dict
        The :data:`FIGURE_SEED` runs at the Fig. 5 and Fig. 6 contact points [m].
    """
    c = _experiment_config(cfg)
    push = math.radians(EXPERIMENT_PUSH_DEG)
    figure_points = {*FIG6_POINTS_M, FIG5_POINT_M}
    grasps: list[list[GraspRecord]] = []
    kept: dict[float, GraspRun] = {}
    stiffness = math.nan
    for seed in range(plan.seeds):
        model = BeakModel(c, _sim_params(plan.n_elements, False, experiment_sensors(seed)))
        stiffness = model.params.servo.stiffness_nm_rad
        row = []
        for x_c in TABLE2_POINTS_M:
            progress.step(f"Table II seed {seed + 1}/{plan.seeds}")
            sim = simulate_grasp(c, x_c, push, model=model)
            res = run_batch(c, sim.recording, threshold_nm=THRESHOLD_NM)
            row.append(grasp_record(c, sim, res))
            if seed == FIGURE_SEED and x_c in figure_points:
                kept[x_c] = GraspRun(sim, res)
        grasps.append(row)
    return _experiments_result(c, plan, grasps, stiffness), kept


def run_sensitivity(cfg: SensorConfig, plan: RunPlan, progress: ProgressBar) -> SensitivityResult:
    """Max and mean |x_c error| against the gauge offset σ (white noise as :data:`NOISE`)."""
    if plan.sensitivity_seeds == 0:
        return SensitivityResult(skipped=True, levels=[])
    c = _experiment_config(cfg)
    push = math.radians(EXPERIMENT_PUSH_DEG)
    levels = []
    for sigma in SENSITIVITY_OFFSETS_NM:
        max_x, mean_x, max_f = [], [], []
        for s in range(plan.sensitivity_seeds):
            seed = 1000 + s
            model = BeakModel(
                c, _sim_params(plan.n_elements, False, experiment_sensors(seed, sigma))
            )
            errs, ferrs = [], []
            for x_c in TABLE2_POINTS_M:
                progress.step(f"sensitivity {sigma:.0e} N·m")
                sim = simulate_grasp(c, x_c, push, model=model)
                res = run_batch(c, sim.recording, threshold_nm=THRESHOLD_NM)
                g = grasp_record(c, sim, res)
                if g.valid:
                    errs.append(abs(g.x_err_mm))
                    ferrs.append(abs(g.f_err_n))
            max_x.append(max(errs))
            mean_x.append(float(np.mean(errs)))
            max_f.append(max(ferrs))
        levels.append(
            SensitivityLevel(
                offset_std_nm=sigma,
                max_abs_x_err_mm=Stats.of(max_x),
                mean_abs_x_err_mm=Stats.of(mean_x),
                max_abs_f_err_n=Stats.of(max_f),
            )
        )
    return SensitivityResult(skipped=False, seeds=plan.sensitivity_seeds, levels=levels)


def noise_metrics(cfg: SensorConfig, kept: dict[float, GraspRun]) -> NoiseResult:
    """Measured raw and filtered noise on the Fig. 5 run (the last second of its hold)."""
    sim, res = kept[FIG5_POINT_M]
    rec = sim.recording
    rest = rec.t < GraspManoeuvre().pre_hold_s - 1e-9
    late = rec.t > rec.t[-1] - NOISE_WINDOW_S  # the end of the hold: filter settled
    wc, T = cfg.estimator.cutoff_rad_s, cfg.estimator.sample_period_s
    a = math.exp(-wc * T)
    truth = rec.extras["true_gamma1"][late]
    return NoiseResult(
        **asdict(NOISE),
        raw_gamma1_std_hold_nm=float(np.std(rec.gamma1[late] - truth)),
        filtered_gamma1_std_hold_nm=float(np.std(res.gamma1_filtered_nm[late] - truth)),
        white_noise_filter_ratio=math.sqrt((1 - a) / (1 + a)),
        rest_samples=int(rest.sum()),
        adc_bits_over_full_scale=math.log2(2 * NOISE.gauge_full_scale_nm / NOISE.gauge_adc_step_nm),
        offset_force_error_std_n=math.sqrt(2) * NOISE.gauge_offset_std_nm / cfg.gauges.x2_m,
        fig5_detection_delay_ms=1e3 * detection_delay_s(res.events[0], sim.first_contact_time_s)
        if res.events
        else None,
    )


def run_meta(cfg: SensorConfig, plan: RunPlan, out_dir: str | Path) -> Meta:
    """The run's :class:`~beaksense.report.results.Meta` (without its wall time)."""
    from beaksense import __version__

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
    "FIG4_POINT_M",
    "FIG5_POINT_M",
    "FIG6_POINTS_M",
    "NOISE",
    "TABLE1_POINTS_M",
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
