"""The paper's estimator and the beaksense estimator, side by side on the same grasps.

Both run on the same simulated samples: finite-element grasps (compliant servo, the
experiments' push, the nominal closing rate) at contact points across the grasp zone and
two attitudes, each read through the ``typical`` sensor noise with several seeds, and
once more with gauge offsets of :data:`OFFSET_STD_NM` added (a few hours of strain-gauge
drift). For each method the comparison gives

* the time after first contact from which every sample carries a valid estimate within
  ±:data:`POINT_BAND_M` of the true contact point (and, for the force, within
  max(:data:`FORCE_BAND_N`, :data:`FORCE_BAND_FRACTION`) of the *instantaneous* FE contact
  force);
* the impact detection delay, in samples after the first sample at or after contact;
* the settled errors (the event's estimate against the truth at its time);
* for the beaksense estimator, the coverage of its 1σ: the fraction of settled errors
  within k σ, against the 2Φ(k) − 1 of a calibrated Gaussian (the reliability curve);
* the worst settled contact-point error with the offsets, against the one without.

:func:`run_comparison` returns a :class:`ComparisonResult` and the kept runs of one grasp
for the figure of the estimates over time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.estimation.pipeline import PipelineResult, run_batch
from beaksense.recording import Recording
from beaksense.report.experiments import EXPERIMENT_PUSH_DEG, TABLE2_POINTS_M, RunPlan
from beaksense.report.progress import ProgressBar
from beaksense.report.records import Stats
from beaksense.report.results import ComparisonResult, MethodScores
from beaksense.sim.scenarios import simulate_grasp
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, RawSimulation, SimulationParams

#: Contact points of the comparison [m]: Table II's, and one just past x2.
COMPARISON_POINTS_M: tuple[float, ...] = (0.09, *TABLE2_POINTS_M)
#: Attitudes θu at first contact [deg].
COMPARISON_ATTITUDES_DEG: tuple[float, ...] = (0.0, 30.0)
#: Noise preset of every run.
COMPARISON_NOISE = "typical"
#: Offsets (1σ, per gauge, drawn per grasp) of the offset-robustness runs [N·m].
OFFSET_STD_NM = 2e-3
#: Contact-point band of the time-to-zone target [m].
POINT_BAND_M = 0.010
#: Force band: max(this [N], FORCE_BAND_FRACTION × the true force).
FORCE_BAND_N = 0.03
FORCE_BAND_FRACTION = 0.05
#: k of the reliability curve (fraction of settled errors within k σ).
RELIABILITY_K: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
#: k of the coverage quoted in the report (the 2σ band).
COVERAGE_K = 2.0
#: The grasp shown over time in the figure (x_c [m], attitude [deg]).
FIGURE_GRASP: tuple[float, float] = (0.295, 0.0)
METHODS: tuple[str, ...] = ("paper", "beaksense")


class ComparisonRun(NamedTuple):
    """One grasp through both estimators (kept for the figure)."""

    recording: Recording
    raw: RawSimulation
    contact_point_m: float
    results: dict[str, PipelineResult]


class _GraspScore(NamedTuple):
    time_to_point_s: float
    time_to_force_s: float
    delay_samples: float | None
    point_error_m: float | None
    force_error_n: float | None
    z_point: float | None
    z_force: float | None
    n_events: int
    witness_error_m: float | None = None
    witness_reliable: bool = False
    witness_consistent: bool = False


def time_in_band_s(
    result: PipelineResult,
    raw: RawSimulation,
    values: np.ndarray,
    truth: np.ndarray,
    band: np.ndarray,
) -> float:
    """Time after first contact from which every sample is valid and |values − truth| ≤
    band, up to the end of the recording; ``inf`` if the last sample is not."""
    t = raw.t_s
    t0 = raw.first_contact_time_s
    assert t0 is not None
    k0 = int(np.searchsorted(t, t0 - 1e-12))
    with np.errstate(invalid="ignore"):
        good = (result.reason[k0:] == Reason.VALID) & (
            np.abs(values[k0:] - truth[k0:]) <= band[k0:]
        )
    bad = np.flatnonzero(~good)
    if not bad.size:
        return float(t[k0] - t0)
    if bad[-1] + 1 >= good.size:
        return math.inf
    return float(t[k0 + bad[-1] + 1] - t0)


def _score(res: PipelineResult, raw: RawSimulation, x_c: float) -> _GraspScore:
    n = raw.t_s.size
    force = raw.contact_force_n
    t_point = time_in_band_s(
        res, raw, res.contact_point_m, np.full(n, x_c), np.full(n, POINT_BAND_M)
    )
    band = np.maximum(FORCE_BAND_N, FORCE_BAND_FRACTION * force)
    t_force = time_in_band_s(res, raw, res.force_n, force, band)
    t0 = raw.first_contact_time_s
    assert t0 is not None
    k0 = int(np.searchsorted(raw.t_s, t0 - 1e-12))
    events = [e for e in res.events if e.release_index is None or e.release_index >= k0]
    delay = point_err = force_err = z_point = z_force = None
    if events:
        ev = events[0]
        delay = float(ev.impact_index - k0)
        if ev.valid and ev.estimate_index is not None:
            assert ev.contact_point_m is not None and ev.force_n is not None
            point_err = ev.contact_point_m - x_c
            force_err = ev.force_n - float(force[ev.estimate_index])
            if ev.contact_point_std_m:
                z_point = point_err / ev.contact_point_std_m
            if ev.force_std_n:
                z_force = force_err / ev.force_std_n
    w_err, w_ok, w_cons = None, False, False
    if events and events[0].witness is not None:
        w = events[0].witness
        w_ok = bool(w.reliable)
        w_cons = bool(events[0].frequency_consistent)
        if w_ok and w.candidates_m:
            w_err = min(abs(c - x_c) for c in w.candidates_m)
    return _GraspScore(
        t_point,
        t_force,
        delay,
        point_err,
        force_err,
        z_point,
        z_force,
        len(res.events),
        w_err,
        w_ok,
        w_cons,
    )


def _coverage(z: Sequence[float | None]) -> tuple[float, ...] | None:
    v = np.abs(np.array([x for x in z if x is not None], dtype=float))
    if v.size == 0:
        return None
    return tuple(float(np.mean(v <= k)) for k in RELIABILITY_K)


def _finite(values: Sequence[float]) -> list[float | None]:
    return [v if math.isfinite(v) else None for v in values]


def _method_scores(
    method: str, scores: Sequence[_GraspScore], with_offsets: Sequence[_GraspScore]
) -> MethodScores:
    def worst(rows: Sequence[_GraspScore]) -> float | None:
        errs = [abs(s.point_error_m) for s in rows if s.point_error_m is not None]
        return 1e3 * max(errs) if errs else None

    times_point = [s.time_to_point_s for s in scores]
    times_force = [s.time_to_force_s for s in scores]
    return MethodScores(
        method=method,
        time_to_point_s=_stats_with_inf(times_point),
        time_to_force_s=_stats_with_inf(times_force),
        detection_delay_samples=Stats.of(s.delay_samples for s in scores),
        settled_point_error_mm=Stats.of(
            None if s.point_error_m is None else 1e3 * abs(s.point_error_m) for s in scores
        ),
        settled_force_error_n=Stats.of(
            None if s.force_error_n is None else abs(s.force_error_n) for s in scores
        ),
        worst_point_error_mm=worst(scores),
        worst_point_error_offsets_mm=worst(with_offsets),
        missed=sum(1 for s in scores if s.point_error_m is None),
        extra_events=sum(max(0, s.n_events - 1) for s in scores),
        coverage_point=_coverage([s.z_point for s in scores]),
        coverage_force=_coverage([s.z_force for s in scores]),
        times_to_point_s=tuple(_finite(times_point)),
        times_to_force_s=tuple(_finite(times_force)),
        **_witness_fields(method, scores),
    )


def _witness_fields(method: str, scores: Sequence[_GraspScore]) -> dict[str, Any]:
    if method != "beaksense":
        return {}
    reliable = [s for s in scores if s.witness_reliable]
    return {
        "witness_point_error_mm": Stats.of(
            None if s.witness_error_m is None else 1e3 * s.witness_error_m for s in reliable
        ),
        "witness_reliable": len(reliable),
        "witness_consistent": sum(1 for s in reliable if s.witness_consistent),
    }


def _stats_with_inf(values: Sequence[float]) -> Stats:
    """Stats in which a grasp that never enters the band counts as +inf (so its median,
    p90 and max say so: null in JSON)."""
    v = np.sort(np.asarray(values, dtype=float))
    if np.isfinite(v).all():
        return Stats.of(v.tolist())
    finite = v[np.isfinite(v)]
    return Stats(
        mean=math.inf,
        median=float(np.median(v)),
        p90=float(np.percentile(v, Stats.PERCENTILE, method="inverted_cdf")),
        std=float(finite.std(ddof=1)) if finite.size > 1 else 0.0,
        min=float(v.min()),
        max=float(v.max()),
        n=int(v.size),
    )


def _reading(
    cfg: SensorConfig, raw: RawSimulation, seed: int, offsets: tuple[float, float]
) -> Recording:
    opts: dict[str, Any] = dict(NOISE_PRESETS[COMPARISON_NOISE], seed=seed)
    opts["gauge1_offset_nm"], opts["gauge2_offset_nm"] = offsets
    n = raw.t_s.size
    g1, g2, tm, tl = sensor_model_from_options(opts).read(
        cfg, raw.gamma1_nm, raw.gamma2_nm, raw.theta_motor_rad, np.full(n, raw.theta_l_rad)
    )
    return Recording.from_arrays(raw.t_s, g1, g2, tm, tl)


def run_comparison(
    cfg: SensorConfig, plan: RunPlan, progress: ProgressBar
) -> tuple[ComparisonResult, ComparisonRun]:
    """Both estimators on the same simulated grasps (module docstring).

    Parameters
    ----------
    cfg : SensorConfig
        The sensor; its ``[estimator] method`` is set to each method in turn.
    plan : RunPlan
        ``plan.seeds`` noise seeds per grasp; ``plan.n_elements`` FE elements.
    progress : ProgressBar
        Advanced once per FE grasp.

    Returns
    -------
    (ComparisonResult, ComparisonRun)
        The scores and the run of :data:`FIGURE_GRASP` (first seed).
    """
    servo = ServoParams(rigid=False)
    # the estimators know the simulated servo (the paper's assumes a rigid one)
    compliance = 1.0 / servo.stiffness_nm_rad
    # the FE beam is a small-deflection (linear) one: the estimators are scored with its
    # statics (the large-deflection statics is scored against the exact one, ``validity``),
    # and with no model floor in their 1σ (the FE beam is their model; the floor is for
    # physics they do not model, measured on the independent set, docs/validation.md)
    cfgs = {
        m: cfg.with_values(
            estimator__method=m,
            estimator__servo_compliance_rad_per_nm=compliance,
            estimator__statics="linear",
            estimator__model_point_std_m=0.0,
            estimator__model_force_std_fraction=0.0,
        )
        for m in METHODS
    }
    params = SimulationParams(n_elements=plan.n_elements, servo=servo)
    model = BeakModel(cfg, params)
    push = math.radians(EXPERIMENT_PUSH_DEG)
    scores: dict[str, list[_GraspScore]] = {m: [] for m in METHODS}
    offset_scores: dict[str, list[_GraspScore]] = {m: [] for m in METHODS}
    kept: ComparisonRun | None = None
    for i, x_c in enumerate(COMPARISON_POINTS_M):
        for j, att_deg in enumerate(COMPARISON_ATTITUDES_DEG):
            progress.step(f"comparison x_c = {x_c * 1e3:.0f} mm, {att_deg:g}°")
            raw = simulate_grasp(
                cfg, x_c, push, attitude_rad=math.radians(att_deg), model=model
            ).raw
            for seed in range(plan.seeds):
                key = 100_000 + 1000 * i + 100 * j + seed
                rng = np.random.default_rng(key)
                offsets = tuple(float(v) for v in rng.normal(0.0, OFFSET_STD_NM, 2))
                rec = _reading(cfg, raw, key, (0.0, 0.0))
                rec_off = _reading(cfg, raw, key, offsets)  # type: ignore[arg-type]
                results = {}
                for m in METHODS:
                    res = run_batch(cfgs[m], rec)
                    results[m] = res
                    scores[m].append(_score(res, raw, x_c))
                    offset_scores[m].append(_score(run_batch(cfgs[m], rec_off), raw, x_c))
                if kept is None and (x_c, att_deg) == FIGURE_GRASP:
                    kept = ComparisonRun(rec, raw, x_c, results)
    assert kept is not None
    result = ComparisonResult(
        n_grasps=len(scores["paper"]),
        seeds=plan.seeds,
        points_mm=tuple(1e3 * x for x in COMPARISON_POINTS_M),
        attitudes_deg=COMPARISON_ATTITUDES_DEG,
        noise=COMPARISON_NOISE,
        offset_std_nm=OFFSET_STD_NM,
        point_band_mm=1e3 * POINT_BAND_M,
        force_band_n=FORCE_BAND_N,
        force_band_fraction=FORCE_BAND_FRACTION,
        reliability_k=RELIABILITY_K,
        paper=_method_scores("paper", scores["paper"], offset_scores["paper"]),
        beaksense=_method_scores("beaksense", scores["beaksense"], offset_scores["beaksense"]),
    )
    return result, kept


__all__ = [
    "COMPARISON_ATTITUDES_DEG",
    "COMPARISON_POINTS_M",
    "ComparisonRun",
    "run_comparison",
    "time_in_band_s",
]
