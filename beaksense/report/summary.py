"""The verdicts: for each headline of the paper, its value, ours, a verdict and why.

:func:`build_summary` gives one :class:`SummaryRow` per headline (the ``summary`` list of
``metrics.json``). A verdict is ``beaten``, ``matched`` or ``missed``:

* **errors** (lower is better; Table I and Table II rows): *beaten* at most
  :data:`BEATEN_FRACTION` of the paper's value, *matched* up to :data:`MATCHED_FRACTION`
  of it, *missed* above;
* **K = 0 bias** at :data:`K0_BIAS_POINTS_MM` (a value to reproduce, neither better low
  nor high): *matched* when our bias passes :data:`K0_BIAS_GROWTH_MM` at every point (the
  paper's growing bias) **and** lies within the paper's admissible contact-point zone
  (± ``x_zone_mm`` of the run, 10 mm) of the paper's bias at each point; *missed*
  otherwise, and the reason says which part failed. Points are looked up by contact point
  in our Table I and in the paper's (:func:`beaksense.report.paper.table1_at`);
* **convergence delay**: *beaten* when the slowest of the Fig. 6 positions is more than
  :data:`DELAY_BEATEN_MARGIN_S` under the paper's fastest, *matched* when all lie in the
  paper's range widened by :data:`DELAY_LOWER_MARGIN_S` below and
  :data:`DELAY_UPPER_MARGIN_S` above, *missed* otherwise;
* **ω1 range**: *matched* when both ends are within :data:`OMEGA_TOLERANCE_RAD_S` of the
  paper's;
* **threshold**: *matched* when every grasp is detected without a false alarm;
* **Fig. 4, cut-off**: descriptive rows, *matched*.
"""

from __future__ import annotations

from dataclasses import dataclass

from beaksense.report import paper
from beaksense.report.experiments import FREQUENCY_LAMBDA_RANGE
from beaksense.report.records import JsonRecord, Stats, known
from beaksense.report.results import Metrics, ThresholdResult
from beaksense.report.text import fmt, number_word

#: An error at most this fraction of the paper's is *beaten*.
BEATEN_FRACTION = 0.5
#: An error up to this fraction of the paper's is *matched*.
MATCHED_FRACTION = 1.1
#: Contact points of the K = 0 bias row [mm].
K0_BIAS_POINTS_MM: tuple[float, ...] = (270.0, 290.0)
#: The paper's K = 0 bias passes this from 270 mm on (28.8 mm at 240 mm, 63 mm at 270 mm)
#: [mm]: the growth our bias must show.
K0_BIAS_GROWTH_MM = 30.0
#: Convergence: *beaten* when the slowest delay is this much under the paper's fastest [s].
DELAY_BEATEN_MARGIN_S = 0.05
#: Convergence: *matched* down to this much under the paper's fastest delay [s].
DELAY_LOWER_MARGIN_S = 0.1
#: Convergence: *matched* up to this much over the paper's slowest delay [s].
DELAY_UPPER_MARGIN_S = 0.05
#: ω1 range: *matched* when both ends are this close to the paper's [rad/s].
OMEGA_TOLERANCE_RAD_S = 0.5


@dataclass(frozen=True)
class SummaryRow(JsonRecord):
    """One headline: what, the paper's value, ours, the verdict and a one-line reason."""

    quantity: str
    paper: str
    ours: str
    verdict: str
    reason: str


def verdict_error(ours: float | None, paper_value: float) -> str:
    """Lower is better: beaten up to :data:`BEATEN_FRACTION`, matched :data:`MATCHED_FRACTION`."""
    if ours is None:
        return "missed"
    if ours <= BEATEN_FRACTION * paper_value:
        return "beaten"
    if ours <= MATCHED_FRACTION * paper_value:
        return "matched"
    return "missed"


@dataclass(frozen=True)
class K0BiasPoint:
    """Our K = 0 bias and the paper's at one contact point [mm] (ours None: no estimate)."""

    x_mm: float
    ours_mm: float | None
    paper_mm: float

    @property
    def difference_mm(self) -> float | None:
        """Ours − the paper's [mm]."""
        return None if self.ours_mm is None else self.ours_mm - self.paper_mm


def k0_bias_points(m: Metrics) -> list[K0BiasPoint]:
    """The K = 0 biases at :data:`K0_BIAS_POINTS_MM`, looked up by contact point."""
    out = []
    for x_mm in K0_BIAS_POINTS_MM:
        row, column = m.table1.row_at(x_mm), paper.table1_at(x_mm)
        if row is None or column is None:
            raise KeyError(f"no Table I contact point at {x_mm:g} mm (ours or the paper's)")
        out.append(K0BiasPoint(x_mm, row.x_k0_err_mm, column.k0_bias_mm))
    return out


def k0_bias_verdict(points: list[K0BiasPoint], zone_mm: float) -> tuple[str, str]:
    """The K = 0 row's verdict and the end of its reason (see the module docstring)."""
    grows = all(p.ours_mm is not None and p.ours_mm > K0_BIAS_GROWTH_MM for p in points)
    far = [p for p in points if p.difference_mm is None or abs(p.difference_mm) > zone_mm]
    where = " / ".join(f"{p.x_mm:g}" for p in points)
    if not grows:
        return "missed", (
            f"our bias does not pass {K0_BIAS_GROWTH_MM:g} mm at every one of {where} mm, "
            "where the paper's does"
        )
    if far:
        gaps = "; ".join(
            f"at {p.x_mm:g} mm the paper's Adams value is {abs(known(p.difference_mm)):.0f} mm "
            f"{'lower' if known(p.difference_mm) > 0 else 'higher'} than ours"
            for p in far  # every ours_mm is set (grows)
        )
        return "missed", (
            f"same bias law as the paper (ours follows eq. 8 exactly; {gaps}, outside the "
            f"±{zone_mm:g} mm zone)"
        )
    return "matched", (
        f"same bias law as the paper (ours follows eq. 8 exactly), within ±{zone_mm:g} mm "
        f"of its values at {where} mm"
    )


def threshold_reason(th: ThresholdResult) -> str:
    """Why the paper's threshold works (or not) on our noisy free motions."""
    if th.free_runs_over_threshold == 0:
        return (
            f"max free-motion residue {th.max_free_residue_nm:.4f} N·m stays below "
            f"{th.used_threshold_nm:g} N·m (margin {th.used_margin_pct:.0f} % instead of the "
            f"rule's {th.rule_margin_pct:.0f} %); the delay grows towards the tip, where the "
            "force builds up slowly"
        )
    over = ", ".join(
        f"{r.rate_rad_s:g} rad/s at {r.attitude_deg:g}° ({r.max_residue_nm:.4f} N·m)"
        for r in th.over_threshold_runs
    )
    return (
        f"every grasp is detected, but {th.free_runs_over_threshold} of {th.runs} noisy "
        f"free motions reach {th.used_threshold_nm:g} N·m ({over}): with our IMU noise, which "
        f"the detector differentiates, {th.used_threshold_nm:g} N·m has no margin left and "
        f"the paper's rule would pick {th.calibrated_threshold_nm:.4f} N·m (noise assumption, "
        "not a model error)"
    )


def noise_reason(verdict: str, m: Metrics, with_tail: bool = True) -> str:
    """Why our experiment-like errors compare as they do: the noise assumption."""
    n = m.noise
    tail = ""
    levels = [lv for lv in m.sensitivity.levels if lv.max_abs_x_err_mm.mean is not None]
    if levels and with_tail:
        target = paper.HEADLINES["exp_max_x_error_mm"]
        near = min(levels, key=lambda lv: abs(known(lv.max_abs_x_err_mm.mean) - target))
        tail = (
            f"; offsets of σ = {near.offset_std_nm:.0e} N·m give a worst error of "
            f"{near.max_abs_x_err_mm.mean:.1f} mm (sensitivity section)"
        )
    if verdict == "beaten":
        return (
            f"noise assumption: σ = {n.gauge_noise_std_nm:.0e} N·m white, offsets "
            f"σ = {n.gauge_offset_std_nm:.0e} N·m, exact beam model (the real beam's EI, x2, "
            f"calibration and the weighing-scale truth carry errors we do not simulate){tail}"
        )
    if verdict == "matched":
        return f"with our noise assumption (σ = {n.gauge_noise_std_nm:.0e} N·m){tail}"
    return f"larger than the paper's: see Table II section{tail}"


# --------------------------------------------------------------------------- the rows
def _table1_point_row(m: Metrics) -> SummaryRow:
    h, t1 = paper.HEADLINES, m.table1
    v = verdict_error(t1.max_abs_x_err_mm, h["sim_max_x_error_mm"])
    return SummaryRow(
        "Simulation (Table I), max |x_c error|, gravity-aware",
        f"{h['sim_max_x_error_mm']:g} mm ({h['sim_max_x_error_pct_l']:g} % of L); "
        f"its table: {t1.paper_max_abs_x_err_mm:.1f} mm",
        f"{t1.max_abs_x_err_mm:.3f} mm ({t1.max_abs_x_err_pct_l:.3f} % of L)",
        v,
        "noise-free, and our simulator's beam is the estimator's exact model (same EI, ρ, x2; "
        "eq. 8 holds in its steady state), so only the filter's residual transient remains"
        if v == "beaten"
        else "model and estimator agree to the paper's level",
    )


def _table1_force_row(m: Metrics) -> SummaryRow:
    h, t1 = paper.HEADLINES, m.table1
    v = verdict_error(t1.max_abs_f_err_pct, h["sim_max_f_error_pct"])
    # how far below its own true force the paper's estimate is, per column (0.0 - x, not
    # -x: an exact estimate is 0 %, not -0 %)
    low_pct = [0.0 - c.f_grav_err_pct for c in paper.TABLE1.values()]
    return SummaryRow(
        "Simulation (Table I), max |F error|, gravity-aware",
        f"{h['sim_max_f_error_n']:g} N ({h['sim_max_f_error_pct']:g} %); its table: "
        f"{t1.paper_max_abs_f_err_n:.3f} N ({t1.paper_max_abs_f_err_pct:.1f} %)",
        f"{t1.max_abs_f_err_n:.4f} N ({t1.max_abs_f_err_pct:.3f} %)",
        v,
        "same reason: exact model, no noise; the paper's Adams beam differs slightly from "
        f"its eq. 8 (its F_c,e is {min(low_pct):.0f}–{max(low_pct):.0f} % low)"
        if v == "beaten"
        else "model and estimator agree to the paper's level",
    )


def _k0_bias_row(m: Metrics) -> SummaryRow:
    points = k0_bias_points(m)
    verdict, why = k0_bias_verdict(points, m.meta.x_zone_mm)
    return SummaryRow(
        f"Simulation, K = 0 bias of x_c at {' / '.join(f'{p.x_mm:g}' for p in points)} mm",
        " / ".join(f"+{p.paper_mm:g}" for p in points) + " mm",
        " / ".join(f"+{fmt(p.ours_mm, '.1f')}" for p in points) + " mm",
        verdict,
        f"the gravity moment ρgL²/2 is read as contact torque; {why}",
    )


def _fig4_row(m: Metrics) -> SummaryRow:
    f4 = m.fig4
    return SummaryRow(
        f"Fig. 4: x_c,e spread over motor positions, x_c = {f4.x_mm:g} mm",
        "estimates stay put (no number given)",
        f"{f4.x_spread_mm:.3f} mm over pushes {f4.holds[0].push_deg:g}–"
        f"{f4.holds[-1].push_deg:g}° (F_c {f4.f_min_n:.3f}–{f4.f_max_n:.3f} N)",
        "matched",
        "the estimator is exact in steady state at any force; the motor position only scales F_c",
    )


def _experiment_point_rows(m: Metrics) -> list[SummaryRow]:
    h, ex = paper.HEADLINES, m.experiments
    rows = []
    for s, pkey, pct_key, label in (
        (ex.max_abs_x_err_mm, "exp_max_x_error_mm", "exp_max_x_error_pct_l", "max |x_c error|"),
        (ex.mean_abs_x_err_mm, "exp_mean_x_error_mm", "exp_mean_x_error_pct_l", "mean |x_c error|"),
    ):
        v = verdict_error(s.max, h[pkey])
        rows.append(
            SummaryRow(
                f"Experiments (Table II), {label}",
                f"{h[pkey]:g} mm ({h[pct_key]:g} % of L)",
                f"{s.mean:.2f} ± {s.std:.2f} mm over {ex.seeds} seeds, worst "
                f"{s.max:.2f} mm ({100 * known(s.max) / m.meta.length_mm:.2f} % of L)",
                v,
                noise_reason(v, m),
            )
        )
    return rows


def _experiment_force_row(m: Metrics) -> SummaryRow:
    h, ex = paper.HEADLINES, m.experiments
    s, sp = ex.max_abs_f_err_n, ex.max_abs_f_err_pct
    v = verdict_error(sp.max, h["exp_max_f_error_pct"])
    return SummaryRow(
        "Experiments (Table II), max |F error|",
        f"{h['exp_max_f_error_n']:g} N ({h['exp_max_f_error_pct']:g} %)",
        f"{s.mean:.4f} ± {s.std:.4f} N over seeds, worst {s.max:.4f} N ({sp.max:.2f} %)",
        v,
        noise_reason(v, m, with_tail=False),
    )


def _delay_verdict(slowest: float | None, fastest: float | None) -> str:
    lo, hi = paper.HEADLINES["delay_min_s"], paper.HEADLINES["delay_max_s"]
    if slowest is None or fastest is None:
        return "missed"
    if slowest < lo - DELAY_BEATEN_MARGIN_S:
        return "beaten"
    if fastest >= lo - DELAY_LOWER_MARGIN_S and slowest <= hi + DELAY_UPPER_MARGIN_S:
        return "matched"
    return "missed"


def _convergence_row(m: Metrics) -> SummaryRow:
    ex, meta = m.experiments, m.meta
    d, dx, da = ex.fig6_delay_both_s, ex.fig6_delay_x_s, ex.delay_filtered_both_s
    lo, hi = paper.HEADLINES["delay_min_s"], paper.HEADLINES["delay_max_s"]
    return SummaryRow(
        f"Convergence delay, impact → both zones (Fig. 6, {number_word(len(ex.fig6))} positions)",
        f"{lo:g}–{hi:g} s",
        f"{d.min:.3f}–{d.max:.3f} s (x zone alone {dx.min:.3f}–{dx.max:.3f} s); "
        f"all {da.n} grasps: median {da.median:.3f} s, {Stats.PERCENTILE:g} % within "
        f"{da.p90:.3f} s",
        _delay_verdict(d.max, d.min),
        f"the force zone is the slow one: the {ex.push_deg:g}° push lasts ≈ "
        f"{meta.push_duration_s:.2f} s at our nominal {meta.closing_rate_rad_s:g} rad/s "
        "closing rate (the paper gives no speed), then the "
        f"{m.frequencies.filter_time_constant_s:.3f} s filter settles; grasps whose offset "
        f"error is close to {meta.x_zone_mm:g} mm wander in and out of the x zone (the tail)",
    )


def _omega_row(m: Metrics) -> SummaryRow:
    h, fr = paper.HEADLINES, m.frequencies
    lam_lo, lam_hi = FREQUENCY_LAMBDA_RANGE
    close = (
        abs(fr.omega1_min_rad_s - h["omega1_min_rad_s"]) < OMEGA_TOLERANCE_RAD_S
        and abs(fr.omega1_max_rad_s - h["omega1_max_rad_s"]) < OMEGA_TOLERANCE_RAD_S
    )
    return SummaryRow(
        f"ω1 range over λ ∈ [{lam_lo:g}, {lam_hi:g}]",
        f"[{h['omega1_min_rad_s']:g}, {h['omega1_max_rad_s']:g}] rad/s",
        f"[{fr.omega1_min_rad_s:.1f}, {fr.omega1_max_rad_s:.1f}] rad/s "
        f"(max at λ = {fr.lambda_at_max:.3f})",
        "matched" if close else "missed",
        "re-derived characteristic equation (the printed eq. 3 does not give these numbers)",
    )


def _cutoff_row(m: Metrics) -> SummaryRow:
    h, fr = paper.HEADLINES, m.frequencies
    return SummaryRow(
        "Cut-off ωc vs ω1,min",
        f"{h['cutoff_rad_s']:g} rad/s, ≈ ω1,min / {h['cutoff_factor']:g}",
        f"{fr.cutoff_rad_s:g} rad/s = ω1,min / {fr.cutoff_factor_paper_range:.2f}; "
        f"over the whole grasp zone ω1,min / {fr.cutoff_factor_grasp_zone:.2f}",
        "matched",
        f"the filter passes {100 * fr.filter_gain_at_omega1_min:.1f} % of the slowest "
        "contact vibration",
    )


def _threshold_row(m: Metrics) -> SummaryRow:
    ex, th = m.experiments, m.threshold
    delay = ex.detection_delay_ms
    all_detected = ex.n_detected == ex.grasps and ex.n_false_alarms == 0
    return SummaryRow(
        f"Impact threshold {th.used_threshold_nm:g} N·m",
        f"{paper.HEADLINES['threshold_nm']:g} N·m, every impact detected",
        f"{ex.n_detected}/{ex.grasps} detected, {ex.n_false_alarms} false alarms, "
        f"delay {delay.min:.0f}–{delay.max:.0f} ms; "
        f"paper's rule on our free motions: {th.calibrated_threshold_nm:.4f} N·m",
        "matched" if all_detected else "missed",
        threshold_reason(th),
    )


def build_summary(m: Metrics) -> list[SummaryRow]:
    """Rows of the headline table: paper value, ours, verdict and a one-line reason."""
    return [
        _table1_point_row(m),
        _table1_force_row(m),
        _k0_bias_row(m),
        _fig4_row(m),
        *_experiment_point_rows(m),
        _experiment_force_row(m),
        _convergence_row(m),
        _omega_row(m),
        _cutoff_row(m),
        _threshold_row(m),
    ]


__all__ = [
    "BEATEN_FRACTION",
    "K0_BIAS_GROWTH_MM",
    "K0_BIAS_POINTS_MM",
    "MATCHED_FRACTION",
    "K0BiasPoint",
    "SummaryRow",
    "build_summary",
    "k0_bias_points",
    "k0_bias_verdict",
    "noise_reason",
    "threshold_reason",
    "verdict_error",
]
