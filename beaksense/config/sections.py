"""The sections of a configuration file other than ``[estimator]``: the dataclasses of
``[beam]``, ``[gauges]``, ``[environment]``, ``[calibration]`` and ``[control]``, each key
with its default, unit, meaning and bounds (:func:`~beaksense.config.keyspec._key`), and
their derived quantities (ρ, m, I, EI, the encoder's angle per count).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from beaksense.config.keyspec import (
    _ANY_VALUE,
    _DENSEST_REASON,
    _FILTER,
    _FILTER_REASON,
    _FORCE_RANGE,
    _FORCE_REASON,
    _GAIN,
    _GAIN_REASON,
    _LENGTH,
    _RANGE,
    _RATE,
    _RATE_REASON,
    _SPAN,
    DENSEST_KG_M3,
    LARGEST_RAW_UNITS,
    DerivedBound,
    _key,
)

STANDARD_GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class BeamConfig:
    """The flexible beam (upper mandible): uniform Euler–Bernoulli beam, clamped at the hub."""

    length_m: float = _key(
        0.300,
        "m",
        "Free length L of the flexible beam.",
        maximum=10.0,
        reason=(
            "a beam over 10 m (33 times the prototype) is no beak: the statics and the "
            "simulator's mesh are sized for a hand-sized cantilever"
        ),
    )
    mass_kg: float | None = _key(
        0.0055,
        "kg",
        "Beam mass m (alternative: linear_density_kg_m).",
        maximum=DerivedBound(
            "22600 kg/m³ × π (length_m / 4)² / 4 × length_m",
            lambda cfg: DENSEST_KG_M3 * math.pi * cfg.length_m**3 / 64.0,
        ),
        reason=_DENSEST_REASON,
    )
    linear_density_kg_m: float | None = _key(
        None,
        "kg/m",
        "Linear density ρ (alternative to mass_kg).",
        maximum=DerivedBound(
            "22600 kg/m³ × π (length_m / 4)² / 4",
            lambda cfg: DENSEST_KG_M3 * math.pi * cfg.length_m**2 / 64.0,
        ),
        reason=_DENSEST_REASON,
    )
    diameter_m: float | None = _key(
        0.0043,
        "m",
        "Diameter of the solid circular section.",
        maximum=DerivedBound("length_m / 4", lambda cfg: cfg.length_m / 4.0),
        reason=(
            "a beam shorter than four diameters is not slender: shear, not bending, sets its "
            "deflection and the beam statics do not hold"
        ),
    )
    second_moment_m4: float | None = _key(
        None,
        "m^4",
        "Second moment of area I (alternative to diameter_m).",
        maximum=DerivedBound(
            "π (length_m / 4)⁴ / 64", lambda cfg: math.pi * (cfg.length_m / 4.0) ** 4 / 64.0
        ),
        reason="the solid circle of diameter L/4 has this: a stiffer section is not a slender beam",
    )
    youngs_modulus_pa: float = _key(
        3.33e9,
        "Pa",
        "Young's modulus E.",
        maximum=1e13,
        reason=(
            "over eight times diamond's 1.2 TPa: no material, and stiff enough for any "
            "rigid-beam limit (ω₁ in the kHz)"
        ),
    )

    @property
    def linear_density(self) -> float:
        """ρ [kg/m], from ``linear_density_kg_m`` or ``mass_kg / length_m``."""
        if self.linear_density_kg_m is not None:
            return self.linear_density_kg_m
        assert self.mass_kg is not None
        return self.mass_kg / self.length_m

    @property
    def mass(self) -> float:
        """m = ρ L [kg]."""
        return self.linear_density * self.length_m

    @property
    def second_moment(self) -> float:
        """I [m⁴], from ``second_moment_m4`` or π d⁴ / 64 for a solid circle."""
        if self.second_moment_m4 is not None:
            return self.second_moment_m4
        assert self.diameter_m is not None
        return math.pi * self.diameter_m**4 / 64.0

    @property
    def flexural_rigidity(self) -> float:
        """EI [N·m²]."""
        return self.youngs_modulus_pa * self.second_moment


@dataclass(frozen=True)
class GaugeConfig:
    """Strain gauge positions along the beam, measured from the clamp."""

    x1_m: float = _key(
        0.0,
        "m",
        "Position of the base gauge.",
        strictly_positive=False,
        maximum=_LENGTH,
        reason="a gauge beyond the free end is not on the beam",
    )
    x2_m: float = _key(
        0.07875,
        "m",
        "Position of the second gauge; lower end of the grasp zone.",
        maximum=_LENGTH,
        reason="a gauge beyond the free end is not on the beam",
    )
    range_nm: float = _key(
        0.75,
        "N·m",
        "Full-scale range of each gauge: a reading |Γ1| or |Γ2| at or beyond it is an "
        "invalid sample (saturated: flagged, held over, never an impact; force control keeps "
        "F x_c within 90 % of it). The default is far above what the "
        "prototype's rod bears (0.75 N·m bends its surface to 96 MPa).",
        maximum=1000.0,
        reason=(
            "a kN·m gauge (a tonne's weight on a 10 cm lever) is no beak's: the beam would "
            "break long before"
        ),
    )


@dataclass(frozen=True)
class EnvironmentConfig:
    """Where the sensor operates."""

    gravity_m_s2: float = _key(
        STANDARD_GRAVITY_M_S2,
        "m/s^2",
        "Gravitational acceleration g.",
        strictly_positive=False,
        maximum=100.0,
        reason="over 10 g no robot flies (Jupiter's surface: 25 m/s²)",
    )


@dataclass(frozen=True)
class CalibrationConfig:
    """Conversion of raw gauge readings and encoder counts to SI."""

    gauge1_gain_nm_per_unit: float = _key(
        1.0,
        "N·m/unit",
        "Gauge 1: moment per raw unit (V or ADC count); Γ1 = gain (raw − offset).",
        **_ANY_VALUE,
        maximum=_GAIN,
        reason=_GAIN_REASON,
    )
    gauge1_offset_units: float = _key(
        0.0,
        "unit",
        "Gauge 1: raw reading at zero moment.",
        **_ANY_VALUE,
        maximum=LARGEST_RAW_UNITS,
        reason="no ADC or amplifier reads beyond a 32-bit count (2³¹)",
    )
    gauge2_gain_nm_per_unit: float = _key(
        1.0,
        "N·m/unit",
        "Gauge 2: moment per raw unit; Γ2 = gain (raw − offset).",
        **_ANY_VALUE,
        maximum=_GAIN,
        reason=_GAIN_REASON,
    )
    gauge2_offset_units: float = _key(
        0.0,
        "unit",
        "Gauge 2: raw reading at zero moment.",
        **_ANY_VALUE,
        maximum=LARGEST_RAW_UNITS,
        reason="no ADC or amplifier reads beyond a 32-bit count (2³¹)",
    )
    encoder_counts_per_rev: float = _key(
        12.0,
        "counts",
        "Encoder counts per motor-shaft revolution (quadrature edges).",
        maximum=LARGEST_RAW_UNITS,
        reason="a 32-bit counter could not hold one revolution",
    )
    gear_ratio: float = _key(
        250.0,
        "1",
        "Gear reduction n between motor shaft and beak.",
        maximum=1e5,
        reason="beyond 100 000:1 the beak would take hours to close at any motor speed",
    )
    theta_m_zero_rad: float = _key(
        0.0,
        "rad",
        "Opening angle θm at encoder count 0.",
        **_ANY_VALUE,
        maximum=2.0 * math.pi,
        reason="beyond a full turn the beak's opening angle repeats",
    )

    @property
    def rad_per_count(self) -> float:
        """Beak angle per encoder count, 2π / (counts_per_rev · n) [rad]."""
        return 2.0 * math.pi / (self.encoder_counts_per_rev * self.gear_ratio)


@dataclass(frozen=True)
class ControlConfig:
    """Grasp force controller (``beaksense.control``; docs/control.md)."""

    force_n: float = _key(
        0.3,
        "N",
        "Contact-force setpoint F_ref of the hold.",
        maximum=_FORCE_RANGE,
        reason=_FORCE_REASON,
    )
    force_limit_n: float = _key(
        1.5,
        "N",
        "Hard limit on the contact force: the command never pushes past it.",
        maximum=_FORCE_RANGE,
        reason=_FORCE_REASON,
    )
    closing_rate_rad_s: float = _key(
        0.1,
        "rad/s",
        "Approach: closing rate of the motor command until the impact (the impact's force "
        "spike and ringing grow with it).",
        maximum=_RATE,
        reason=_RATE_REASON,
    )
    impact_threshold_nm: float = _key(
        0.004,
        "N·m",
        "Approach: fixed impact threshold γ of the pipeline under force control (the slow "
        "approach's free-motion residue stays under 2 mN·m with typical sensors).",
        maximum=_RANGE,
        reason=(
            "a residue beyond the gauges' full scale is a saturated, invalid sample: the impact "
            "is never detected"
        ),
    )
    release_rate_rad_s: float = _key(
        0.5,
        "rad/s",
        "Release: opening rate of the motor command.",
        maximum=_RATE,
        reason=_RATE_REASON,
    )
    max_rate_rad_s: float = _key(
        5.0,
        "rad/s",
        "Rate limit on the motor-angle command while regulating (a large grasp at the tip "
        "needs ~0.6 rad of motor travel through the compliant servo); the servo's top "
        "speed: a recorded motor angle that moves faster is an invalid sample.",
        maximum=_RATE,
        reason=_RATE_REASON,
    )
    loop_time_constant_s: float = _key(
        0.05,
        "s",
        "Time constant τ of the gain-scheduled integral force loop while converging (4τ "
        "once the force has settled).",
        maximum=_SPAN,
        reason="no grasp lasts an hour: the force would never converge",
    )
    mode_damping_gain: float = _key(
        0.25,
        "1",
        "Gain K of the active damping of the first contact mode near the hub (the ring the "
        "impact leaves; docs/control.md); 0 turns it off.",
        strictly_positive=False,
        maximum=10.0,
        reason=(
            "a damping torque ten times the mode's own restoring one drives the mode rather than "
            "damping it"
        ),
    )
    force_filter_rad_s: float = _key(
        60.0,
        "rad/s",
        "First-order low-pass on the force estimate inside the loop: keeps the loop gain "
        "under 1 at the lightly damped contact modes (18–70 Hz on the prototype).",
        maximum=_FILTER,
        reason=_FILTER_REASON,
    )
    invalid_hold_s: float = _key(
        0.5,
        "s",
        "In contact, hold the command at most this long on invalid estimates, then release.",
        maximum=_SPAN,
        reason="no grasp lasts an hour: an invalid estimate would never release",
    )
    min_angle_rad: float = _key(
        -0.5,
        "rad",
        "Smallest motor-angle command (fully closed); the approach stops there.",
        **_ANY_VALUE,
        maximum=math.pi,
        reason="beyond half a turn either way the angle is no beak's opening",
    )
    open_angle_rad: float = _key(
        0.5236,
        "rad",
        "Motor angle the release opens to (0.5236 rad = 30°).",
        **_ANY_VALUE,
        maximum=math.pi,
        reason="beyond half a turn either way the angle is no beak's opening",
    )
    command_timeout_s: float = _key(
        0.25,
        "s",
        "Live board: with no valid command line for this long it stops pushing and opens "
        "at release_rate_rad_s.",
        maximum=_SPAN,
        reason="no session lasts an hour: a lost host would never be noticed",
    )
    tracking_tolerance_rad: float = _key(
        0.006,
        "rad",
        "Link check: the board-reported motor angle must stay within this of the span of the "
        "last 4 commands (about 3 encoder counts on the prototype); outside it for 2 samples "
        "the host resynchronises on the reported angle (docs/control.md).",
        maximum=math.pi,
        reason="a tolerance of half a turn accepts any reported angle: no link check",
    )
