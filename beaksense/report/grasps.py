"""The experiment-like grasps of the paper's reproduction (Table II, Figs. 5–7) and the
sensitivity of their errors to the gauge offsets: compliant servo, push 10°, the paper's
impact threshold, the experiment-like sensor model over several noise seeds; each grasp's
detection, settled estimate, errors and convergence delays, and their summaries per seed
and per contact point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from beaksense.config import SensorConfig
from beaksense.estimation.pipeline import PipelineResult, run_batch
from beaksense.report import paper
from beaksense.report.analysis import (
    ConvergenceDelays,
    convergence_delays,
    detection_delay_s,
)
from beaksense.report.plan import (
    EXPERIMENT_PUSH_DEG,
    FIG5_POINT_M,
    FIG6_POINTS_M,
    FIGURE_SEED,
    SENSITIVITY_OFFSETS_NM,
    TABLE2_POINTS_M,
    THRESHOLD_NM,
    GraspRun,
    RunPlan,
    experiment_sensors,
    sim_params,
)
from beaksense.report.progress import ProgressBar
from beaksense.report.records import Stats, known
from beaksense.report.results import (
    ExperimentsResult,
    Fig6Row,
    GraspRecord,
    PaperTable2Values,
    PointSummary,
    SeedSummary,
    SensitivityLevel,
    SensitivityResult,
)
from beaksense.sim.scenarios import (
    SimulationResult,
    simulate_grasp,
)
from beaksense.sim.simulator import BeakModel


def _experiment_config(cfg: SensorConfig) -> SensorConfig:
    """``cfg`` with the paper's impact threshold."""
    return cfg.with_values(estimator__impact_threshold_nm=THRESHOLD_NM)


def _max_abs(values: Sequence[float]) -> float | None:
    return max(abs(v) for v in values) if values else None


def grasp_record(cfg: SensorConfig, sim: SimulationResult, res: PipelineResult) -> GraspRecord:
    """One experiment-like grasp: detection, settled estimate, errors, delays.

    The grasp's event is the first one detected at or after the true first contact (one
    sample of slack); an earlier event is a false alarm.
    """
    x_c = known(sim.contact_point_m)
    f_true = sim.final_force_n
    first = known(sim.first_contact_index)
    base: dict[str, Any] = {
        "x_mm": 1e3 * x_c,
        "f_true_n": f_true,
        "n_events": len(res.events),
        "false_alarm": any(e.impact_index < first - 1 for e in res.events),
    }
    ev = next((e for e in res.events if e.impact_index >= first - 1), None)
    if ev is None:
        return GraspRecord(**base, detected=False, valid=False)
    delay = detection_delay_s(ev, known(sim.first_contact_time_s))
    estimate: dict[str, Any] = {}
    if ev.valid:
        x_est, f_est = known(ev.contact_point_m), known(ev.force_n)
        estimate = {
            "x_est_mm": 1e3 * x_est,
            "f_est_n": f_est,
            "x_err_mm": 1e3 * (x_est - x_c),
            "f_err_n": f_est - f_true,
            "f_err_pct": 100 * (f_est / f_true - 1),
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
    xe = [abs(known(g.x_err_mm)) for g in ok]
    return SeedSummary(
        seed=seed,
        n_valid=len(ok),
        n_detected=sum(g.detected for g in row),
        n_false_alarms=sum(g.false_alarm for g in row),
        max_abs_x_err_mm=max(xe) if xe else None,
        mean_abs_x_err_mm=float(np.mean(xe)) if xe else None,
        max_abs_f_err_n=_max_abs([known(g.f_err_n) for g in ok]),
        max_abs_f_err_pct=_max_abs([known(g.f_err_pct) for g in ok]),
    )


def _point_summary(x_c: float, col: Sequence[GraspRecord]) -> PointSummary:
    """One Table II contact point over the seeds (``col[0]``: the figure seed's grasp)."""
    ok = [g for g in col if g.valid]
    p = known(paper.table2_at(1e3 * x_c))  # x_c: a Table II point
    return PointSummary(
        x_mm=1e3 * x_c,
        f_true_n=col[0].f_true_n,
        x_est_mm=Stats.of(g.x_est_mm for g in ok),
        abs_x_err_mm=Stats.of(abs(known(g.x_err_mm)) for g in ok),
        f_est_n=Stats.of(g.f_est_n for g in ok),
        abs_f_err_n=Stats.of(abs(known(g.f_err_n)) for g in ok),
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
    x_err = [abs(known(g.x_err_mm)) for g in ok]
    return {
        "worst_abs_x_err_mm": max(x_err),
        "worst_abs_x_err_pct_l": 100 * max(x_err) / length_mm,
        "worst_abs_f_err_n": max([abs(known(g.f_err_n)) for g in ok]),
        "worst_abs_f_err_pct": max([abs(known(g.f_err_pct)) for g in ok]),
        # of the detected grasps (an undetected one has no deflection: None)
        "max_tip_deflection_pct_l": max(
            [d for g in grasps if (d := g.max_tip_deflection_pct_l) is not None]
        ),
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
        model = BeakModel(c, sim_params(plan.n_elements, False, experiment_sensors(seed)))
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
                c, sim_params(plan.n_elements, False, experiment_sensors(seed, sigma))
            )
            errs, ferrs = [], []
            for x_c in TABLE2_POINTS_M:
                progress.step(f"sensitivity {sigma:.0e} N·m")
                sim = simulate_grasp(c, x_c, push, model=model)
                res = run_batch(c, sim.recording, threshold_nm=THRESHOLD_NM)
                g = grasp_record(c, sim, res)
                if g.valid:
                    errs.append(abs(known(g.x_err_mm)))
                    ferrs.append(abs(known(g.f_err_n)))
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


__all__ = ["grasp_record", "run_experiments", "run_sensitivity"]
