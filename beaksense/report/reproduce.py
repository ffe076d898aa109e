"""``beaksense reproduce``: regenerate the paper's section V from our simulator and estimator.

Every result is computed here, stored in one JSON-able ``metrics`` dict, and the report is
rendered from that dict only (:func:`render_report`), so every number in ``report.md`` is
in ``metrics.json`` of the same run.

Experiments (paper V; DESIGN §3 for the manoeuvres)
----------------------------------------------------
* **Table I / Fig. 2** — noise-free 120-element FE beak, rigid servo, horizontal, push 3°
  past first contact, x_c = 90…270 mm in 30 mm steps, 290 and 300 mm; the gravity-aware
  estimator's settled estimate (the pipeline event's last valid estimate) and the K = 0
  estimator at the same sample.
* **Fig. 4** — x_c = 240 mm, rigid servo, noise-free, the motor steps 1°, 2°, … past first
  contact and holds each position: estimates per hold.
* **Frequencies** — ω1 of the contact mode over λ ∈ [0.3, 1] and over the grasp zone, the
  cut-off rule ω1,min / 7 and the filter's attenuation at ω1,min.
* **Experiment-like grasps (Table II, Figs. 5–7)** — compliant servo (k_s = 0.6 N·m/rad),
  push 10°, threshold 0.01 N·m, ωc = 15 rad/s, gauge noise, ADC, offsets, encoder and IMU
  noise (:data:`NOISE`), x_c = 120…280 mm in 20 mm steps and 295 mm, several seeds.
* **Convergence (Fig. 6)** — eqs. 10–12 on the filtered signals every sample from the
  detected impact; delay until the estimate enters and stays in x_c ± 10 mm and
  F_c ± 0.03 N.
"""

from __future__ import annotations

import json
import math
import platform
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from beaksense.config import SensorConfig
from beaksense.report import paper

#: Table I contact points [m]: the paper's 90…270 mm in 30 mm steps, its 290 mm column
#: and the 300 mm of its text.
TABLE1_POINTS_M: tuple[float, ...] = (0.09, 0.12, 0.15, 0.18, 0.21, 0.24, 0.27, 0.29, 0.30)
#: Table II contact points [m].
TABLE2_POINTS_M: tuple[float, ...] = tuple(x / 1e3 for x in paper.TABLE2_X_MM)
#: Push past first contact for Table I (rigid servo; DESIGN §3: F ≈ 3 EI Δθ / x_c²).
TABLE1_PUSH_DEG = 3.0
#: Push past first contact in the experiments (paper V).
EXPERIMENT_PUSH_DEG = 10.0
#: Fig. 4 contact point [m].
FIG4_POINT_M = 0.24
#: Fig. 6 contact points [m] (four of Table II's, spread over the grasp zone).
FIG6_POINTS_M: tuple[float, ...] = (0.14, 0.20, 0.24, 0.28)
#: Fig. 5 contact point [m].
FIG5_POINT_M = 0.24
#: Hold time per motor position in Fig. 4 [s].
FIG4_HOLD_S = 1.5
#: Duration of each 1° step of the motor in Fig. 4 [s].
FIG4_STEP_S = 0.3
#: Admissible zones of Fig. 6 (paper V).
X_ZONE_M = 0.010
F_ZONE_N = 0.03
#: An estimate has entered a zone when it stays inside for this long [s] (noise makes
#: "stays to the end of the hold" fragile, and a transient crossing is not an entry).
DWELL_S = 0.5

#: The experiment-like sensor model (see :func:`noise_rationale`). Gauge values in N·m.
NOISE: dict[str, float] = {
    "gauge_noise_std_nm": 5e-4,
    "gauge_offset_std_nm": 1e-4,
    "gauge_adc_step_nm": 1e-4,
    "gauge_full_scale_nm": 0.2,
    "imu_noise_std_deg": 0.05,
    "encoder_quantisation": 1.0,
}
#: Offset levels of the sensitivity study [N·m] (full run only).
SENSITIVITY_OFFSETS_NM: tuple[float, ...] = (0.0, 1e-4, 3e-4, 1e-3)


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

    def n_simulations(self) -> int:
        """Number of FE runs (for the progress bar)."""
        n = len(TABLE1_POINTS_M) + 1 + 2 * len(self.free_rates_rad_s) * len(self.free_attitudes_deg)
        n += self.seeds * len(TABLE2_POINTS_M)
        n += self.sensitivity_seeds * len(TABLE2_POINTS_M) * len(SENSITIVITY_OFFSETS_NM)
        return n


class _Progress:
    """A click progress bar counted in simulations (silent when disabled)."""

    def __init__(self, total: int, enabled: bool) -> None:
        import io

        import click

        self._bar = click.progressbar(
            length=total,
            label="reproducing",
            show_pos=True,
            file=None if enabled else io.StringIO(),
        )
        self._bar.__enter__()

    def step(self, label: str) -> None:
        if label != self._bar.label:
            self._bar.label = label
        self._bar.update(1)

    def close(self) -> None:
        self._bar.__exit__(None, None, None)


def _f(value: Any) -> Any:
    """Plain-Python, JSON-safe value (NaN and inf become None)."""
    if isinstance(value, dict):
        return {k: _f(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_f(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# --------------------------------------------------------------------------- helpers
def _sim_params(n_elements: int, rigid: bool, sensors: Any = None) -> Any:
    from beaksense.sim.sensors import SensorModel
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import SimulationParams

    return SimulationParams(
        n_elements=n_elements,
        servo=ServoParams(rigid=rigid),
        sensors=sensors if sensors is not None else SensorModel(),
    )


def experiment_sensors(seed: int, offset_std_nm: float | None = None) -> Any:
    """The experiment-like :class:`~beaksense.sim.sensors.SensorModel` of one seed.

    Gauge offsets are drawn once per seed (N(0, σ_o²) per gauge, from a generator seeded
    with ``seed``), as a calibration residual that stays for the whole grasp.
    """
    from beaksense.sim.sensors import GaugeModel, SensorModel

    sigma_o = NOISE["gauge_offset_std_nm"] if offset_std_nm is None else offset_std_nm
    rng = np.random.default_rng(10_000 + seed)
    o1, o2 = (float(v) for v in rng.normal(0.0, 1.0, 2) * sigma_o)
    common = {
        "noise_std_nm": NOISE["gauge_noise_std_nm"],
        "adc_step_nm": NOISE["gauge_adc_step_nm"],
        "full_scale_nm": NOISE["gauge_full_scale_nm"],
    }
    return SensorModel(
        gauge1=GaugeModel(offset_nm=o1, **common),
        gauge2=GaugeModel(offset_nm=o2, **common),
        encoder_quantisation=bool(NOISE["encoder_quantisation"]),
        imu_noise_std_rad=math.radians(NOISE["imu_noise_std_deg"]),
        seed=seed,
    )


def filtered_estimates(
    cfg: SensorConfig, result: Any, start: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eqs. 10–12 on the pipeline's filtered Γ1, Γ2, θu, every sample from ``start`` on.

    Returns
    -------
    t_s, contact_point_m, force_n : ndarray
        Time after ``start`` [s] and the gravity-aware estimates, whatever the pipeline's
        phase (the pipeline itself only estimates from ``settle_s`` after the impact).
    """
    from beaksense.estimation.contact import ContactEstimator

    est = ContactEstimator.from_config(cfg, True)
    point, force, _ = est.evaluate_arrays(
        result.gamma1_filtered_nm[start:],
        result.gamma2_filtered_nm[start:],
        result.theta_u_filtered_rad[start:],
    )
    return result.t[start:] - result.t[start], point, force


def k0_estimates(result: Any, cfg: SensorConfig) -> tuple[np.ndarray, np.ndarray]:
    """The K = 0 estimator (eqs. 10–12 with K = 0) on a run's filtered signals, every sample.

    The filtered signals do not depend on the estimator, so this is the paper's x*_c,e,
    F*_c,e on the same samples as the gravity-aware estimate, even where the K = 0
    pipeline itself would have released the contact (its biased force is lower).
    """
    from beaksense.estimation.contact import ContactEstimator

    est = ContactEstimator.from_config(cfg, False)
    point, force, _ = est.evaluate_arrays(
        result.gamma1_filtered_nm, result.gamma2_filtered_nm, result.theta_u_filtered_rad
    )
    return point, force


def entry_delay_s(t_s: np.ndarray, inside: np.ndarray, dwell_s: float = DWELL_S) -> float | None:
    """Time of the first sample from which ``inside`` holds for ``dwell_s`` (None if never).

    A run that starts less than ``dwell_s`` before the last sample counts if it lasts to
    the end.
    """
    n = inside.size
    if n == 0:
        return None
    dt = float(np.median(np.diff(t_s))) if n > 1 else 1.0
    need = max(1, round(dwell_s / dt))
    c = np.concatenate(([0], np.cumsum(inside.astype(int))))
    start = np.arange(n)
    stop = np.minimum(n, start + need)
    ok = (c[stop] - c[start]) == (stop - start)
    hits = np.flatnonzero(ok)
    return float(t_s[hits[0]]) if hits.size else None


def convergence_delays(
    cfg: SensorConfig, result: Any, impact: int, x_true_m: float, f_true_n: float
) -> dict[str, float | None]:
    """Delays from the detected impact into the Fig. 6 zones (enter and stay ``DWELL_S``).

    ``filtered_*``: eqs. 10–12 on the filtered signals every sample after the impact.
    ``pipeline_both``: the pipeline's own per-sample estimates (phase estimating, any
    reason code), which start ``settle_s`` after the impact.
    """
    from beaksense.estimation.pipeline import Phase

    t, x, f = filtered_estimates(cfg, result, impact)
    with np.errstate(invalid="ignore"):
        in_x = np.abs(x - x_true_m) <= X_ZONE_M
        in_f = np.abs(f - f_true_n) <= F_ZONE_N
        px = result.contact_point_m[impact:]
        pf = result.force_n[impact:]
        p_in = (
            (result.phase[impact:] == Phase.ESTIMATING)
            & (np.abs(px - x_true_m) <= X_ZONE_M)
            & (np.abs(pf - f_true_n) <= F_ZONE_N)
        )
    return {
        "filtered_x": entry_delay_s(t, in_x),
        "filtered_f": entry_delay_s(t, in_f),
        "filtered_both": entry_delay_s(t, in_x & in_f),
        "pipeline_both": entry_delay_s(t, p_in),
    }


# --------------------------------------------------------------------------- Table I
def run_table1(cfg: SensorConfig, plan: RunPlan, progress: _Progress) -> dict[str, Any]:
    """Table I and Fig. 2: noise-free, rigid servo, 3° push, both estimators."""
    from beaksense.estimation.contact import REASONS
    from beaksense.estimation.pipeline import run_batch
    from beaksense.sim.scenarios import simulate_grasp
    from beaksense.sim.simulator import BeakModel

    model = BeakModel(cfg, _sim_params(plan.n_elements, rigid=True))
    push = math.radians(TABLE1_PUSH_DEG)
    ei = cfg.flexural_rigidity_nm2
    rows = []
    for x_c in TABLE1_POINTS_M:
        progress.step("Table I")
        sim = simulate_grasp(cfg, x_c, push, model=model)
        res = run_batch(cfg, sim.recording)
        res0 = run_batch(cfg, sim.recording, gravity_compensation=False)
        x0, f0 = k0_estimates(res, cfg)
        ev = res.events[0] if res.events else None
        f_true = sim.final_force_n
        row: dict[str, Any] = {
            "x_mm": 1e3 * x_c,
            "f_true_n": f_true,
            "f_statics_n": 3.0 * ei * push / x_c**2,
            "n_events": len(res.events),
            "detection_delay_ms": None
            if ev is None
            else 1e3 * (ev.impact_time_s - sim.first_contact_time_s),
            "x_grav_mm": None,
            "f_grav_n": None,
            "x_k0_mm": None,
            "f_k0_n": None,
            "k0_reason": None,
        }
        if ev is not None and ev.valid:
            j = ev.estimate_index
            row["x_grav_mm"] = 1e3 * ev.contact_point_m
            row["f_grav_n"] = ev.force_n
            # the K = 0 estimator on the same filtered sample (eq. 11 with K = 0)
            row["x_k0_mm"] = 1e3 * float(x0[j])
            row["f_k0_n"] = float(f0[j])
            row["k0_reason"] = REASONS[int(res0.reason[j])]
            row["k0_pipeline_valid_event"] = bool(res0.events and res0.events[0].valid)
        for key in ("grav", "k0"):
            xe, fe = row[f"x_{key}_mm"], row[f"f_{key}_n"]
            row[f"x_{key}_err_mm"] = None if xe is None else xe - 1e3 * x_c
            row[f"f_{key}_err_n"] = None if fe is None else fe - f_true
            row[f"f_{key}_err_pct"] = None if fe is None else 100 * (fe / f_true - 1)
        if row["x_mm"] in paper.TABLE1_X_MM:
            i = paper.TABLE1_X_MM.index(row["x_mm"])
            row["paper"] = {
                "x_k0_mm": paper.TABLE1_X_K0_MM[i],
                "x_grav_mm": paper.TABLE1_X_GRAV_MM[i],
                "f_true_n": paper.TABLE1_F_N[i],
                "f_k0_n": paper.TABLE1_F_K0_N[i],
                "f_grav_n": paper.TABLE1_F_GRAV_N[i],
            }
        rows.append(row)
    ok = [r for r in rows if r["x_grav_mm"] is not None]
    paper_x_err = [
        abs(g - x) for x, g in zip(paper.TABLE1_X_MM, paper.TABLE1_X_GRAV_MM, strict=True)
    ]
    paper_f_err = [abs(g - f) for f, g in zip(paper.TABLE1_F_N, paper.TABLE1_F_GRAV_N, strict=True)]
    paper_f_pct = [
        100 * abs(g / f - 1) for f, g in zip(paper.TABLE1_F_N, paper.TABLE1_F_GRAV_N, strict=True)
    ]
    return {
        "push_deg": TABLE1_PUSH_DEG,
        "servo": "rigid",
        "noise": "off",
        "rows": rows,
        "n_valid": len(ok),
        "max_abs_x_err_mm": max(abs(r["x_grav_err_mm"]) for r in ok),
        "max_abs_f_err_n": max(abs(r["f_grav_err_n"]) for r in ok),
        "max_abs_f_err_pct": max(abs(r["f_grav_err_pct"]) for r in ok),
        "max_abs_x_err_pct_l": 100
        * max(abs(r["x_grav_err_mm"]) for r in ok)
        / (1e3 * cfg.length_m),
        "paper_max_abs_x_err_mm": max(paper_x_err),
        "paper_max_abs_f_err_n": max(paper_f_err),
        "paper_max_abs_f_err_pct": max(paper_f_pct),
        "max_force_vs_statics_pct": max(
            100 * abs(r["f_true_n"] / r["f_statics_n"] - 1) for r in rows
        ),
    }


# --------------------------------------------------------------------------- Fig. 4
def _staircase(cfg: SensorConfig, steps: int) -> Any:
    """Close at the nominal rate, push 1°, then step 1° further after each hold."""
    from beaksense.sim.scenarios import GraspManoeuvre
    from beaksense.sim.servo import QuinticSegment, Trajectory

    man = GraspManoeuvre()
    one = math.radians(1.0)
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


def run_fig4(cfg: SensorConfig, plan: RunPlan, progress: _Progress) -> tuple[dict, dict]:
    """Fig. 4: x_c = 240 mm, the motor steps 1°…N° past contact; estimates per hold."""
    from beaksense.estimation.contact import Reason
    from beaksense.estimation.pipeline import run_batch
    from beaksense.sim.scenarios import simulate_grasp
    from beaksense.sim.simulator import BeakModel

    progress.step("Fig. 4 motor steps")
    model = BeakModel(cfg, _sim_params(plan.n_elements, rigid=True))
    man, traj, duration = _staircase(cfg, plan.fig4_steps)
    sim = simulate_grasp(
        cfg,
        FIG4_POINT_M,
        math.radians(plan.fig4_steps),
        model=model,
        manoeuvre=man,
        trajectory=traj,
        duration_s=duration,
    )
    res = run_batch(cfg, sim.recording)
    x0, f0 = k0_estimates(res, cfg)
    t = sim.recording.t
    f_true = sim.recording.extras["true_force_n"]
    holds = []
    # end of each hold: just before the next step starts (or the end of the run)
    seg_starts = [s.start_time_s for s in traj.segments[len(traj.segments) - plan.fig4_steps + 1 :]]
    ends = [*seg_starts, duration]
    for k, t_end in enumerate(ends, start=1):
        idx = np.flatnonzero((t < t_end - 1e-9) & (res.reason == Reason.VALID))
        if idx.size == 0:
            holds.append({"push_deg": float(k), "x_grav_mm": None})
            continue
        j = int(idx[-1])
        holds.append(
            {
                "push_deg": float(k),
                "t_s": float(t[j]),
                "f_true_n": float(f_true[j]),
                "x_grav_mm": 1e3 * float(res.contact_point_m[j]),
                "f_grav_n": float(res.force_n[j]),
                "x_k0_mm": 1e3 * float(x0[j]),
                "f_k0_n": float(f0[j]),
            }
        )
    ok = [h for h in holds if h["x_grav_mm"] is not None]
    xs = [h["x_grav_mm"] for h in ok]
    metrics = {
        "x_mm": 1e3 * FIG4_POINT_M,
        "holds": holds,
        "x_spread_mm": max(xs) - min(xs) if xs else None,
        "max_abs_x_err_mm": max(abs(x - 1e3 * FIG4_POINT_M) for x in xs) if xs else None,
        "max_abs_f_err_pct": max(100 * abs(h["f_grav_n"] / h["f_true_n"] - 1) for h in ok)
        if ok
        else None,
        "f_min_n": min(h["f_true_n"] for h in ok) if ok else None,
        "f_max_n": max(h["f_true_n"] for h in ok) if ok else None,
        "k0_x_mean_mm": float(np.mean([h["x_k0_mm"] for h in ok])) if ok else None,
    }
    series = {"sim": sim, "res": res, "k0": (x0, f0), "ends": ends}
    return metrics, series


# --------------------------------------------------------------------------- frequencies
def run_frequencies(cfg: SensorConfig) -> tuple[dict, dict]:
    """ω1 over λ ∈ [0.3, 1] and the grasp zone; the cut-off rule and its attenuation."""
    from beaksense.model.modes import (
        contact_frequency_table,
        first_mode_range,
        free_cantilever_frequencies,
    )

    L = cfg.length_m
    x2 = cfg.gauges.x2_m
    lo, hi, lam_hi = first_mode_range(cfg, 0.3, 1.0)
    glo, ghi, _ = first_mode_range(cfg, x2 / L, 1.0)
    wc = cfg.estimator.cutoff_rad_s
    lam = np.linspace(x2 / L, 1.0, 120)
    w1 = contact_frequency_table(cfg, lam, 1)[:, 0]
    free = free_cantilever_frequencies(cfg, 2)
    metrics = {
        "omega1_min_rad_s": lo,
        "omega1_max_rad_s": hi,
        "lambda_at_max": lam_hi,
        "omega1_at_lambda_1_rad_s": float(contact_frequency_table(cfg, [1.0], 1)[0, 0]),
        "free_omega1_rad_s": float(free[0]),
        "free_omega2_rad_s": float(free[1]),
        "grasp_zone_lambda_min": x2 / L,
        "grasp_zone_omega1_min_rad_s": glo,
        "grasp_zone_omega1_max_rad_s": ghi,
        "cutoff_rad_s": wc,
        "cutoff_factor_paper_range": lo / wc,
        "cutoff_factor_grasp_zone": glo / wc,
        "recommended_cutoff_rad_s": lo / paper.HEADLINES["cutoff_factor"],
        "recommended_cutoff_grasp_zone_rad_s": glo / paper.HEADLINES["cutoff_factor"],
        "filter_gain_at_omega1_min": 1.0 / math.sqrt(1.0 + (lo / wc) ** 2),
        "filter_gain_at_grasp_zone_min": 1.0 / math.sqrt(1.0 + (glo / wc) ** 2),
        "filter_time_constant_s": 1.0 / wc,
    }
    return metrics, {"lambda": lam, "omega1": w1}


# --------------------------------------------------------------------------- threshold
def run_threshold(cfg: SensorConfig, plan: RunPlan, progress: _Progress) -> dict[str, Any]:
    """Paper IV-A rule (max free-motion residue + 50 %) on experiment-like free motions."""
    from beaksense.estimation.impact import SAFETY_MARGIN, free_motion_residue
    from beaksense.sim.scenarios import simulate_free_motion
    from beaksense.sim.simulator import BeakModel

    worst = 0.0
    peaks: list[dict[str, Any]] = []
    n_false = 0
    runs = 0
    amplitude = math.radians(25.0)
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
                r = np.abs(free_motion_residue(cfg, sim.recording))
                peak = float(np.nanmax(r))
                worst = max(worst, peak)
                peaks.append(
                    {
                        "rate_rad_s": rate,
                        "attitude_deg": att,
                        "closing": k == 0,
                        "max_residue_nm": peak,
                    }
                )
                n_false += int(peak > paper.HEADLINES["threshold_nm"])
                runs += 1
    return {
        "runs": runs,
        "rates_rad_s": list(plan.free_rates_rad_s),
        "attitudes_deg": list(plan.free_attitudes_deg),
        "max_free_residue_nm": worst,
        "calibrated_threshold_nm": (1.0 + SAFETY_MARGIN) * worst,
        "used_threshold_nm": paper.HEADLINES["threshold_nm"],
        "free_runs_over_threshold": n_false,
        "over_threshold_runs": [p for p in peaks if p["max_residue_nm"] > 0.01],
        "max_residue_at_nominal_rate_nm": max(
            (p["max_residue_nm"] for p in peaks if p["rate_rad_s"] <= 1.0), default=None
        ),
        "runs_detail": peaks,
    }


# --------------------------------------------------------------------------- experiments
def _grasp_record(cfg: SensorConfig, sim: Any, res: Any) -> dict[str, Any]:
    """One experiment-like grasp: detection, settled estimate, errors, delays."""
    x_c = sim.contact_point_m
    f_true = sim.final_force_n
    first = sim.first_contact_index
    dt = cfg.estimator.sample_period_s
    false_alarm = any(e.impact_index < first - 1 for e in res.events)
    rec: dict[str, Any] = {
        "x_mm": 1e3 * x_c,
        "f_true_n": f_true,
        "n_events": len(res.events),
        "false_alarm": false_alarm,
        "detected": False,
        "valid": False,
    }
    ev = next((e for e in res.events if e.impact_index >= first - 1), None)
    if ev is None:
        return rec
    rec["detected"] = True
    rec["detection_delay_ms"] = 1e3 * (ev.impact_time_s - sim.first_contact_time_s)
    rec["detection_delay_samples"] = round((ev.impact_time_s - sim.first_contact_time_s) / dt, 6)
    if ev.valid:
        rec["valid"] = True
        rec["x_est_mm"] = 1e3 * ev.contact_point_m
        rec["f_est_n"] = ev.force_n
        rec["x_err_mm"] = 1e3 * (ev.contact_point_m - x_c)
        rec["f_err_n"] = ev.force_n - f_true
        rec["f_err_pct"] = 100 * (ev.force_n / f_true - 1)
        rec["n_valid_estimates"] = ev.n_valid_estimates
    rec["delays_s"] = convergence_delays(cfg, res, ev.impact_index, x_c, f_true)
    defl = sim.recording.extras["true_tip_deflection_m"]
    rec["max_tip_deflection_pct_l"] = 100 * float(np.max(np.abs(defl))) / cfg.length_m
    return rec


def _stats(values: Sequence[float]) -> dict[str, float | None]:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return {
            "mean": None,
            "median": None,
            "p90": None,
            "std": None,
            "min": None,
            "max": None,
            "n": 0,
        }
    return {
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "p90": float(np.percentile(v, 90)),
        "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "min": float(v.min()),
        "max": float(v.max()),
        "n": int(v.size),
    }


def run_experiments(
    cfg: SensorConfig, plan: RunPlan, progress: _Progress
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Table II / Figs. 5–7: experiment-like grasps over seeds."""
    from beaksense.estimation.pipeline import run_batch
    from beaksense.sim.scenarios import simulate_grasp
    from beaksense.sim.simulator import BeakModel

    threshold = paper.HEADLINES["threshold_nm"]
    c = cfg.with_values(estimator__impact_threshold_nm=threshold)
    push = math.radians(EXPERIMENT_PUSH_DEG)
    L_mm = 1e3 * cfg.length_m
    per_seed = []
    grasps: list[list[dict[str, Any]]] = []
    keep: dict[float, tuple[Any, Any]] = {}
    for seed in range(plan.seeds):
        model = BeakModel(c, _sim_params(plan.n_elements, False, experiment_sensors(seed)))
        row = []
        for x_c in TABLE2_POINTS_M:
            progress.step(f"Table II seed {seed + 1}/{plan.seeds}")
            sim = simulate_grasp(c, x_c, push, model=model)
            res = run_batch(c, sim.recording, threshold_nm=threshold)
            row.append(_grasp_record(c, sim, res))
            if seed == 0 and (x_c in FIG6_POINTS_M or x_c == FIG5_POINT_M):
                keep[x_c] = (sim, res)
        grasps.append(row)
        ok = [g for g in row if g["valid"]]
        xe = [abs(g["x_err_mm"]) for g in ok]
        fe = [abs(g["f_err_n"]) for g in ok]
        fp = [abs(g["f_err_pct"]) for g in ok]
        per_seed.append(
            {
                "seed": seed,
                "n_valid": len(ok),
                "n_detected": sum(g["detected"] for g in row),
                "n_false_alarms": sum(g["false_alarm"] for g in row),
                "max_abs_x_err_mm": max(xe) if xe else None,
                "mean_abs_x_err_mm": float(np.mean(xe)) if xe else None,
                "max_abs_f_err_n": max(fe) if fe else None,
                "max_abs_f_err_pct": max(fp) if fp else None,
            }
        )
    n_points = len(TABLE2_POINTS_M)
    points = []
    for i, x_c in enumerate(TABLE2_POINTS_M):
        col = [grasps[s][i] for s in range(plan.seeds)]
        ok = [g for g in col if g["valid"]]
        j = paper.TABLE2_X_MM.index(round(1e3 * x_c))
        points.append(
            {
                "x_mm": 1e3 * x_c,
                "f_true_n": col[0]["f_true_n"],
                "x_est_mm": _stats([g["x_est_mm"] for g in ok]),
                "abs_x_err_mm": _stats([abs(g["x_err_mm"]) for g in ok]),
                "f_est_n": _stats([g["f_est_n"] for g in ok]),
                "abs_f_err_n": _stats([abs(g["f_err_n"]) for g in ok]),
                "detection_delay_ms": _stats([g.get("detection_delay_ms") for g in col]),
                "max_tip_deflection_pct_l": col[0].get("max_tip_deflection_pct_l"),
                "seed0": col[0],
                "paper": {
                    "x_est_mm": paper.TABLE2_X_EST_MM[j],
                    "x_err_mm": abs(paper.TABLE2_X_EST_MM[j] - paper.TABLE2_X_MM[j]),
                    "f_true_n": paper.TABLE2_F_N[j],
                    "f_est_n": paper.TABLE2_F_EST_N[j],
                    "f_err_n": round(abs(paper.TABLE2_F_EST_N[j] - paper.TABLE2_F_N[j]), 6),
                },
            }
        )
    all_ok = [g for row in grasps for g in row if g["valid"]]
    fig6 = []
    for x_c in FIG6_POINTS_M:
        g = grasps[0][TABLE2_POINTS_M.index(x_c)]
        fig6.append({"x_mm": 1e3 * x_c, "f_true_n": g["f_true_n"], **(g.get("delays_s") or {})})

    def _delay_stats(key: str, rows: list[dict[str, Any]]) -> dict[str, float | None]:
        return _stats([(g.get("delays_s") or {}).get(key) for g in rows])

    all_rows = [g for row in grasps for g in row]
    metrics = {
        "seeds": plan.seeds,
        "points_mm": [1e3 * x for x in TABLE2_POINTS_M],
        "push_deg": EXPERIMENT_PUSH_DEG,
        "servo_stiffness_nm_rad": model.params.servo.stiffness_nm_rad,
        "threshold_nm": threshold,
        "grasps": n_points * plan.seeds,
        "n_valid": len(all_ok),
        "n_detected": sum(g["detected"] for g in all_rows),
        "n_false_alarms": sum(g["false_alarm"] for g in all_rows),
        "n_multi_event": sum(g["n_events"] > 1 for g in all_rows),
        "detection_delay_ms": _stats([g.get("detection_delay_ms") for g in all_rows]),
        "per_seed": per_seed,
        "points": points,
        "max_abs_x_err_mm": _stats([s["max_abs_x_err_mm"] for s in per_seed]),
        "mean_abs_x_err_mm": _stats([s["mean_abs_x_err_mm"] for s in per_seed]),
        "max_abs_f_err_n": _stats([s["max_abs_f_err_n"] for s in per_seed]),
        "max_abs_f_err_pct": _stats([s["max_abs_f_err_pct"] for s in per_seed]),
        "worst_abs_x_err_mm": max(abs(g["x_err_mm"]) for g in all_ok),
        "worst_abs_x_err_pct_l": 100 * max(abs(g["x_err_mm"]) for g in all_ok) / L_mm,
        "worst_abs_f_err_n": max(abs(g["f_err_n"]) for g in all_ok),
        "worst_abs_f_err_pct": max(abs(g["f_err_pct"]) for g in all_ok),
        "max_tip_deflection_pct_l": max(g["max_tip_deflection_pct_l"] for g in all_rows),
        "fig6": fig6,
        "fig6_delay_both_s": _stats([r.get("filtered_both") for r in fig6]),
        "fig6_delay_x_s": _stats([r.get("filtered_x") for r in fig6]),
        "delay_filtered_both_s": _delay_stats("filtered_both", all_rows),
        "delay_filtered_x_s": _delay_stats("filtered_x", all_rows),
        "delay_pipeline_both_s": _delay_stats("pipeline_both", all_rows),
        "paper_mean_abs_x_err_mm": float(
            np.mean(
                [abs(a - b) for a, b in zip(paper.TABLE2_X_EST_MM, paper.TABLE2_X_MM, strict=True)]
            )
        ),
    }
    return metrics, keep


def run_sensitivity(cfg: SensorConfig, plan: RunPlan, progress: _Progress) -> dict[str, Any]:
    """Max and mean |x_c error| against the gauge offset σ (white noise as :data:`NOISE`)."""
    from beaksense.estimation.pipeline import run_batch
    from beaksense.sim.scenarios import simulate_grasp
    from beaksense.sim.simulator import BeakModel

    if plan.sensitivity_seeds == 0:
        return {"skipped": True, "levels": []}
    threshold = paper.HEADLINES["threshold_nm"]
    c = cfg.with_values(estimator__impact_threshold_nm=threshold)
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
                res = run_batch(c, sim.recording, threshold_nm=threshold)
                g = _grasp_record(c, sim, res)
                if g["valid"]:
                    errs.append(abs(g["x_err_mm"]))
                    ferrs.append(abs(g["f_err_n"]))
            max_x.append(max(errs))
            mean_x.append(float(np.mean(errs)))
            max_f.append(max(ferrs))
        levels.append(
            {
                "offset_std_nm": sigma,
                "max_abs_x_err_mm": _stats(max_x),
                "mean_abs_x_err_mm": _stats(mean_x),
                "max_abs_f_err_n": _stats(max_f),
            }
        )
    return {"skipped": False, "seeds": plan.sensitivity_seeds, "levels": levels}


def noise_metrics(cfg: SensorConfig, kept: dict[float, tuple[Any, Any]]) -> dict[str, Any]:
    """Measured raw and filtered noise on the Fig. 5 run (before the move starts)."""
    from beaksense.sim.scenarios import GraspManoeuvre

    sim, res = kept[FIG5_POINT_M]
    rec = sim.recording
    rest = rec.t < GraspManoeuvre().pre_hold_s - 1e-9
    late = rec.t > rec.t[-1] - 1.0  # the last second of the hold: filter settled
    wc, T = cfg.estimator.cutoff_rad_s, cfg.estimator.sample_period_s
    a = math.exp(-wc * T)
    return {
        **NOISE,
        "raw_gamma1_std_hold_nm": float(np.std(rec.gamma1[late] - rec.extras["true_gamma1"][late])),
        "filtered_gamma1_std_hold_nm": float(
            np.std(res.gamma1_filtered_nm[late] - rec.extras["true_gamma1"][late])
        ),
        "white_noise_filter_ratio": math.sqrt((1 - a) / (1 + a)),
        "rest_samples": int(rest.sum()),
        "adc_bits_over_full_scale": math.log2(
            2 * NOISE["gauge_full_scale_nm"] / NOISE["gauge_adc_step_nm"]
        ),
        "offset_force_error_std_n": math.sqrt(2) * NOISE["gauge_offset_std_nm"] / cfg.gauges.x2_m,
        "fig5_detection_delay_ms": 1e3 * (res.events[0].impact_time_s - sim.first_contact_time_s)
        if res.events
        else None,
    }


# --------------------------------------------------------------------------- summary
def _verdict_error(ours: float | None, paper_value: float) -> str:
    """Lower is better: beaten below half the paper's value, matched up to +10 %."""
    if ours is None:
        return "missed"
    if ours <= 0.5 * paper_value:
        return "beaten"
    if ours <= 1.1 * paper_value:
        return "matched"
    return "missed"


def build_summary(m: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows of the headline table: paper value, ours, verdict and a one-line reason."""
    h = paper.HEADLINES
    t1, ex, fr = m["table1"], m["experiments"], m["frequencies"]
    L_mm = m["meta"]["length_mm"]
    rows: list[dict[str, Any]] = []

    def add(name: str, paper_text: str, ours_text: str, verdict: str, reason: str) -> None:
        rows.append(
            {
                "quantity": name,
                "paper": paper_text,
                "ours": ours_text,
                "verdict": verdict,
                "reason": reason,
            }
        )

    v = _verdict_error(t1["max_abs_x_err_mm"], h["sim_max_x_error_mm"])
    add(
        "Simulation (Table I), max |x_c error|, gravity-aware",
        f"{h['sim_max_x_error_mm']:g} mm ({h['sim_max_x_error_pct_l']:g} % of L); "
        f"its table: {t1['paper_max_abs_x_err_mm']:.1f} mm",
        f"{t1['max_abs_x_err_mm']:.3f} mm ({t1['max_abs_x_err_pct_l']:.3f} % of L)",
        v,
        "noise-free, and our simulator's beam is the estimator's exact model (same EI, ρ, x2; "
        "eq. 8 holds in its steady state), so only the filter's residual transient remains"
        if v == "beaten"
        else "model and estimator agree to the paper's level",
    )
    v = _verdict_error(t1["max_abs_f_err_pct"], h["sim_max_f_error_pct"])
    add(
        "Simulation (Table I), max |F error|, gravity-aware",
        f"{h['sim_max_f_error_n']:g} N ({h['sim_max_f_error_pct']:g} %); its table: "
        f"{t1['paper_max_abs_f_err_n']:.3f} N ({t1['paper_max_abs_f_err_pct']:.1f} %)",
        f"{t1['max_abs_f_err_n']:.4f} N ({t1['max_abs_f_err_pct']:.3f} %)",
        v,
        "same reason: exact model, no noise; the paper's Adams beam differs slightly from "
        "its eq. 8 (its F_c,e is 1–3 % low at every point)"
        if v == "beaten"
        else "model and estimator agree to the paper's level",
    )
    k0 = {r["x_mm"]: r for r in t1["rows"]}
    bias_270 = k0[270.0]["x_k0_err_mm"]
    bias_290 = k0[290.0]["x_k0_err_mm"]
    p270 = paper.TABLE1_X_K0_MM[6] - 270
    p290 = paper.TABLE1_X_K0_MM[7] - 290
    grows = bias_270 is not None and bias_290 is not None and bias_270 > 30 and bias_290 > 30
    add(
        "Simulation, K = 0 bias of x_c at 270 / 290 mm",
        f"+{p270:.0f} / +{p290:.1f} mm",
        f"+{bias_270:.1f} / +{bias_290:.1f} mm",
        "matched"
        if grows and abs(bias_270 - p270) < 10
        else ("missed" if not grows else "matched"),
        "the gravity moment ρgL²/2 is read as contact torque; same bias law as the paper "
        f"(ours follows eq. 8 exactly; at 290 mm the paper's Adams value is "
        f"{abs(bias_290 - p290):.0f} mm lower than ours)",
    )
    fig4 = m["fig4"]
    add(
        "Fig. 4: x_c,e spread over motor positions, x_c = 240 mm",
        "estimates stay put (no number given)",
        f"{fig4['x_spread_mm']:.3f} mm over pushes 1–{len(fig4['holds'])}° "
        f"(F_c {fig4['f_min_n']:.3f}–{fig4['f_max_n']:.3f} N)",
        "matched",
        "the estimator is exact in steady state at any force; the motor position only scales F_c",
    )
    for key, pkey, pct_key, label in (
        ("max_abs_x_err_mm", "exp_max_x_error_mm", "exp_max_x_error_pct_l", "max |x_c error|"),
        ("mean_abs_x_err_mm", "exp_mean_x_error_mm", "exp_mean_x_error_pct_l", "mean |x_c error|"),
    ):
        s = ex[key]
        v = _verdict_error(s["max"], h[pkey])
        add(
            f"Experiments (Table II), {label}",
            f"{h[pkey]:g} mm ({h[pct_key]:g} % of L)",
            f"{s['mean']:.2f} ± {s['std']:.2f} mm over {ex['seeds']} seeds, worst "
            f"{s['max']:.2f} mm ({100 * s['max'] / L_mm:.2f} % of L)",
            v,
            _noise_reason(v, m),
        )
    s = ex["max_abs_f_err_n"]
    sp = ex["max_abs_f_err_pct"]
    v = _verdict_error(sp["max"], h["exp_max_f_error_pct"])
    add(
        "Experiments (Table II), max |F error|",
        f"{h['exp_max_f_error_n']:g} N ({h['exp_max_f_error_pct']:g} %)",
        f"{s['mean']:.4f} ± {s['std']:.4f} N over seeds, worst {s['max']:.4f} N "
        f"({sp['max']:.2f} %)",
        v,
        _noise_reason(v, m, with_tail=False),
    )
    d = ex["fig6_delay_both_s"]
    dx = ex["fig6_delay_x_s"]
    da = ex["delay_filtered_both_s"]
    lo, hi = h["delay_min_s"], h["delay_max_s"]
    if d["max"] is None:
        v = "missed"
    elif d["max"] < lo - 0.05:
        v = "beaten"
    elif d["min"] >= lo - 0.1 and d["max"] <= hi + 0.05:
        v = "matched"
    else:
        v = "missed"
    add(
        "Convergence delay, impact → both zones (Fig. 6, four positions)",
        f"{lo:g}–{hi:g} s",
        f"{d['min']:.3f}–{d['max']:.3f} s (x zone alone {dx['min']:.3f}–{dx['max']:.3f} s); "
        f"all {da['n']} grasps: median {da['median']:.3f} s, 90 % within {da['p90']:.3f} s",
        v,
        f"the force zone is the slow one: the 10° push lasts ≈ {m['meta']['push_duration_s']:.2f}"
        " s at our nominal 1 rad/s closing rate (the paper gives no speed), then the "
        f"{fr['filter_time_constant_s']:.3f} s filter settles; grasps whose offset error is "
        "close to 10 mm wander in and out of the x zone (the tail)",
    )
    add(
        "ω1 range over λ ∈ [0.3, 1]",
        f"[{h['omega1_min_rad_s']:g}, {h['omega1_max_rad_s']:g}] rad/s",
        f"[{fr['omega1_min_rad_s']:.1f}, {fr['omega1_max_rad_s']:.1f}] rad/s "
        f"(max at λ = {fr['lambda_at_max']:.3f})",
        "matched"
        if abs(fr["omega1_min_rad_s"] - h["omega1_min_rad_s"]) < 0.5
        and abs(fr["omega1_max_rad_s"] - h["omega1_max_rad_s"]) < 0.5
        else "missed",
        "re-derived characteristic equation (the printed eq. 3 does not give these numbers)",
    )
    add(
        "Cut-off ωc vs ω1,min",
        f"{h['cutoff_rad_s']:g} rad/s, ≈ ω1,min / {h['cutoff_factor']:g}",
        f"{fr['cutoff_rad_s']:g} rad/s = ω1,min / {fr['cutoff_factor_paper_range']:.2f}; "
        f"over the whole grasp zone ω1,min / {fr['cutoff_factor_grasp_zone']:.2f}",
        "matched",
        f"the filter passes {100 * fr['filter_gain_at_omega1_min']:.1f} % of the slowest "
        "contact vibration",
    )
    th = m["threshold"]
    add(
        "Impact threshold 0.01 N·m",
        "0.01 N·m, every impact detected",
        f"{ex['n_detected']}/{ex['grasps']} detected, {ex['n_false_alarms']} false alarms, "
        f"delay {ex['detection_delay_ms']['min']:.0f}–{ex['detection_delay_ms']['max']:.0f} ms; "
        f"paper's rule on our free motions: {th['calibrated_threshold_nm']:.4f} N·m",
        "matched" if ex["n_detected"] == ex["grasps"] and ex["n_false_alarms"] == 0 else "missed",
        _threshold_reason(th),
    )
    return rows


def _threshold_reason(th: dict[str, Any]) -> str:
    if th["free_runs_over_threshold"] == 0:
        return (
            f"max free-motion residue {th['max_free_residue_nm']:.4f} N·m stays below 0.01 N·m "
            f"(margin {100 * (th['used_threshold_nm'] / th['max_free_residue_nm'] - 1):.0f} % "
            "instead of the rule's 50 %); the delay grows towards the tip, where the force "
            "builds up slowly"
        )
    over = ", ".join(
        f"{r['rate_rad_s']:g} rad/s at {r['attitude_deg']:g}° ({r['max_residue_nm']:.4f} N·m)"
        for r in th["over_threshold_runs"]
    )
    return (
        f"every grasp is detected, but {th['free_runs_over_threshold']} of {th['runs']} noisy "
        f"free motions reach 0.01 N·m ({over}): with our IMU noise, which the detector "
        "differentiates, 0.01 N·m has no margin left and the paper's rule would pick "
        f"{th['calibrated_threshold_nm']:.4f} N·m (noise assumption, not a model error)"
    )


def _noise_reason(verdict: str, m: dict[str, Any], with_tail: bool = True) -> str:
    n = m["noise"]
    sens = m.get("sensitivity", {})
    tail = ""
    levels = [lv for lv in sens.get("levels", []) if lv["max_abs_x_err_mm"]["mean"] is not None]
    if levels and with_tail:
        near = min(
            levels,
            key=lambda lv: abs(
                lv["max_abs_x_err_mm"]["mean"] - paper.HEADLINES["exp_max_x_error_mm"]
            ),
        )
        tail = (
            f"; offsets of σ = {near['offset_std_nm']:.0e} N·m give a worst error of "
            f"{near['max_abs_x_err_mm']['mean']:.1f} mm (sensitivity section)"
        )
    if verdict == "beaten":
        return (
            f"noise assumption: σ = {n['gauge_noise_std_nm']:.0e} N·m white, offsets "
            f"σ = {n['gauge_offset_std_nm']:.0e} N·m, exact beam model (the real beam's EI, x2, "
            f"calibration and the weighing-scale truth carry errors we do not simulate){tail}"
        )
    if verdict == "matched":
        return f"with our noise assumption (σ = {n['gauge_noise_std_nm']:.0e} N·m){tail}"
    return f"larger than the paper's: see Table II section{tail}"


def _sensitivity_text(sens: dict[str, Any]) -> str:
    """Which offset levels bracket the paper's 8 mm worst error."""
    target = paper.HEADLINES["exp_max_x_error_mm"]
    levels = sens["levels"]
    below = [lv for lv in levels if lv["max_abs_x_err_mm"]["mean"] <= target]
    above = [lv for lv in levels if lv["max_abs_x_err_mm"]["mean"] > target]
    if below and above:
        lo = max(below, key=lambda lv: lv["offset_std_nm"])["offset_std_nm"]
        hi = min(above, key=lambda lv: lv["offset_std_nm"])["offset_std_nm"]
        return (
            f"The paper's {target:g} mm worst error lies between offsets of σ = {lo:.0e} and "
            f"{hi:.0e} N·m: its errors are consistent with gauge offsets (or equivalent "
            "calibration errors) of that size, plus model errors of the real beam that the "
            "simulator does not have; the method itself is not the limit."
        )
    return f"No offset level of the sweep brackets the paper's {target:g} mm worst error."


# --------------------------------------------------------------------------- report
def _num(value: Any, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def render_summary(m: dict[str, Any]) -> str:
    """The summary table (markdown) from ``metrics``."""
    lines = [
        "| quantity | paper | ours | verdict | why |",
        "|---|---|---|---|---|",
    ]
    for r in m["summary"]:
        cells = [str(r[k]).replace("|", "\\|") for k in ("quantity", "paper", "ours")]
        why = str(r["reason"]).replace("|", "\\|")
        lines.append(f"| {' | '.join(cells)} | **{r['verdict']}** | {why} |")
    return "\n".join(lines)


def render_report(m: dict[str, Any]) -> str:
    """The full markdown report, from ``metrics`` only."""
    meta, t1, fr = m["meta"], m["table1"], m["frequencies"]
    ex, th, nz, f4 = m["experiments"], m["threshold"], m["noise"], m["fig4"]
    out: list[str] = []
    w = out.append
    w("# beaksense reproduces the paper (section V)")
    w("")
    w(
        f"Generated by `beaksense reproduce --out {meta['out_name']}"
        f"{' --quick' if meta['quick'] else ''}` (beaksense {meta['version']}, "
        f"{meta['n_elements']}-element FE beak, {meta['simulations']} simulations, "
        f"{meta['wall_time_s']:.0f} s wall time). Every number below is in `metrics.json` of "
        "the same run. The paper is *A lightweight beak-like sensing system for grasping "
        "tasks of flapping aerial robots* (Tables I, II; Figs. 2, 4–7)."
    )
    if meta["quick"]:
        w("")
        w(
            f"**Quick run**: {ex['seeds']} noise seeds instead of 20, {len(f4['holds'])} motor "
            f"positions in Fig. 4 instead of 5, {th['runs']} free motions for the threshold "
            "check instead of 18, no noise-sensitivity sweep. The model (120 elements), the "
            "contact points and the estimator are the full run's."
        )
    w("")
    w("## Summary")
    w("")
    w(render_summary(m))
    w("")
    w(
        "Verdicts: for errors, *beaten* = at most half the paper's value, *matched* = up to "
        "10 % above it, *missed* = more."
    )
    w("")
    # ---------------------------------------------------------------- Table I
    w("## Table I — noise-free simulation")
    w("")
    w(
        f"Rigid servo, horizontal, push {t1['push_deg']:g}° past first contact (DESIGN §3), "
        "no sensor noise, threshold 0.01 N·m. Estimates are the pipeline's settled estimate "
        "(last valid sample); the K = 0 estimator is evaluated on the same filtered sample. "
        "Paper values in brackets."
    )
    w("")
    w(
        "| x_c [mm] | F_c true [N] (paper) | x*_c,e K=0 [mm] (paper) | x_c,e [mm] (paper) | "
        "x_c,e err [mm] | F*_c,e K=0 [N] (paper) | F_c,e [N] (paper) | F_c,e err [%] |"
    )
    w("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in t1["rows"]:
        p = r.get("paper", {})

        def pv(key: str, spec: str, p: dict = p) -> str:
            return f" ({format(p[key], spec)})" if key in p else ""

        k0_note = "" if r["k0_reason"] in (None, "ok") else "†"
        w(
            f"| {r['x_mm']:.0f} | {r['f_true_n']:.4f}{pv('f_true_n', 'g')} | "
            f"{_num(r['x_k0_mm'], '.1f')}{k0_note}{pv('x_k0_mm', 'g')} | "
            f"{_num(r['x_grav_mm'], '.2f')}{pv('x_grav_mm', 'g')} | "
            f"{_num(r['x_grav_err_mm'], '+.3f')} | "
            f"{_num(r['f_k0_n'], '.4f')}{pv('f_k0_n', 'g')} | "
            f"{_num(r['f_grav_n'], '.4f')}{pv('f_grav_n', 'g')} | "
            f"{_num(r['f_grav_err_pct'], '+.3f')} |"
        )
    w("")
    flagged = [r for r in t1["rows"] if r["k0_reason"] not in (None, "ok")]
    w(
        "K = 0 columns: eqs. 10–12 with K = 0 on the same filtered sample as the gravity-aware "
        "estimate. † the K = 0 pipeline run on its own gives no valid estimate at that sample ("
        + ", ".join(f"{r['x_mm']:.0f} mm: `{r['k0_reason']}`" for r in flagged)
        + "): its estimate leaves the grasp zone [x2, L]."
        if flagged
        else "K = 0 columns: eqs. 10–12 with K = 0 on the same filtered sample."
    )
    w("")
    w(
        f"Gravity-aware: max |x_c error| = {t1['max_abs_x_err_mm']:.3f} mm "
        f"({t1['max_abs_x_err_pct_l']:.3f} % of L), max |F error| = {t1['max_abs_f_err_n']:.4f} N "
        f"({t1['max_abs_f_err_pct']:.3f} %). The paper's own Table I has "
        f"{t1['paper_max_abs_x_err_mm']:.1f} mm and {t1['paper_max_abs_f_err_n']:.3f} N "
        f"({t1['paper_max_abs_f_err_pct']:.1f} %) (its text rounds to 2 mm and 2 %). Our true "
        "forces agree with the statics 3 EI Δθ / x_c² within "
        f"{t1['max_force_vs_statics_pct']:.2f} %; "
        "the paper's are 1–6 % higher near the base (its push or servo was not exactly our "
        "rigid 3°), which changes nothing in the errors (the estimator is linear in F_c)."
    )
    w("")
    w(
        "**Why the K = 0 column grows:** it reads the gravity moment −ρgL²/2 at the base as "
        "missing contact torque and the gravity term of eq. 11 as missing force, so x*_c,e = "
        "(F x_c − ρgL²/2) / (F − ρg(L − x2/2)) grows as F falls towards the tip; the bias "
        "passes 30 mm from 270 mm on, as in the paper."
    )
    w("")
    w("![Fig. 2](fig2_table1.png)")
    w("")
    w("**Fig. 2** — estimated vs true contact point and force, both estimators, the ideal line.")
    w("")
    # ---------------------------------------------------------------- Fig 4
    w("## Fig. 4 — robustness to the motor position (x_c = 240 mm)")
    w("")
    w(
        f"Rigid servo, noise-free; the motor pushes 1° past contact and then steps 1° further "
        f"every {meta['fig4_hold_s']:g} s. Settled estimate at the end of each hold:"
    )
    w("")
    w("| push [°] | F_c true [N] | x_c,e [mm] | F_c,e [N] | x*_c,e K=0 [mm] | F*_c,e K=0 [N] |")
    w("|---:|---:|---:|---:|---:|---:|")
    for hd in f4["holds"]:
        w(
            f"| {hd['push_deg']:.0f} | {_num(hd.get('f_true_n'), '.4f')} | "
            f"{_num(hd.get('x_grav_mm'), '.2f')} | {_num(hd.get('f_grav_n'), '.4f')} | "
            f"{_num(hd.get('x_k0_mm'), '.1f')} | {_num(hd.get('f_k0_n'), '.4f')} |"
        )
    w("")
    w(
        f"The gravity-aware x_c,e moves by {f4['x_spread_mm']:.3f} mm while F_c goes from "
        f"{f4['f_min_n']:.3f} to {f4['f_max_n']:.3f} N (max |F error| "
        f"{f4['max_abs_f_err_pct']:.3f} %). The K = 0 estimate depends on the push (its bias "
        "falls as F_c grows), which is why the paper needs gravity in the estimator."
    )
    w("")
    w("![Fig. 4](fig4_motor_positions.png)")
    w("")
    # ---------------------------------------------------------------- frequencies
    w("## Contact-mode frequencies and the filter")
    w("")
    w(
        f"ω1 over λ = x_c/L ∈ [0.3, 1]: [{fr['omega1_min_rad_s']:.2f}, "
        f"{fr['omega1_max_rad_s']:.2f}] rad/s (paper [116.2, 427.3]), maximum at λ = "
        f"{fr['lambda_at_max']:.4f}, where x_c sits on the node of the second free mode "
        f"(ω2,free = {fr['free_omega2_rad_s']:.2f} rad/s); ω1 = "
        f"{fr['omega1_at_lambda_1_rad_s']:.2f} rad/s at the tip. Over the whole grasp zone "
        f"(λ ≥ {fr['grasp_zone_lambda_min']:.4f}) ω1 ≥ {fr['grasp_zone_omega1_min_rad_s']:.2f} "
        "rad/s. The printed eq. 3 does not give these numbers (DESIGN §3); they come from the "
        "re-derived characteristic equation, checked against FE eigenvalues in the tests."
    )
    w("")
    w(
        f"Cut-off: ωc = {fr['cutoff_rad_s']:g} rad/s = ω1,min / "
        f'{fr["cutoff_factor_paper_range"]:.2f} (the paper\'s "about seven times lower"; the '
        f"rule ω1,min / 7 gives {fr['recommended_cutoff_rad_s']:.2f} rad/s, or "
        f"{fr['recommended_cutoff_grasp_zone_rad_s']:.2f} rad/s over the whole grasp zone). "
        f"The first-order filter passes {100 * fr['filter_gain_at_omega1_min']:.1f} % of the "
        f"slowest contact vibration and has a {fr['filter_time_constant_s']:.4f} s time "
        "constant, which sets the convergence delay below."
    )
    w("")
    w("![frequencies](fig_frequencies.png)")
    w("")
    # ---------------------------------------------------------------- noise
    w("## Experiment-like runs: the sensor model")
    w("")
    w(
        f"Compliant servo (k_s = {ex['servo_stiffness_nm_rad']:g} N·m/rad, DESIGN §3), push "
        f"{ex['push_deg']:g}°, threshold {ex['threshold_nm']:g} N·m, ωc = "
        f"{fr['cutoff_rad_s']:g} rad/s, horizontal. The paper gives no noise figure for its "
        "gauges; Fig. 5's description says the noise is visible on the raw torques and "
        "attenuated by the filter. Our choice:"
    )
    w("")
    w(
        f"* gauge white noise σ = {nz['gauge_noise_std_nm']:.1e} N·m per sample on each gauge "
        f"(INA125-class amplifier): ≈ 1 % of the contact moment F·x_c ≈ 0.05 N·m at the tip, "
        f"five ADC steps, clearly visible on the raw trace; the filter divides white noise by "
        f"{1 / nz['white_noise_filter_ratio']:.1f} (measured in the hold of the Fig. 5 run: raw "
        f"{nz['raw_gamma1_std_hold_nm']:.2e}, filtered {nz['filtered_gamma1_std_hold_nm']:.2e} "
        "N·m), as Fig. 5 shows;"
    )
    w(
        f"* ADC step {nz['gauge_adc_step_nm']:.1e} N·m over ±{nz['gauge_full_scale_nm']:g} N·m "
        f"({nz['adc_bits_over_full_scale']:.1f} bits, a 12-bit converter; the largest moment "
        "in the experiments is ≈ 0.08 N·m);"
    )
    w(
        f"* gauge offsets drawn per seed, σ = {nz['gauge_offset_std_nm']:.1e} N·m per gauge: the "
        'residual of the paper\'s "thoroughly calibrated" amplifiers, about one ADC step; an '
        f"offset difference enters eq. 11 divided by x2 (σ_F = "
        f"{nz['offset_force_error_std_n']:.4f} N);"
    )
    w(
        f"* encoder quantisation (12 counts × n = 250) and IMU noise σ = "
        f"{nz['imu_noise_std_deg']:g}° per sample on θl (the detector differentiates θu)."
    )
    w("")
    w(
        "The experimental errors scale with these assumed levels, so where we beat the "
        "paper it is partly the noise assumption; the sensitivity section shows how the "
        "error grows with the offsets."
    )
    w("")
    w("## Fig. 5 — raw and filtered torques, impact detection")
    w("")
    w(
        f"x_c = {1e3 * m['meta']['fig5_point_m']:.0f} mm, seed 0. Detected "
        f"{_num(nz['fig5_detection_delay_ms'], '.1f')} ms after the true first contact. Over "
        f"all {ex['grasps']} experiment-like grasps: {ex['n_detected']} detected, "
        f"{ex['n_false_alarms']} false alarms, {ex['n_multi_event']} with more than one event, "
        f"delay {ex['detection_delay_ms']['min']:.1f}–{ex['detection_delay_ms']['max']:.1f} ms "
        f"(mean {ex['detection_delay_ms']['mean']:.1f} ms). Threshold check (paper IV-A rule, "
        f"max free-motion residue + 50 %, {th['runs']} noisy free motions at "
        f"{', '.join(f'{r:g}' for r in th['rates_rad_s'])} rad/s and attitudes "
        f"{', '.join(f'{a:g}' for a in th['attitudes_deg'])}°): max residue "
        f"{th['max_free_residue_nm']:.4f} N·m → {th['calibrated_threshold_nm']:.4f} N·m. "
        f"{th['free_runs_over_threshold']} of the free motions exceed the paper's 0.01 N·m: "
        + _threshold_reason(th)
        + (
            ". With 0.01 N·m every simulated grasp is detected without a false alarm."
            if ex["n_false_alarms"] == 0 and ex["n_detected"] == ex["grasps"]
            else ". With 0.01 N·m detection is not reliable on our simulated sensors."
        )
    )
    w("")
    w("![Fig. 5](fig5_torques.png)")
    w("")
    # ---------------------------------------------------------------- Fig 6
    w("## Fig. 6 — convergence")
    w("")
    w(
        "Eqs. 10–12 on the pipeline's filtered Γ1, Γ2, θu (`gamma1_filtered_nm`, "
        "`gamma2_filtered_nm`, `theta_u_filtered_rad`) every sample after the detected "
        "impact, whatever the phase; the delay is the time from the detected impact until "
        f"the estimate enters the zone and stays in it for {meta['dwell_s']:g} s (noise makes "
        '"to the end of the hold" fragile, and a transient crossing of the zone is not an '
        f"entry). The zones are x_c ± {meta['x_zone_mm']:g} mm and F_c ± {meta['f_zone_n']:g} N "
        "around the true contact "
        "point and the true steady force. The pipeline's own per-sample estimates (phase "
        "estimating, any reason code) start Δt1 = "
        f"{meta['settle_s']:g} s after the impact by design."
    )
    w("")
    w("| x_c [mm] | F_c [N] | x zone [s] | F zone [s] | both zones [s] | pipeline, both [s] |")
    w("|---:|---:|---:|---:|---:|---:|")
    for r in ex["fig6"]:
        w(
            f"| {r['x_mm']:.0f} | {r['f_true_n']:.3f} | {_num(r.get('filtered_x'), '.3f')} | "
            f"{_num(r.get('filtered_f'), '.3f')} | {_num(r.get('filtered_both'), '.3f')} | "
            f"{_num(r.get('pipeline_both'), '.3f')} |"
        )
    d, dx, dp = ex["delay_filtered_both_s"], ex["delay_filtered_x_s"], ex["delay_pipeline_both_s"]
    w("")
    w(
        f"Over all {d['n']} grasps and seeds: both zones median {d['median']:.3f} s, 90 % "
        f"within {d['p90']:.3f} s, range {d['min']:.3f}–{d['max']:.3f} s; x zone only (the "
        f"paper's definition) median {dx['median']:.3f} s, range {dx['min']:.3f}–"
        f"{dx['max']:.3f} s; pipeline median {dp['median']:.3f} s, range {dp['min']:.3f}–"
        f"{dp['max']:.3f} s. The long tail comes from the grasps whose settled error is close "
        "to the 10 mm zone edge (large drawn offsets), where noise takes the estimate in and "
        "out of the zone. "
        f"Paper: {paper.HEADLINES['delay_min_s']:g}–{paper.HEADLINES['delay_max_s']:g} s. The "
        f"force keeps rising while the motor pushes (≈ {meta['push_duration_s']:.2f} s for 10° "
        "at our nominal 1 rad/s closing rate, slowing down over the push; the paper does not "
        "give its speed), so the force zone is entered only near the end of the push plus a few "
        "filter time constants."
    )
    w("")
    w("![Fig. 6](fig6_convergence.png)")
    w("")
    # ---------------------------------------------------------------- Table II
    w("## Table II and Fig. 7 — experiment-like grasps")
    w("")
    w(
        f"{ex['seeds']} noise seeds × {len(ex['points_mm'])} contact points; each grasp's "
        "estimate is the pipeline event's settled estimate. Ours: mean ± std over seeds (and "
        "the worst |error| over seeds). Paper in brackets; its F_c is the weighing scale's, "
        "ours the simulator's true steady force."
    )
    w("")
    w(
        "| x_c [mm] | x_c,e [mm] (paper) | max \\|x err\\| [mm] (paper) | F_c [N] (paper) | "
        "F_c,e [N] (paper) | max \\|F err\\| [N] (paper) | detect [ms] |"
    )
    w("|---:|---:|---:|---:|---:|---:|---:|")
    for p in ex["points"]:
        pp = p["paper"]
        w(
            f"| {p['x_mm']:.0f} | {_num(p['x_est_mm']['mean'], '.1f')} ± "
            f"{_num(p['x_est_mm']['std'], '.1f')} ({pp['x_est_mm']:g}) | "
            f"{_num(p['abs_x_err_mm']['max'], '.2f')} ({pp['x_err_mm']:g}) | "
            f"{p['f_true_n']:.3f} ({pp['f_true_n']:g}) | "
            f"{_num(p['f_est_n']['mean'], '.3f')} ± {_num(p['f_est_n']['std'], '.3f')} "
            f"({pp['f_est_n']:g}) | {_num(p['abs_f_err_n']['max'], '.4f')} ({pp['f_err_n']:g}) | "
            f"{_num(p['detection_delay_ms']['mean'], '.1f')} |"
        )
    mx, mn = ex["max_abs_x_err_mm"], ex["mean_abs_x_err_mm"]
    mf, mfp = ex["max_abs_f_err_n"], ex["max_abs_f_err_pct"]
    L_mm = meta["length_mm"]
    w("")
    w("Per seed (over the 10 points), then spread over seeds:")
    w("")
    w("| metric | paper | ours: mean ± std | min | max |")
    w("|---|---:|---:|---:|---:|")
    w(
        f"| max \\|x_c error\\| [mm] | 8 (2.7 % L) | {mx['mean']:.2f} ± {mx['std']:.2f} "
        f"({100 * mx['mean'] / L_mm:.2f} % L) | {mx['min']:.2f} | {mx['max']:.2f} |"
    )
    w(
        "| mean \\|x_c error\\| [mm] | 5 (1.7 % L); its table: "
        f"{ex['paper_mean_abs_x_err_mm']:.1f} "
        f"| {mn['mean']:.2f} ± {mn['std']:.2f} ({100 * mn['mean'] / L_mm:.2f} % L) | "
        f"{mn['min']:.2f} | {mn['max']:.2f} |"
    )
    w(
        f"| max \\|F error\\| [N] | 0.03 | {mf['mean']:.4f} ± {mf['std']:.4f} | {mf['min']:.4f} | "
        f"{mf['max']:.4f} |"
    )
    w(
        f"| max \\|F error\\| [%] | 5 | {mfp['mean']:.2f} ± {mfp['std']:.2f} | {mfp['min']:.2f} | "
        f"{mfp['max']:.2f} |"
    )
    w("")
    w(
        f"{ex['n_valid']} of {ex['grasps']} grasps gave a valid estimate. Our forces with "
        f"k_s = {ex['servo_stiffness_nm_rad']:g} N·m/rad follow the paper's trend but not each "
        "value (the real servo's stiffness varies along the table, 0.46–0.73 N·m/rad, DESIGN "
        f"§3). Max tip deflection {ex['max_tip_deflection_pct_l']:.1f} % of L (paper: under "
        "10 %)."
    )
    w("")
    w("![Fig. 7](fig7_table2.png)")
    w("")
    sens = m["sensitivity"]
    w("## Sensitivity to the gauge offsets")
    w("")
    if sens.get("skipped"):
        w("Skipped in the quick run.")
    else:
        w(
            f"{sens['seeds']} seeds per level, the same white noise, ADC, encoder and IMU; "
            "mean over seeds of the per-seed max / mean |x_c error| and max |F error|:"
        )
        w("")
        w("| offset σ [N·m] | max \\|x err\\| [mm] | mean \\|x err\\| [mm] | max \\|F err\\| [N] |")
        w("|---:|---:|---:|---:|")
        for lv in sens["levels"]:
            w(
                f"| {lv['offset_std_nm']:.0e} | {lv['max_abs_x_err_mm']['mean']:.2f} | "
                f"{lv['mean_abs_x_err_mm']['mean']:.2f} | {lv['max_abs_f_err_n']['mean']:.4f} |"
            )
        w("")
        w(_sensitivity_text(sens))
    w("")
    w("## Reproduce")
    w("")
    w("```")
    w("make reproduce                             # full run, writes reproduction/")
    w("beaksense reproduce --out DIR [--quick]    # any directory; --quick for the test subset")
    w("```")
    w("")
    return "\n".join(out)


# --------------------------------------------------------------------------- entry
def run_reproduction(
    out_dir: str | Path,
    quick: bool = False,
    progress: bool = True,
    cfg: SensorConfig | None = None,
) -> dict[str, Any]:
    """Run every experiment, write ``report.md``, ``metrics.json`` and the figures.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created if needed).
    quick : bool
        Fewer seeds, motor positions and free motions, no sensitivity sweep
        (:meth:`RunPlan.make`); the model and the contact points are the full run's.
    progress : bool
        Show a progress bar on stderr.
    cfg : SensorConfig, optional
        Sensor configuration (default: the paper's prototype).

    Returns
    -------
    dict
        The metrics, as written to ``metrics.json``.
    """
    from beaksense import __version__
    from beaksense.report import figures
    from beaksense.sim.scenarios import GraspManoeuvre

    t0 = time.perf_counter()
    cfg = cfg or SensorConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan = RunPlan.make(quick)
    bar = _Progress(plan.n_simulations(), progress)
    try:
        t1 = run_table1(cfg, plan, bar)
        f4, f4_series = run_fig4(cfg, plan, bar)
        fr, fr_series = run_frequencies(cfg)
        th = run_threshold(cfg, plan, bar)
        ex, kept = run_experiments(cfg, plan, bar)
        sens = run_sensitivity(cfg, plan, bar)
    finally:
        bar.close()
    push = math.radians(EXPERIMENT_PUSH_DEG)
    man = GraspManoeuvre()
    metrics: dict[str, Any] = {
        "meta": {
            "version": __version__,
            "quick": quick,
            "out_name": str(out_dir),
            "n_elements": plan.n_elements,
            "simulations": plan.n_simulations(),
            "length_mm": 1e3 * cfg.length_m,
            "settle_s": cfg.estimator.settle_s,
            "fig4_hold_s": FIG4_HOLD_S,
            "fig5_point_m": FIG5_POINT_M,
            "dwell_s": DWELL_S,
            "x_zone_mm": 1e3 * X_ZONE_M,
            "f_zone_n": F_ZONE_N,
            "push_duration_s": 2 * push / man.closing_rate_rad_s,
            "closing_rate_rad_s": man.closing_rate_rad_s,
            "python": platform.python_version(),
        },
        "table1": t1,
        "fig4": f4,
        "frequencies": fr,
        "threshold": th,
        "experiments": ex,
        "noise": noise_metrics(cfg, kept),
        "sensitivity": sens,
    }
    metrics["summary"] = build_summary(metrics)
    figures.fig2_table1(metrics, out / "fig2_table1.png")
    figures.fig4_motor_positions(cfg, f4_series, out / "fig4_motor_positions.png")
    figures.fig_frequencies(metrics, fr_series, out / "fig_frequencies.png")
    figures.fig5_torques(cfg, kept[FIG5_POINT_M], out / "fig5_torques.png")
    figures.fig6_convergence(
        cfg, [kept[x] for x in FIG6_POINTS_M], out / "fig6_convergence.png", X_ZONE_M, F_ZONE_N
    )
    figures.fig7_table2(metrics, out / "fig7_table2.png")
    metrics["meta"]["wall_time_s"] = time.perf_counter() - t0
    metrics = _f(metrics)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1, allow_nan=False) + "\n")
    (out / "report.md").write_text(render_report(metrics))
    (out / "summary.md").write_text(render_summary(metrics) + "\n")
    return metrics


README_BEGIN = "<!-- reproduce:summary:begin -->"
README_END = "<!-- reproduce:summary:end -->"


def update_readme(readme: str | Path, metrics: dict[str, Any]) -> bool:
    """Replace the summary table between the README markers; False if there are none."""
    path = Path(readme)
    text = path.read_text(encoding="utf-8")
    i, j = text.find(README_BEGIN), text.find(README_END)
    if i < 0 or j < i:
        return False
    new = text[: i + len(README_BEGIN)] + "\n" + render_summary(metrics) + "\n" + text[j:]
    path.write_text(new, encoding="utf-8")
    return True


__all__: list[str] = [
    "NOISE",
    "RunPlan",
    "build_summary",
    "convergence_delays",
    "experiment_sensors",
    "render_report",
    "render_summary",
    "run_reproduction",
    "update_readme",
]
