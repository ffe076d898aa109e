"""The grasp controller's settings: its constants from a configuration, the approach rate,
and the pipeline's configuration under force control (:mod:`beaksense.control.grasp`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from beaksense.control.damping import free_modal_mass_kg, phase_table
from beaksense.control.schedule import (
    DEFLECTION_LIMIT_FRACTION,
    plant_gain_n_per_rad,
    validity_limit_fraction,
)
from beaksense.model.modes import (
    contact_frequencies,
    free_cantilever_frequencies,
    free_cantilever_roots,
)

#: The approach's closing rate is at most F_ref times this [rad/(s·N)]
#: (:func:`approach_rate_rad_s`)...
APPROACH_RATE_PER_N = 0.9
#: ... and at most this force rate [N/s] over the plant gain at x2.
APPROACH_FORCE_RATE_N_PER_S = 0.6
#: ... and never under this many encoder counts per period of the beam's first free mode.
APPROACH_FLOOR_COUNTS = 2.0


@dataclass(frozen=True)
class ControlSettings:
    """The controller's constants (SI units; see the ``[control]`` keys).

    Attributes
    ----------
    sample_period_s : float
        T [s].
    force_n, force_limit_n : float
        Setpoint F_ref and hard force limit [N].
    closing_rate_rad_s, release_rate_rad_s, max_rate_rad_s : float
        Approach rate, release rate and the rate limit while regulating [rad/s].
    loop_time_constant_s : float
        τ of the force loop [s].
    force_filter_rad_s : float
        Bandwidth of the first-order low-pass on F̂ inside the loop [rad/s].
    invalid_hold_s : float
        Longest hold on invalid estimates in contact before releasing [s].
    min_angle_rad, open_angle_rad : float
        Command range: fully closed, and the angle the release opens to [rad].
    flexural_rigidity_nm2, compliance_rad_per_nm : float
        EI [N·m²] and servo compliance c [rad/(N·m)] of the gain schedule.
    length_m, x2_m : float
        L and the start of the grasp zone [m] (the schedule's x̂_c is clipped to [x2, L]).
    deflection_limit_fraction : float
        Largest linear tip deflection / L of an estimate the estimator keeps valid (0.10
        with the linear statics, :func:`beaksense.control.schedule.validity_limit_fraction`
        otherwise); the setpoint is capped below it.
    moment_range_nm : float
        The gauges' full scale ``[gauges] range_nm`` [N·m]: the setpoint keeps F x_c within
        ``MOMENT_RANGE_FRACTION`` of it (inf: no cap).
    mode_damping_gain : float
        K of the contact-mode damper (:mod:`beaksense.control.damping`); 0 turns it off.
    tracking_tolerance_rad : float
        Slack on the span of the last commands within which θm must stay [rad]
        (:class:`beaksense.control.safety.MotorTracker`).
    approach_floor_rad_s : float
        The slowest approach [rad/s] (:func:`approach_rate_rad_s`).
    mode_points_m, mode_frequencies_rad_s, mode_phases_rad : tuple of float
        The grid of x_c [m], the first contact mode's ω1 [rad/s] there and the damper's
        phase φ [rad] (phases empty: no damper).
    mode_masses_kg : tuple of float
        The beam's first free mode's modal mass at each grid point [kg]
        (:func:`beaksense.control.damping.free_modal_mass_kg`) ...
    free_frequency_rad_s : float
        ... and that mode's ω_f [rad/s]: with a compliant object the damper rings at the
        mode between the two (:func:`beaksense.control.damping.series_frequency_rad_s`).
    """

    sample_period_s: float
    force_n: float
    force_limit_n: float
    closing_rate_rad_s: float
    release_rate_rad_s: float
    max_rate_rad_s: float
    loop_time_constant_s: float
    force_filter_rad_s: float
    invalid_hold_s: float
    min_angle_rad: float
    open_angle_rad: float
    flexural_rigidity_nm2: float
    compliance_rad_per_nm: float
    length_m: float
    x2_m: float
    deflection_limit_fraction: float = DEFLECTION_LIMIT_FRACTION
    moment_range_nm: float = math.inf
    mode_damping_gain: float = 0.0
    tracking_tolerance_rad: float = 0.006
    approach_floor_rad_s: float = 0.0
    mode_points_m: tuple[float, ...] = ()
    mode_frequencies_rad_s: tuple[float, ...] = ()
    mode_phases_rad: tuple[float, ...] = ()
    mode_masses_kg: tuple[float, ...] = ()
    free_frequency_rad_s: float = math.nan

    @classmethod
    def from_config(cls, cfg: Any, **overrides: float) -> ControlSettings:
        """Settings from a :class:`beaksense.config.SensorConfig` (``[control]`` and the beam);
        keyword ``overrides`` replace single values (e.g. ``force_n=0.5``)."""
        c = cfg.control
        values = {
            "sample_period_s": cfg.estimator.sample_period_s,
            "force_n": c.force_n,
            "force_limit_n": c.force_limit_n,
            "closing_rate_rad_s": c.closing_rate_rad_s,
            "release_rate_rad_s": c.release_rate_rad_s,
            "max_rate_rad_s": c.max_rate_rad_s,
            "loop_time_constant_s": c.loop_time_constant_s,
            "force_filter_rad_s": c.force_filter_rad_s,
            "invalid_hold_s": c.invalid_hold_s,
            "min_angle_rad": c.min_angle_rad,
            "open_angle_rad": c.open_angle_rad,
            "flexural_rigidity_nm2": cfg.flexural_rigidity_nm2,
            "compliance_rad_per_nm": cfg.estimator.servo_compliance_rad_per_nm,
            "length_m": cfg.length_m,
            "x2_m": cfg.gauges.x2_m,
            "deflection_limit_fraction": validity_limit_fraction(cfg.estimator.statics),
            "moment_range_nm": cfg.gauges.range_nm,
            "tracking_tolerance_rad": c.tracking_tolerance_rad,
            "approach_floor_rad_s": _approach_floor_rad_s(cfg),
        }
        values.update(overrides)
        tables: dict[str, Any] = _mode_tables(cfg, float(values["compliance_rad_per_nm"]))
        gain = float(c.mode_damping_gain) if tables["mode_phases_rad"] else 0.0
        gain = float(overrides.get("mode_damping_gain", gain))
        floats: dict[str, Any] = {
            k: float(v) for k, v in values.items() if k != "mode_damping_gain"
        }
        return cls(
            **floats,
            mode_damping_gain=gain,
            **tables,
        )


def _approach_floor_rad_s(cfg: Any) -> float:
    """The slowest approach [rad/s]: :data:`APPROACH_FLOOR_COUNTS` encoder counts per
    period of the beam's first free mode (clamped at the hub). The free-motion model
    reads each count as a step of the hub, and counts that come near that mode's frequency
    ring it: on the prototype (2.09 mrad a count, 10.9 Hz) the residue of a free approach
    reached 5 mN·m at 0.025 rad/s (16 seeds: under 2.9 mN·m at 0.05–0.1 rad/s)."""

    beta = float(free_cantilever_roots(1)[0]) / cfg.length_m
    omega = beta * beta * math.sqrt(cfg.flexural_rigidity_nm2 / cfg.linear_density_kg_m)
    return APPROACH_FLOOR_COUNTS * cfg.calibration.rad_per_count * omega / (2.0 * math.pi)


def _mode_tables(cfg: Any, compliance_rad_per_nm: float) -> dict[str, Any]:
    """The first contact mode's grid (41 points over [x2, L]): ω1 of the beam clamped at
    the hub and pinned at x_c, and the damper's identified phase there (empty without one
    for this servo compliance: the damper stays off; the force law's engagement ramp and
    ramp uses ω1 whatever the servo); the first free mode's ω_f and its modal mass at each
    point (for a compliant object's mode)."""

    x2, L = cfg.gauges.x2_m, cfg.length_m
    xs = tuple(x2 + (L - x2) * i / 40 for i in range(41))
    ws = tuple(float(contact_frequencies(cfg, x, 1)[0]) for x in xs)
    ps = phase_table(xs, ws, compliance_rad_per_nm)
    beta = float(free_cantilever_roots(1)[0])
    rho = cfg.linear_density_kg_m
    return {
        "mode_points_m": xs,
        "mode_frequencies_rad_s": ws,
        "mode_phases_rad": ps or (),
        "mode_masses_kg": tuple(free_modal_mass_kg(x, L, rho, beta) for x in xs),
        "free_frequency_rad_s": float(free_cantilever_frequencies(cfg, 1)[0]),
    }


def approach_rate_rad_s(settings: ControlSettings, force_n: float) -> float:
    """The approach's closing rate [rad/s] for a setpoint ``force_n``: ``closing_rate_rad_s``,
    but at most

    * ``force_n`` · :data:`APPROACH_RATE_PER_N`: the impact's force spike (on the
      integrator's internal steps) grows with the closing speed, 0.92 N per rad/s at its
      worst over the grasp zone (250 mm, both servos), so a light setpoint approaches slowly
      enough to keep it under 1.5 F_ref (0.83 F_ref here); and so does the ring of the first
      contact mode the impact leaves, which the loop cannot damp where the estimate hardly
      sees it (a compliant object near the hub, docs/control.md): at 0.05 N (the floor
      below, 0.045 rad/s, against 0.07 at 1.4 rad/(s·N)) it settled on 200 N/m at 110 mm
      with the compliant servo in 0.50 s instead of 0.86 s (tuning grid);
    * :data:`APPROACH_FORCE_RATE_N_PER_S` / G(x2): after the first touch the force builds at
      G(x_c) times the closing rate until the impact is detected, and the plant gain at the
      hub end of the zone, G(x2), is 4.5× larger with a rigid servo than with the
      prototype's compliant one;

    and never under ``approach_floor_rad_s``, where the encoder's counts come at less than
    twice the beam's first free mode and the free-motion residue they leave rises to the
    impact threshold."""
    s = settings
    rate = s.closing_rate_rad_s
    spike = force_n * APPROACH_RATE_PER_N
    build = APPROACH_FORCE_RATE_N_PER_S / plant_gain_n_per_rad(
        s.x2_m, s.flexural_rigidity_nm2, s.compliance_rad_per_nm
    )
    rate = spike if spike < rate else rate
    rate = build if build < rate else rate
    floor = s.approach_floor_rad_s
    return rate if rate > floor else (floor if floor < s.closing_rate_rad_s else rate)


def pipeline_config(cfg: Any) -> Any:
    """The configuration the streaming pipeline runs with under force control: the fixed
    impact rule at ``[control] impact_threshold_nm``, and a release force of at most half
    the force that rule detects at the tip, γ / (2L).

    A fixed rule detects at a known moment γ — a force γ/x_c — which the approach's rate
    schedule is built around; the approach the controller makes is slow and smooth, and the
    free-motion observer's innovation at gauge 1 stays well under a low fixed threshold.
    """
    gamma = cfg.control.impact_threshold_nm
    # a contact is detected once F x_c > γ, at the tip from γ/L (13 mN with the defaults);
    # the pipeline must not take such a first touch for a release
    release = min(cfg.estimator.release_force_n, 0.5 * gamma / cfg.length_m)
    return cfg.with_values(
        estimator__impact_method="fixed",
        estimator__impact_threshold_nm=gamma,
        estimator__release_force_n=release,
    )


__all__ = [
    "APPROACH_FLOOR_COUNTS",
    "APPROACH_FORCE_RATE_N_PER_S",
    "APPROACH_RATE_PER_N",
    "ControlSettings",
    "approach_rate_rad_s",
    "pipeline_config",
]
