"""Assess a sensor design: accuracy, frequencies against sampling, filter, threshold, limits.

:func:`assess_design` gathers for one configuration and noise model what a designer needs
before building: the predicted 1σ contact-point and force errors over the grasp zone
(:mod:`beaksense.design.accuracy`), the first contact-mode frequency range against the
Nyquist frequency π/T (aliasing), the recommended low-pass cut-off ω1,min/7 and the delay
it implies, the impact threshold by the paper's rule (IV-A: the largest free-motion
residue + 50 %, here on simulated free motions with the noise model), the largest force
before the 10 % deflection limit, the beam's mass and first free frequency, and warnings
that name each problem. :meth:`DesignAssessment.figure` draws it on one page.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.design.accuracy import (
    NoiseLevels,
    PushForce,
    auto_zero_offset_covariance,
    auto_zero_residue_std,
    deflection_limited_force_n,
    design_errors,
    predicted_bias,
)
from beaksense.estimation.impact import calibrate_threshold
from beaksense.extras import require
from beaksense.model.modes import (
    contact_frequency_table,
    first_mode_range,
    free_cantilever_frequencies,
)
from beaksense.sim.scenarios import free_motion_set
from beaksense.sim.sensors import SensorModel
from beaksense.sim.simulator import SimulationParams

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: ω1,min / ωc of the recommended cut-off (the paper's "about seven times lower").
CUTOFF_FACTOR = 7.0
#: A cut-off above ω1,min / this lets the contact vibration through (warning).
CUTOFF_WARNING_FACTOR = 5.0
#: Contact points of the tables and the figure.
GRID_POINTS = 41
#: The auto-zero's open-loop residues this many times the gauges' noise (the IMU's noise
#: through the free-motion model) make its clip decorrelate the two offsets (warning).
RESIDUE_WARNING_FACTOR = 30.0


def nyquist_rad_s(sample_period_s: float) -> float:
    """Nyquist frequency π/T [rad/s]."""
    return math.pi / sample_period_s


@dataclass
class DesignAssessment:
    """The checks of one design (see :func:`assess_design`); SI units.

    Attributes
    ----------
    cfg : SensorConfig
    noise_label : str
        The noise model's name as given.
    noise : NoiseLevels
    push : PushForce
        The force model of the grasp.
    points_m : ndarray
        Contact points over the grasp zone (x2, L].
    force_n : ndarray
        Expected force at each point (push model).
    point_std_m, force_std_n : dict of str -> ndarray
        Predicted 1σ per estimator method (``"paper"``, ``"beaksense"``).
    force_limit_n : ndarray
        Largest force at each point before the 10 % deflection limit.
    omega1_rad_s, omega2_rad_s : ndarray
        First two contact-mode frequencies at each point.
    omega1_min_rad_s, omega1_max_rad_s : float
        Range of the first contact mode over the grasp zone [x2, L].
    free_omega1_rad_s : float
        First free-cantilever frequency.
    nyquist_rad_s : float
    recommended_cutoff_rad_s : float
        ω1,min / 7.
    threshold_nm : float or None
        γ by the paper's rule on simulated free motion (None if not computed).
    nearest_contact_m : float or None
        The nearest expected contact the user gave.
    free_motion_s : float or None
        Free motion before a grasp the beaksense auto-zero learns its offsets over.
    point_bias_m : ndarray or None
        The beaksense estimate's systematic error of x_c from its statics at each point
        (:func:`~beaksense.design.accuracy.predicted_bias`).
    offset_covariance_nm2 : ndarray or None
        Covariance of the auto-zero's offsets (2×2) [N²·m²].
    residue_std_nm : (float, float) or None
        Per-sample 1σ of the auto-zero's open-loop residues [N·m].
    warnings : list of str
    """

    cfg: SensorConfig
    noise_label: str
    noise: NoiseLevels
    push: PushForce
    points_m: NDArray[np.float64]
    force_n: NDArray[np.float64]
    point_std_m: dict[str, NDArray[np.float64]]
    force_std_n: dict[str, NDArray[np.float64]]
    force_limit_n: NDArray[np.float64]
    omega1_rad_s: NDArray[np.float64]
    omega2_rad_s: NDArray[np.float64]
    omega1_min_rad_s: float
    omega1_max_rad_s: float
    free_omega1_rad_s: float
    nyquist_rad_s: float
    recommended_cutoff_rad_s: float
    threshold_nm: float | None
    nearest_contact_m: float | None
    free_motion_s: float | None = None
    point_bias_m: NDArray[np.float64] | None = None
    offset_covariance_nm2: NDArray[np.float64] | None = None
    residue_std_nm: tuple[float, float] | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def mass_kg(self) -> float:
        """Beam mass ρ L [kg]."""
        return self.cfg.linear_density_kg_m * self.cfg.length_m

    @property
    def cutoff_delay_s(self) -> float:
        """Time constant 1/ωc of the recommended filter [s] (its delay at low frequency)."""
        return 1.0 / self.recommended_cutoff_rad_s

    @property
    def _free_label(self) -> str:
        s = self.free_motion_s
        return "a long free motion" if s is None else f"{s:g} s of free motion"

    def worst_point_std_m(self, method: str) -> float:
        """Largest predicted 1σ of x_c over the grasp zone for ``method``."""
        return float(np.max(self.point_std_m[method]))

    def _bias(self, i: int) -> float:
        b = self.point_bias_m
        return 0.0 if b is None else float(b[i])

    def config_values(self) -> dict[str, dict[str, float]]:
        """What ``--write`` puts into the configuration: cut-off and threshold."""
        values = {"cutoff_rad_s": round(self.recommended_cutoff_rad_s, 3)}
        if self.threshold_nm is not None:
            values["impact_threshold_nm"] = float(f"{self.threshold_nm:.4g}")
        return {"estimator": values}

    def format(self, rows: int = 9) -> str:
        """The assessment as text: summary lines, a table over the zone, the warnings."""
        cfg = self.cfg
        L, x2 = cfg.length_m, cfg.gauges.x2_m
        est = cfg.estimator
        n = self.noise
        lines = [
            f"# beaksense design: {cfg.source}, noise {self.noise_label!r}",
            f"beam: L = {L * 1e3:.1f} mm, EI = {cfg.flexural_rigidity_nm2:.4g} N·m², "
            f"mass = {self.mass_kg * 1e3:.3g} g, first free frequency = "
            f"{self.free_omega1_rad_s:.1f} rad/s",
            f"noise per sample: gauge 1σ = {n.gauge1_std_nm:.3g}, {n.gauge2_std_nm:.3g} N·m "
            f"(quantisation included), θu 1σ = {n.attitude_std_rad:.3g} rad",
            f"grasp: push {math.degrees(self.push.push_rad):.3g}° past contact, servo k_s = "
            f"{self.push.servo_stiffness_nm_rad:g} N·m/rad",
            f"contact mode 1 over the grasp zone [{x2 * 1e3:.2f}, {L * 1e3:.1f}] mm: "
            f"[{self.omega1_min_rad_s:.1f}, {self.omega1_max_rad_s:.1f}] rad/s; Nyquist "
            f"π/T = {self.nyquist_rad_s:.1f} rad/s (T = {est.sample_period_s * 1e3:g} ms)",
            f"recommended cut-off: ω1,min/{CUTOFF_FACTOR:g} = "
            f"{self.recommended_cutoff_rad_s:.2f} rad/s, delay 1/ωc = "
            f"{self.cutoff_delay_s * 1e3:.0f} ms (95 % settled after "
            f"{3e3 * self.cutoff_delay_s:.0f} ms); configured {est.cutoff_rad_s:g} rad/s",
        ]
        if self.threshold_nm is None:
            lines.append(
                "impact threshold: γ = max free-motion residue + 50 % (not computed: "
                "--no-threshold)"
            )
        else:
            lines.append(
                f"impact threshold: γ = max free-motion residue + 50 % = "
                f"{self.threshold_nm:.4g} N·m (simulated free moves at 0.5–2 rad/s, "
                f"attitudes 0, ±30°, this noise; configured {est.impact_threshold_nm:g} N·m)"
            )
        i_lim = int(np.argmin(self.force_limit_n))
        lines.append(
            f"largest force before the 10 % deflection limit: "
            f"{self.force_limit_n[i_lim]:.3g} N at x_c = {self.points_m[i_lim] * 1e3:.0f} mm, "
            f"{self.force_limit_n[0]:.3g} N at {self.points_m[0] * 1e3:.0f} mm"
        )
        lines.append(
            f"worst predicted 1σ of x_c: {self.worst_point_std_m('paper') * 1e3:.3g} mm "
            f"(paper), {self.worst_point_std_m('beaksense') * 1e3:.3g} mm (beaksense, "
            f"offsets auto-zeroed over {self._free_label}); method configured: {est.method}"
        )
        cov, res = self.offset_covariance_nm2, self.residue_std_nm
        if cov is not None and res is not None and cov[0, 0] > 0.0:
            b1, b2 = math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])
            servo = "compliant" if est.servo_compliance_rad_per_nm > 0.0 else "rigid"
            lines.append(
                f"auto-zero: offsets 1σ {b1 * 1e6:.3g}, {b2 * 1e6:.3g} µN·m, correlation "
                f"{cov[0, 1] / (b1 * b2):.2f}; its residues {res[0] * 1e3:.3g}, "
                f"{res[1] * 1e3:.3g} mN·m per sample (the IMU's noise through the "
                f"free-motion model, {servo} servo)"
            )
        lines.append(
            f"the estimator reports σ with its model's own in quadrature: "
            f"{est.model_point_std_m * 1e3:g} mm, {est.model_force_std_fraction * 100:g} % of F; "
            f"bias bks: the systematic error of x_c with statics {est.statics!r}"
        )
        lines.append("")
        lines.append(
            f"{'x_c [mm]':>9} {'F [N]':>7} {'F_lim [N]':>9} {'w1 [rad/s]':>10} "
            f"{'σx paper':>9} {'σx bks':>8} {'σF paper':>9} {'σF bks':>8} {'bias bks':>8}"
            "   (σx, bias [mm], σF [mN])"
        )
        idx = np.unique(np.linspace(0, self.points_m.size - 1, rows).round().astype(int))
        for i in idx:
            lines.append(
                f"{self.points_m[i] * 1e3:9.1f} {self.force_n[i]:7.3f} "
                f"{self.force_limit_n[i]:9.3f} {self.omega1_rad_s[i]:10.1f} "
                f"{self.point_std_m['paper'][i] * 1e3:9.3f} "
                f"{self.point_std_m['beaksense'][i] * 1e3:8.3f} "
                f"{self.force_std_n['paper'][i] * 1e3:9.3f} "
                f"{self.force_std_n['beaksense'][i] * 1e3:8.3f} "
                f"{self._bias(i) * 1e3:8.3f}"
            )
        lines.append("")
        if self.warnings:
            lines.extend(f"warning: {w}" for w in self.warnings)
        else:
            lines.append("no warnings")
        return "\n".join(lines)

    def figure(self) -> Figure:
        """One page, four panels: σ_x and σ_F over x_c; ω1, ω2 against Nyquist and the
        cut-off; expected force against the deflection limit."""

        Figure = require("matplotlib.figure", "the design figures").Figure

        fig = Figure(figsize=(8.27, 7.5))
        axes = fig.subplots(2, 2)
        mm = self.points_m * 1e3
        ax = axes[0, 0]
        for method, style in (("paper", "-"), ("beaksense", "--")):
            ax.plot(mm, self.point_std_m[method] * 1e3, style, label=method)
        ax.set_ylabel("predicted 1σ of x_c [mm]")
        ax.set_title("contact point", fontsize=9)
        ax = axes[0, 1]
        for method, style in (("paper", "-"), ("beaksense", "--")):
            ax.plot(mm, self.force_std_n[method] * 1e3, style, label=method)
        ax.set_ylabel("predicted 1σ of F [mN]")
        ax.set_title("force", fontsize=9)
        ax = axes[1, 0]
        ax.plot(mm, self.omega1_rad_s, label="ω1 (contact)")
        ax.plot(mm, self.omega2_rad_s, label="ω2 (contact)", color="tab:purple")
        ax.axhline(self.nyquist_rad_s, color="tab:red", ls="--", label="Nyquist π/T")
        ax.axhline(
            CUTOFF_WARNING_FACTOR * self.cfg.estimator.cutoff_rad_s,
            color="0.4",
            ls=":",
            label=f"{CUTOFF_WARNING_FACTOR:g} × configured ωc",
        )
        ax.set_ylabel("ω [rad/s]")
        ax.set_title("contact-mode frequencies", fontsize=9)
        ax = axes[1, 1]
        ax.plot(mm, self.force_n, label="expected (push)")
        ax.plot(mm, self.force_limit_n, color="tab:red", ls="--", label="10 % deflection limit")
        ax.set_yscale("log")
        ax.set_ylabel("force [N]")
        ax.set_title("force and validity limit", fontsize=9)
        for a in axes.flat:
            a.set_xlabel("contact point x_c [mm]")
            a.grid(alpha=0.3)
            a.legend(fontsize=7)
        fig.suptitle(
            f"beaksense design: {self.cfg.source} — noise {self.noise_label!r}", fontsize=10
        )
        fig.tight_layout()
        return fig


def threshold_by_rule(
    cfg: SensorConfig,
    sensors: SensorModel,
    on_step: Callable[[], None] | None = None,
) -> float:
    """The paper's rule (IV-A) on simulated free motion: γ = 1.5 max |Γ1 − Γ1^p| over
    free closing and opening moves at 0.5, 1 and 2 rad/s and attitudes 0, ±30°
    (:func:`beaksense.sim.scenarios.free_motion_set`), read through ``sensors``."""

    runs = free_motion_set(cfg, params=SimulationParams(sensors=sensors))

    def recordings():
        for run in runs:
            yield run.recording
            if on_step is not None:
                on_step()

    return calibrate_threshold(cfg, recordings())


def assess_design(
    cfg: SensorConfig,
    sensors: SensorModel,
    *,
    noise_label: str = "",
    push: PushForce | None = None,
    nearest_contact_m: float | None = None,
    threshold: bool = True,
    on_step: Callable[[], None] | None = None,
    free_motion_s: float | None = 1.0,
) -> DesignAssessment:
    """All the checks of one design (see the module docstring).

    Parameters
    ----------
    cfg : SensorConfig
    sensors : SensorModel
        The noise model.
    noise_label : str
        Its name, for the output.
    push : PushForce, optional
        Force model of the grasp (default 10°, k_s = 0.6 N·m/rad: the paper's experiment).
    nearest_contact_m : float, optional
        The nearest contact point the application expects; a warning if x2 lies beyond.
    threshold : bool
        Simulate free motion for the threshold rule (18 FE runs, a few seconds).
    on_step : callable, optional
        Called after each free-motion run (a progress bar).
    free_motion_s : float or None
        Free motion before a grasp, for the beaksense method's online offsets
        (:func:`~beaksense.design.accuracy.auto_zero_offset_covariance`; None: a long one).
    """

    push = push or PushForce()
    noise = NoiseLevels.from_sensor_model(sensors)
    L, x2 = cfg.length_m, cfg.gauges.x2_m
    T = cfg.estimator.sample_period_s
    points = np.linspace(x2 + 0.005 * (L - x2), L, GRID_POINTS)
    sx, sf = {}, {}
    for method in ("paper", "beaksense"):
        force, sx[method], sf[method] = design_errors(
            cfg, noise, points, push, method=method, free_motion_s=free_motion_s
        )
    bks = cfg.with_values(estimator__method="beaksense")
    bias, _ = predicted_bias(bks, points, force)
    cov = auto_zero_offset_covariance(bks, noise, free_motion_s)
    residues = auto_zero_residue_std(bks, noise) if cov[0, 0] > 0.0 else None
    freqs = contact_frequency_table(cfg, points / L, 2)
    w_min, w_max, lam_max = first_mode_range(cfg, x2 / L, 1.0)
    nyq = nyquist_rad_s(T)
    limit = deflection_limited_force_n(cfg, points)
    gamma = threshold_by_rule(cfg, sensors, on_step) if threshold else None
    a = DesignAssessment(
        cfg=cfg,
        noise_label=noise_label,
        noise=noise,
        push=push,
        points_m=points,
        force_n=force,
        point_std_m=sx,
        force_std_n=sf,
        force_limit_n=limit,
        omega1_rad_s=freqs[:, 0],
        omega2_rad_s=freqs[:, 1],
        omega1_min_rad_s=w_min,
        omega1_max_rad_s=w_max,
        free_omega1_rad_s=float(free_cantilever_frequencies(cfg, 1)[0]),
        nyquist_rad_s=nyq,
        recommended_cutoff_rad_s=w_min / CUTOFF_FACTOR,
        threshold_nm=gamma,
        nearest_contact_m=nearest_contact_m,
        free_motion_s=free_motion_s,
        point_bias_m=bias,
        offset_covariance_nm2=cov,
        residue_std_nm=residues,
    )
    a.warnings.extend(design_warnings(a, lam_max))
    return a


def aliasing_warning(cfg: SensorConfig) -> str | None:
    """The aliasing warning for ``cfg``, or None: the first contact mode somewhere in the
    grasp zone above the Nyquist frequency π/T (shared by ``beaksense frequencies``)."""

    L, x2 = cfg.length_m, cfg.gauges.x2_m
    T = cfg.estimator.sample_period_s
    nyq = nyquist_rad_s(T)
    _, w_max, _ = first_mode_range(cfg, x2 / L, 1.0)
    if w_max <= nyq:
        return None
    ratios = np.linspace(x2 / L, 1.0, 201)
    w1 = contact_frequency_table(cfg, ratios, 1)[:, 0]
    over = ratios[w1 > nyq] * L * 1e3
    where = f"x_c in [{over.min():.0f}, {over.max():.0f}] mm" if over.size else "near its maximum"
    return (
        f"aliasing: the first contact mode reaches {w_max:.0f} rad/s, above the Nyquist "
        f"frequency π/T = {nyq:.0f} rad/s of the {T * 1e3:g} ms sampling ({where}); the "
        "digital low-pass cannot remove a vibration that aliases into its pass band — sample "
        "faster, add an analogue anti-aliasing filter, or use a softer/longer/heavier rod"
    )


def design_warnings(a: DesignAssessment, lam_max: float = math.nan) -> list[str]:
    """The warnings of an assessment, each naming the problem."""
    cfg = a.cfg
    est = cfg.estimator
    L, x2 = cfg.length_m, cfg.gauges.x2_m
    out = []
    alias = aliasing_warning(cfg)
    if alias:
        out.append(alias)
    if a.free_omega1_rad_s > a.nyquist_rad_s:
        out.append(
            f"aliasing: the first free mode ({a.free_omega1_rad_s:.0f} rad/s) is above the "
            f"Nyquist frequency ({a.nyquist_rad_s:.0f} rad/s); the impact detector's "
            "free-motion model cannot follow it"
        )
    if est.cutoff_rad_s > a.omega1_min_rad_s / CUTOFF_WARNING_FACTOR:
        out.append(
            f"cut-off: the configured ωc = {est.cutoff_rad_s:g} rad/s is above ω1,min/"
            f"{CUTOFF_WARNING_FACTOR:g} = {a.omega1_min_rad_s / CUTOFF_WARNING_FACTOR:.1f} "
            f"rad/s; the contact vibration passes the filter (recommended "
            f"{a.recommended_cutoff_rad_s:.2f} rad/s)"
        )
    if a.nearest_contact_m is not None and x2 > a.nearest_contact_m:
        out.append(
            f"x2 = {x2 * 1e3:.1f} mm is beyond the nearest expected contact "
            f"{a.nearest_contact_m * 1e3:.1f} mm: contacts before x2 read as x2 (the grasp "
            "zone starts at x2); move the second gauge closer to the base"
        )
    if a.nearest_contact_m is not None and a.nearest_contact_m > L:
        out.append(
            f"the nearest expected contact {a.nearest_contact_m * 1e3:.1f} mm lies beyond "
            f"the beam's end L = {L * 1e3:.1f} mm"
        )
    over = a.force_n > a.force_limit_n
    if over.any():
        pts = a.points_m[over] * 1e3
        out.append(
            f"deflection: the expected push force exceeds the 10 % deflection limit for x_c in "
            f"[{pts.min():.0f}, {pts.max():.0f}] mm; estimates there are invalid — push less "
            "or use a stiffer rod"
        )
    res = a.residue_std_nm
    gauge = max(a.noise.gauge1_std_nm, a.noise.gauge2_std_nm)
    if res is not None and gauge > 0.0 and max(res) > RESIDUE_WARNING_FACTOR * gauge:
        out.append(
            f"auto-zero: its open-loop residues ({max(res) * 1e3:.3g} mN·m per sample) are "
            f"{max(res) / gauge:.0f}× the gauges' noise — the IMU's noise through the "
            "free-motion model; the auto-zero clips each gauge's residue on its own, which "
            "decorrelates the two offsets beyond this prediction (σ up to 2.6× larger, "
            "benchmarks/design-mc.md): configure the servo's compliance "
            "(servo_compliance_rad_per_nm), or a quieter IMU"
        )
    worst = a.worst_point_std_m(est.method)
    if worst > 0.1 * (L - x2):
        out.append(
            f"accuracy: the predicted 1σ of x_c reaches {worst * 1e3:.3g} mm, over 10 % of the "
            "grasp zone; a larger x2, a stiffer rod or a lower-noise gauge helps"
        )
    return out


__all__ = [
    "CUTOFF_FACTOR",
    "CUTOFF_WARNING_FACTOR",
    "RESIDUE_WARNING_FACTOR",
    "DesignAssessment",
    "aliasing_warning",
    "assess_design",
    "design_warnings",
    "nyquist_rad_s",
    "threshold_by_rule",
]
