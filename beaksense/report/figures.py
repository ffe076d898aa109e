"""Figures of the reproduction report (matplotlib, PNG).

Each function takes an experiment's typed result (and, for time series, the simulations
kept by the run), writes one PNG and returns the :class:`matplotlib.figure.Figure`; none
computes a number that the report quotes. The figures are not registered with pyplot and
leave the matplotlib backend alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import erf, sqrt
from pathlib import Path
from typing import Any

import numpy as np

from beaksense.config import SensorConfig
from beaksense.estimation.pipeline import Phase
from beaksense.report import paper
from beaksense.report.analysis import filtered_estimates
from beaksense.report.experiments import (
    EXPERIMENT_PUSH_DEG,
    FIG4_STEP_DEG,
    FIGURE_SEED,
    FREQUENCY_LAMBDA_RANGE,
    Fig4Series,
    FrequencySeries,
    GraspRun,
)
from beaksense.report.records import known
from beaksense.report.results import ExperimentsResult, FrequencyResult, Table1Result

DPI = 110


def _plt() -> Any:
    """Figures that leave the matplotlib backend alone (no pyplot)."""
    from beaksense.extras import figures

    return figures()


def _save(fig: Any, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)


def fig2_table1(table1: Table1Result, path: Path) -> Any:
    """Fig. 2: estimated vs true contact point and force, both estimators, the ideal line."""
    plt = _plt()
    rows = table1.rows
    x = np.array([r.x_mm for r in rows])
    f = np.array([r.f_true_n for r in rows])

    def col(key: str) -> np.ndarray:
        values = [getattr(r, key) for r in rows]
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    a1.plot([80, 310], [80, 310], color="tab:blue", lw=1.2, label="ideal")
    a1.plot(x, col("x_grav_mm"), "o", color="tab:green", label="ours, gravity-aware")
    a1.plot(x, col("x_k0_mm"), "s", color="tab:red", mfc="none", label="ours, K = 0")
    a1.plot(paper.TABLE1_X_MM, paper.TABLE1_X_GRAV_MM, "x", color="k", label="paper, gravity")
    a1.plot(paper.TABLE1_X_MM, paper.TABLE1_X_K0_MM, "+", color="0.4", label="paper, K = 0")
    a1.set(xlabel="true x_c [mm]", ylabel="estimated x_c [mm]", title="Contact point (Table I)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    fmax = 1.1 * max(f.max(), max(paper.TABLE1_F_N))
    a2.plot([0, fmax], [0, fmax], color="tab:blue", lw=1.2, label="ideal")
    a2.plot(f, col("f_grav_n"), "o", color="tab:green", label="ours, gravity-aware")
    a2.plot(f, col("f_k0_n"), "s", color="tab:red", mfc="none", label="ours, K = 0")
    a2.plot(paper.TABLE1_F_N, paper.TABLE1_F_GRAV_N, "x", color="k", label="paper, gravity")
    a2.plot(paper.TABLE1_F_N, paper.TABLE1_F_K0_N, "+", color="0.4", label="paper, K = 0")
    a2.set(xlabel="true F_c [N]", ylabel="estimated F_c [N]", title="Contact force (Table I)")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    _save(fig, path)
    return fig


def fig4_motor_positions(cfg: SensorConfig, series: Fig4Series, path: Path) -> Any:
    """Fig. 4: x_c,e and F_c,e over time while the motor steps."""
    plt = _plt()
    sim, res = series.sim, series.result
    x0, f0 = series.k0
    t = sim.recording.t
    t0 = known(sim.first_contact_time_s)
    x_c = known(sim.contact_point_m)
    est = res.phase == Phase.ESTIMATING
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    a1.plot(t - t0, np.degrees(sim.recording.theta_m), color="k")
    a1.set(
        ylabel="θm [°]",
        title=f"x_c = {1e3 * x_c:.0f} mm, motor steps {FIG4_STEP_DEG:g}° each",
    )
    a2.axhline(1e3 * x_c, color="tab:blue", lw=1, label="true x_c")
    a2.plot(
        t - t0,
        1e3 * np.where(est, res.contact_point_m, np.nan),
        color="tab:green",
        label="x_c,e (gravity)",
    )
    a2.plot(
        t - t0,
        1e3 * np.where(est, x0, np.nan),
        color="tab:red",
        ls="--",
        label="x*_c,e (K = 0)",
    )
    a2.set(ylabel="x_c [mm]")
    a2.legend(fontsize=8)
    a3.plot(t - t0, sim.recording.extras["true_force_n"], color="tab:blue", lw=1, label="true F_c")
    a3.plot(t - t0, np.where(est, res.force_n, np.nan), color="tab:green", label="F_c,e (gravity)")
    a3.plot(
        t - t0,
        np.where(est, f0, np.nan),
        color="tab:red",
        ls="--",
        label="F*_c,e (K = 0)",
    )
    a3.set(xlabel="t − first contact [s]", ylabel="F_c [N]")
    a3.legend(fontsize=8)
    for a in (a1, a2, a3):
        a.grid(alpha=0.3)
    a1.set_xlim(-0.3, t[-1] - t0)
    _save(fig, path)
    return fig


def fig_frequencies(fr: FrequencyResult, series: FrequencySeries, path: Path) -> Any:
    """ω1 of the contact mode against λ, the paper's range and the cut-off."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ax.plot(series.lambda_, series.omega1_rad_s, color="tab:blue", label="ω1 (re-derived eq. 3)")
    for v in (paper.HEADLINES["omega1_min_rad_s"], paper.HEADLINES["omega1_max_rad_s"]):
        ax.axhline(v, color="k", ls=":", lw=1)
    ax.axvline(FREQUENCY_LAMBDA_RANGE[0], color="0.5", lw=0.8)
    ax.axhline(fr.cutoff_rad_s, color="tab:red", label=f"ωc = {fr.cutoff_rad_s:g} rad/s")
    ax.set(
        xlabel="λ = x_c / L",
        ylabel="ω [rad/s]",
        title="First contact-mode frequency (dotted: paper's range)",
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)
    return fig


def fig5_torques(cfg: SensorConfig, kept: GraspRun, path: Path) -> Any:
    """Fig. 5: raw and filtered Γ1, Γ2, the residue and the detected impact."""
    plt = _plt()
    sim, res = kept
    rec = sim.recording
    t = rec.t
    ev = res.events[0] if res.events else None
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for ax, raw, filt, name in (
        (axes[0], rec.gamma1, res.gamma1_filtered_nm, "Γ1 (x = 0)"),
        (axes[1], rec.gamma2, res.gamma2_filtered_nm, f"Γ2 (x = {1e3 * cfg.gauges.x2_m:g} mm)"),
    ):
        ax.plot(t, raw, color="0.6", lw=0.7, label="raw (noise, ADC, offset)")
        ax.plot(
            t,
            filt,
            color="tab:blue",
            lw=1.3,
            label=f"filtered, ωc = {cfg.estimator.cutoff_rad_s:g} rad/s",
        )
        ax.set(ylabel=f"{name} [N·m]")
    axes[2].plot(t, res.residue_nm, color="tab:purple", lw=0.9, label="residue Γ1 − Γ1^p")
    gamma = res.threshold_nm
    axes[2].axhline(gamma, color="tab:red", ls="--", lw=1, label=f"±γ = {gamma:g} N·m")
    axes[2].axhline(-gamma, color="tab:red", ls="--", lw=1)
    axes[2].set(ylabel="residue [N·m]", xlabel="t [s]")
    for ax in axes:
        ax.axvline(sim.first_contact_time_s, color="k", lw=0.8, ls=":", label="true contact")
        if ev is not None:
            ax.axvline(ev.impact_time_s, color="tab:red", lw=1, label="detected impact")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    axes[0].set_title(
        f"x_c = {1e3 * known(sim.contact_point_m):.0f} mm, compliant servo, "
        f"push {EXPERIMENT_PUSH_DEG:g}°, seed {FIGURE_SEED}"
    )
    _save(fig, path)
    return fig


def fig6_convergence(
    cfg: SensorConfig,
    kept: Sequence[GraspRun],
    path: Path,
    x_zone_m: float,
    f_zone_n: float,
) -> Any:
    """Fig. 6: x_c,e and F_c,e after the impact at each kept position, admissible zones."""
    plt = _plt()
    n = len(kept)
    fig, axes = plt.subplots(2, n, figsize=(3.2 * n, 6), squeeze=False)
    for k, (sim, res) in enumerate(kept):
        ev = res.events[0]
        t, x, f = filtered_estimates(cfg, res, ev.impact_index)
        est = res.phase[ev.impact_index :] == Phase.ESTIMATING
        xt, ft = 1e3 * known(sim.contact_point_m), sim.final_force_n
        a, b = axes[0, k], axes[1, k]
        a.axhspan(xt - 1e3 * x_zone_m, xt + 1e3 * x_zone_m, color="tab:green", alpha=0.15)
        a.axhline(xt, color="tab:orange", lw=1.2, label="true")
        a.plot(t, 1e3 * x, color="tab:blue", lw=1, label="eq. 12, filtered")
        a.plot(
            t,
            1e3 * np.where(est, res.contact_point_m[ev.impact_index :], np.nan),
            color="k",
            lw=0.8,
            ls="--",
            label="pipeline",
        )
        a.set_ylim(xt - 40, xt + 40)
        a.set(title=f"x_c = {xt:.0f} mm", ylabel="x_c,e [mm]" if k == 0 else None)
        b.axhspan(ft - f_zone_n, ft + f_zone_n, color="tab:green", alpha=0.15)
        b.axhline(ft, color="tab:orange", lw=1.2, label="true")
        b.plot(t, f, color="tab:blue", lw=1, label="eq. 11, filtered")
        b.plot(
            t,
            np.where(est, res.force_n[ev.impact_index :], np.nan),
            color="k",
            lw=0.8,
            ls="--",
            label="pipeline",
        )
        b.set_ylim(0, 1.6 * ft)
        b.set(xlabel="t − detected impact [s]", ylabel="F_c,e [N]" if k == 0 else None)
        for ax in (a, b):
            ax.set_xlim(0, min(t[-1], 1.5))
            ax.grid(alpha=0.3)
        if k == 0:
            a.legend(fontsize=7)
            b.legend(fontsize=7)
    _save(fig, path)
    return fig


def fig7_table2(experiments: ExperimentsResult, path: Path) -> Any:
    """Fig. 7: experiment-like estimates vs truth (mean ± std over seeds) and the paper's."""
    plt = _plt()
    pts = experiments.points

    def stat(values: list[float | None]) -> np.ndarray:
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    x = np.array([p.x_mm for p in pts])
    xm = stat([p.x_est_mm.mean for p in pts])
    xs = stat([p.x_est_mm.std for p in pts])
    f = np.array([p.f_true_n for p in pts])
    fm = stat([p.f_est_n.mean for p in pts])
    fs = stat([p.f_est_n.std for p in pts])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    a1.plot([100, 310], [100, 310], color="tab:blue", lw=1.2, label="ideal")
    a1.errorbar(
        x,
        xm,
        yerr=xs,
        fmt="o",
        color="tab:green",
        capsize=3,
        label=f"ours (mean ± std, {experiments.seeds} seeds)",
    )
    a1.plot(paper.TABLE2_X_MM, paper.TABLE2_X_EST_MM, "x", color="k", label="paper, Table II")
    a1.set(xlabel="true x_c [mm]", ylabel="estimated x_c [mm]", title="Contact point (Table II)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    top = 1.1 * max(f.max(), max(paper.TABLE2_F_N))
    a2.plot([0, top], [0, top], color="tab:blue", lw=1.2, label="ideal")
    a2.errorbar(f, fm, yerr=fs, fmt="o", color="tab:green", capsize=3, label="ours")
    a2.plot(paper.TABLE2_F_N, paper.TABLE2_F_EST_N, "x", color="k", label="paper, Table II")
    a2.set(xlabel="true F_c [N]", ylabel="estimated F_c [N]", title="Contact force (Table II)")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    _save(fig, path)
    return fig


__all__ = [
    "fig2_table1",
    "fig4_motor_positions",
    "fig5_torques",
    "fig6_convergence",
    "fig7_table2",
    "fig_frequencies",
]


def fig_comparison(comparison: Any, run: Any, path: Path) -> Any:
    """The paper's and the beaksense estimator on one grasp over time (contact point and
    force against the truth), and the distribution of the time to the ±band over all
    grasps."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 3.8), dpi=DPI)
    raw, rec = run.raw, run.recording
    t0 = raw.first_contact_time_s
    t = rec.t - t0
    keep = (t > -0.05) & (t < 0.6)
    ax_x, ax_f, ax_cdf = axes
    band_m = comparison.point_band_mm / 1e3
    ax_x.axhspan(
        1e3 * (run.contact_point_m - band_m), 1e3 * (run.contact_point_m + band_m), color="0.9"
    )
    ax_x.axhline(1e3 * run.contact_point_m, color="k", lw=0.8, label="true $x_c$")
    ax_f.plot(t[keep], raw.contact_force_n[keep], color="k", lw=0.8, label="true force")
    for method, style in (("paper", "C0"), ("beaksense", "C3")):
        res = run.results[method]
        valid = res.reason == 0
        x = np.where(valid, res.contact_point_m, np.nan)
        f = np.where(valid, res.force_n, np.nan)
        ax_x.plot(t[keep], 1e3 * x[keep], style, lw=1.2, label=method)
        ax_f.plot(t[keep], f[keep], style, lw=1.2, label=method)
        if method == "beaksense":
            s = np.where(valid, res.contact_point_std_m, np.nan)
            ax_x.fill_between(
                t[keep], 1e3 * (x - 2 * s)[keep], 1e3 * (x + 2 * s)[keep], color=style, alpha=0.2
            )
    ax_x.set(
        xlabel="time after first contact [s]", ylabel="valid $x_c$ estimate [mm]", xlim=(-0.05, 0.6)
    )
    ax_x.set_ylim(
        1e3 * (run.contact_point_m - 4 * band_m), 1e3 * (run.contact_point_m + 3 * band_m)
    )
    ax_f.set(
        xlabel="time after first contact [s]", ylabel="valid force estimate [N]", xlim=(-0.05, 0.6)
    )
    ax_x.legend(fontsize=8)
    ax_f.legend(fontsize=8)
    for method, style in (("paper", "C0"), ("beaksense", "C3")):
        scores = getattr(comparison, method)
        v = np.sort([np.inf if x is None else x for x in scores.times_to_point_s])
        ax_cdf.step(v, np.arange(1, v.size + 1) / v.size, style, where="post", label=method)
    ax_cdf.set(
        xlabel="time to the ± band, after first contact [s]",
        ylabel="fraction of grasps",
        xlim=(0, 0.6),
    )
    ax_cdf.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return fig


def fig_reliability(comparison: Any, path: Path) -> Any:
    """Fraction of settled errors within k σ against 2Φ(k) − 1 (calibrated Gaussian)."""

    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.6, 3.8), dpi=DPI)
    k = np.asarray(comparison.reliability_k)
    ks = np.linspace(0, k.max(), 100)
    ax.plot(ks, [erf(v / sqrt(2)) for v in ks], "k", lw=0.8, label="calibrated")
    scores = comparison.beaksense
    if scores.coverage_point is not None:
        ax.plot(k, scores.coverage_point, "o-", color="C3", label="contact point")
    if scores.coverage_force is not None:
        ax.plot(k, scores.coverage_force, "s--", color="C2", label="force")
    ax.axvline(2.0, color="0.7", lw=0.8)
    ax.set(xlabel="k [σ]", ylabel="fraction of settled errors within k σ", ylim=(0, 1.02))
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return fig
