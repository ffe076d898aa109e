"""Typed results of the reproduction: one record per experiment, and the whole document.

Each record's ``to_json()`` is its object in ``metrics.json`` (field names are the JSON
keys, see :mod:`beaksense.report.records`); :class:`Metrics` is the document without its
``summary`` (the verdicts, :mod:`beaksense.report.summary`). Units are in the names: ``_mm``,
``_n`` (N), ``_s``, ``_ms``, ``_nm`` (N·m), ``_pct`` (%), ``_pct_l`` (% of the beam length L).
Derived quantities that ``metrics.json`` does not store are properties.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from beaksense.report.analysis import ConvergenceDelays
from beaksense.report.records import OMIT_NONE, JsonRecord, Stats, json_value


# --------------------------------------------------------------------------- Table I
@dataclass(frozen=True)
class PaperTable1Values(JsonRecord):
    """The paper's Table I values at one of our contact points (mm, N)."""

    x_k0_mm: float
    x_grav_mm: float
    f_true_n: float
    f_k0_n: float
    f_grav_n: float


@dataclass(frozen=True)
class Table1Row(JsonRecord):
    """One contact point of Table I: truth, both estimators, errors, the paper's values.

    ``x_grav_*`` is the gravity-aware pipeline's settled estimate, ``x_k0_*`` the K = 0
    estimator on the same filtered sample; None where the pipeline gave no valid
    estimate. ``k0_reason`` is the K = 0 pipeline's own reason label at that sample.
    """

    x_mm: float
    f_true_n: float
    f_statics_n: float
    n_events: int
    detection_delay_ms: float | None
    x_grav_mm: float | None
    f_grav_n: float | None
    x_k0_mm: float | None
    f_k0_n: float | None
    k0_reason: str | None
    k0_pipeline_valid_event: bool | None = field(default=None, metadata=OMIT_NONE)
    x_grav_err_mm: float | None = None
    f_grav_err_n: float | None = None
    f_grav_err_pct: float | None = None
    x_k0_err_mm: float | None = None
    f_k0_err_n: float | None = None
    f_k0_err_pct: float | None = None
    paper: PaperTable1Values | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class Table1Result(JsonRecord):
    """Table I / Fig. 2: noise-free, rigid servo, both estimators."""

    push_deg: float
    servo: str
    noise: str
    rows: list[Table1Row]
    n_valid: int
    max_abs_x_err_mm: float
    max_abs_f_err_n: float
    max_abs_f_err_pct: float
    max_abs_x_err_pct_l: float
    paper_max_abs_x_err_mm: float
    paper_max_abs_f_err_n: float
    paper_max_abs_f_err_pct: float
    max_force_vs_statics_pct: float

    def row_at(self, x_mm: float) -> Table1Row | None:
        """The row of contact point ``x_mm`` [mm] (compared to 1 µm; None if absent)."""
        return next((r for r in self.rows if round(r.x_mm, 3) == round(x_mm, 3)), None)

    @property
    def flexural_rigidity_nm2(self) -> float:
        """EI of the simulated beam [N·m²], from the statics column F = 3 EI Δθ / x_c²."""
        r = self.rows[0]
        return r.f_statics_n * (r.x_mm / 1e3) ** 2 / (3 * math.radians(self.push_deg))


# --------------------------------------------------------------------------- Fig. 4
@dataclass(frozen=True)
class Fig4Hold(JsonRecord):
    """Settled estimates at the end of one motor position of Fig. 4 (None: no estimate)."""

    push_deg: float
    t_s: float | None = field(default=None, metadata=OMIT_NONE)
    f_true_n: float | None = field(default=None, metadata=OMIT_NONE)
    x_grav_mm: float | None = None
    f_grav_n: float | None = field(default=None, metadata=OMIT_NONE)
    x_k0_mm: float | None = field(default=None, metadata=OMIT_NONE)
    f_k0_n: float | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class Fig4Result(JsonRecord):
    """Fig. 4: estimates per motor position at one contact point (None: no estimate)."""

    x_mm: float
    holds: list[Fig4Hold]
    x_spread_mm: float | None
    max_abs_x_err_mm: float | None
    max_abs_f_err_pct: float | None
    f_min_n: float | None
    f_max_n: float | None
    k0_x_mean_mm: float | None


# --------------------------------------------------------------------------- frequencies
@dataclass(frozen=True)
class FrequencyResult(JsonRecord):
    """ω1 of the contact mode, the free modes, the cut-off rule and its attenuation."""

    omega1_min_rad_s: float
    omega1_max_rad_s: float
    lambda_at_max: float
    omega1_at_lambda_1_rad_s: float
    free_omega1_rad_s: float
    free_omega2_rad_s: float
    grasp_zone_lambda_min: float
    grasp_zone_omega1_min_rad_s: float
    grasp_zone_omega1_max_rad_s: float
    cutoff_rad_s: float
    cutoff_factor_paper_range: float
    cutoff_factor_grasp_zone: float
    recommended_cutoff_rad_s: float
    recommended_cutoff_grasp_zone_rad_s: float
    filter_gain_at_omega1_min: float
    filter_gain_at_grasp_zone_min: float
    filter_time_constant_s: float


# --------------------------------------------------------------------------- threshold
@dataclass(frozen=True)
class FreeMotionRun(JsonRecord):
    """The peak free-motion residue of one noisy free motion."""

    rate_rad_s: float
    attitude_deg: float
    closing: bool
    max_residue_nm: float


@dataclass(frozen=True)
class ThresholdResult(JsonRecord):
    """The paper's threshold rule (max free-motion residue + margin) on noisy free motions."""

    runs: int
    rates_rad_s: list[float]
    attitudes_deg: list[float]
    max_free_residue_nm: float
    calibrated_threshold_nm: float
    used_threshold_nm: float
    free_runs_over_threshold: int
    over_threshold_runs: list[FreeMotionRun]
    max_residue_at_nominal_rate_nm: float | None
    runs_detail: list[FreeMotionRun]

    @property
    def rule_margin_pct(self) -> float:
        """The rule's margin over the max free-motion residue [%]."""
        return 100 * (self.calibrated_threshold_nm / self.max_free_residue_nm - 1)

    @property
    def used_margin_pct(self) -> float:
        """The used threshold's margin over the max free-motion residue [%]."""
        return 100 * (self.used_threshold_nm / self.max_free_residue_nm - 1)


# --------------------------------------------------------------------------- Table II
@dataclass(frozen=True)
class GraspRecord(JsonRecord):
    """One experiment-like grasp: detection, settled estimate, errors, delays.

    The detection fields exist once an impact was detected (at or after first contact),
    the estimate fields once its event has a valid estimate.
    """

    x_mm: float
    f_true_n: float
    n_events: int
    false_alarm: bool
    detected: bool
    valid: bool
    detection_delay_ms: float | None = field(default=None, metadata=OMIT_NONE)
    detection_delay_samples: float | None = field(default=None, metadata=OMIT_NONE)
    x_est_mm: float | None = field(default=None, metadata=OMIT_NONE)
    f_est_n: float | None = field(default=None, metadata=OMIT_NONE)
    x_err_mm: float | None = field(default=None, metadata=OMIT_NONE)
    f_err_n: float | None = field(default=None, metadata=OMIT_NONE)
    f_err_pct: float | None = field(default=None, metadata=OMIT_NONE)
    n_valid_estimates: int | None = field(default=None, metadata=OMIT_NONE)
    delays_s: ConvergenceDelays | None = field(default=None, metadata=OMIT_NONE)
    max_tip_deflection_pct_l: float | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class SeedSummary(JsonRecord):
    """The grasps of one noise seed over every contact point (errors: absolute values)."""

    seed: int
    n_valid: int
    n_detected: int
    n_false_alarms: int
    max_abs_x_err_mm: float | None
    mean_abs_x_err_mm: float | None
    max_abs_f_err_n: float | None
    max_abs_f_err_pct: float | None


@dataclass(frozen=True)
class PaperTable2Values(JsonRecord):
    """The paper's Table II values at one contact point, with its errors (mm, N)."""

    x_est_mm: float
    x_err_mm: float
    f_true_n: float
    f_est_n: float
    f_err_n: float


@dataclass(frozen=True)
class PointSummary(JsonRecord):
    """One contact point of Table II over the seeds, seed 0's grasp and the paper's values."""

    x_mm: float
    f_true_n: float
    x_est_mm: Stats
    abs_x_err_mm: Stats
    f_est_n: Stats
    abs_f_err_n: Stats
    detection_delay_ms: Stats
    max_tip_deflection_pct_l: float | None
    seed0: GraspRecord
    paper: PaperTable2Values

    @property
    def contact_moment_nm(self) -> float:
        """F_c x_c, the contact moment at the base [N·m]."""
        return self.f_true_n * self.x_mm / 1e3


@dataclass(frozen=True)
class Fig6Row(JsonRecord):
    """Convergence delays of the kept seed at one Fig. 6 contact point.

    In JSON the delays are keys of the row itself, absent when no impact was detected.
    """

    x_mm: float
    f_true_n: float
    delays: ConvergenceDelays | None

    def to_json(self) -> dict[str, Any]:
        """``{"x_mm", "f_true_n", "filtered_x", ...}`` (the delays flattened in)."""
        out = {"x_mm": self.x_mm, "f_true_n": self.f_true_n}
        if self.delays is not None:
            out.update(self.delays.to_json())
        return json_value(out)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Fig6Row:
        """The row of a flattened JSON object."""
        delays = ConvergenceDelays.from_json(data) if "filtered_x" in data else None
        return cls(x_mm=data["x_mm"], f_true_n=data["f_true_n"], delays=delays)


@dataclass(frozen=True)
class ExperimentsResult(JsonRecord):
    """Table II, Figs. 5–7: experiment-like grasps over noise seeds and contact points.

    ``max_abs_x_err_mm`` … ``max_abs_f_err_pct`` are statistics over seeds of each seed's
    value (:class:`SeedSummary`); ``worst_*`` are over every grasp.
    """

    seeds: int
    points_mm: list[float]
    push_deg: float
    servo_stiffness_nm_rad: float
    threshold_nm: float
    grasps: int
    n_valid: int
    n_detected: int
    n_false_alarms: int
    n_multi_event: int
    detection_delay_ms: Stats
    per_seed: list[SeedSummary]
    points: list[PointSummary]
    max_abs_x_err_mm: Stats
    mean_abs_x_err_mm: Stats
    max_abs_f_err_n: Stats
    max_abs_f_err_pct: Stats
    worst_abs_x_err_mm: float
    worst_abs_x_err_pct_l: float
    worst_abs_f_err_n: float
    worst_abs_f_err_pct: float
    max_tip_deflection_pct_l: float
    fig6: list[Fig6Row]
    fig6_delay_both_s: Stats
    fig6_delay_x_s: Stats
    delay_filtered_both_s: Stats
    delay_filtered_x_s: Stats
    delay_pipeline_both_s: Stats
    paper_mean_abs_x_err_mm: float


# --------------------------------------------------------------------------- sensitivity
@dataclass(frozen=True)
class SensitivityLevel(JsonRecord):
    """Errors at one gauge-offset level: statistics over seeds of the per-seed values."""

    offset_std_nm: float
    max_abs_x_err_mm: Stats
    mean_abs_x_err_mm: Stats
    max_abs_f_err_n: Stats


@dataclass(frozen=True)
class SensitivityResult(JsonRecord):
    """Errors against the gauge-offset σ (``seeds`` is absent when skipped)."""

    skipped: bool
    seeds: int | None = field(default=None, metadata=OMIT_NONE)
    levels: list[SensitivityLevel] = field(default_factory=list)


# --------------------------------------------------------------------------- noise
@dataclass(frozen=True)
class NoiseResult(JsonRecord):
    """The experiment-like sensor model and the noise measured on the Fig. 5 run."""

    gauge_noise_std_nm: float
    gauge_offset_std_nm: float
    gauge_adc_step_nm: float
    gauge_full_scale_nm: float
    imu_noise_std_deg: float
    encoder_quantisation: float
    raw_gamma1_std_hold_nm: float
    filtered_gamma1_std_hold_nm: float
    white_noise_filter_ratio: float
    rest_samples: int
    adc_bits_over_full_scale: float
    offset_force_error_std_n: float
    fig5_detection_delay_ms: float | None


# --------------------------------------------------------------------------- document
@dataclass(frozen=True)
class Meta(JsonRecord):
    """How the run was made: version, plan size, model constants quoted by the report."""

    version: str
    quick: bool
    out_name: str
    n_elements: int
    simulations: int
    length_mm: float
    settle_s: float
    fig4_hold_s: float
    fig5_point_m: float
    dwell_s: float
    x_zone_mm: float
    f_zone_n: float
    push_duration_s: float
    closing_rate_rad_s: float
    python: str
    wall_time_s: float | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class MethodScores(JsonRecord):
    """One estimator's scores over the comparison's grasps.

    Attributes
    ----------
    method : str
    time_to_point_s, time_to_force_s : Stats
        Time after first contact from which every sample is valid and within the band
        (the contact point's ±10 mm; the force's band); ``inf`` (null) if never.
    detection_delay_samples : Stats
    settled_point_error_mm, settled_force_error_n : Stats
        |settled estimate − truth| per grasp.
    worst_point_error_mm, worst_point_error_offsets_mm : float or None
        Worst settled |x_c error| without and with the offsets.
    missed : int
        Grasps without a valid settled estimate (or without an event).
    extra_events : int
        Events beyond one per grasp (false alarms or split contacts).
    coverage_point, coverage_force : tuple of float, or None
        Fraction of settled errors within k σ for each k of :data:`RELIABILITY_K`
        (the beaksense estimator only).
    times_to_point_s, times_to_force_s : tuple of float or None
        Per grasp (None: never).
    witness_point_error_mm : Stats or None
        |candidate nearest the truth − x_c| of the contact-mode frequency witness, over
        the events with a reliable fit (beaksense estimator only).
    witness_reliable, witness_consistent : int or None
        Events with a reliable frequency fit, and of those the ones consistent with the
        settled contact point.
    """

    method: str
    time_to_point_s: Stats
    time_to_force_s: Stats
    detection_delay_samples: Stats
    settled_point_error_mm: Stats
    settled_force_error_n: Stats
    worst_point_error_mm: float | None
    worst_point_error_offsets_mm: float | None
    missed: int
    extra_events: int
    coverage_point: tuple[float, ...] | None = None
    coverage_force: tuple[float, ...] | None = None
    times_to_point_s: tuple[float | None, ...] = ()
    times_to_force_s: tuple[float | None, ...] = ()
    witness_point_error_mm: Stats | None = None
    witness_reliable: int | None = None
    witness_consistent: int | None = None


@dataclass(frozen=True)
class ComparisonResult(JsonRecord):
    """The paper's and the beaksense estimator on the same grasps
    (:mod:`beaksense.report.comparison`)."""

    n_grasps: int
    seeds: int
    points_mm: tuple[float, ...]
    attitudes_deg: tuple[float, ...]
    noise: str
    offset_std_nm: float
    point_band_mm: float
    force_band_n: float
    force_band_fraction: float
    reliability_k: tuple[float, ...]
    paper: MethodScores
    beaksense: MethodScores


@dataclass(frozen=True)
class Metrics(JsonRecord):
    """Every result of a run: ``metrics.json`` without its ``summary``."""

    meta: Meta
    table1: Table1Result
    fig4: Fig4Result
    frequencies: FrequencyResult
    threshold: ThresholdResult
    experiments: ExperimentsResult
    noise: NoiseResult
    sensitivity: SensitivityResult
    comparison: ComparisonResult | None = None


__all__ = [
    "ComparisonResult",
    "ExperimentsResult",
    "Fig4Hold",
    "Fig4Result",
    "Fig6Row",
    "FreeMotionRun",
    "FrequencyResult",
    "GraspRecord",
    "Meta",
    "MethodScores",
    "Metrics",
    "NoiseResult",
    "PaperTable1Values",
    "PaperTable2Values",
    "PointSummary",
    "SeedSummary",
    "SensitivityLevel",
    "SensitivityResult",
    "Table1Result",
    "Table1Row",
    "ThresholdResult",
]
