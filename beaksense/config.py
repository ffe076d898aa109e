"""Sensor configuration: the beam, the gauges and the estimator, loaded from TOML.

The paper's prototype (section V of the paper) is the default for every key. Only what
the user states is stored; derived quantities (second moment of area I, linear density ρ,
flexural rigidity EI, the gravity stiffness K at an attitude, the grasp zone [x2, L]) are
computed by properties and methods.

Each key is written once: as a field of its section's dataclass, declared with
:func:`_key`, which puts the default in the field and the unit, meaning and bounds in the
field's metadata. :data:`KEYS` (and :func:`key_spec`), the validation, the error messages,
``beaksense config show`` and the key tables of ``docs/config.md``
(:func:`format_key_tables`) are derived from those fields.

File layout (see ``docs/config.md``)::

    [beam]
    length_m = 0.300
    mass_kg = 0.0055            # or linear_density_kg_m
    diameter_m = 0.0043         # or second_moment_m4
    youngs_modulus_pa = 3.33e9

    [gauges]
    x1_m = 0.0
    x2_m = 0.07875

    [estimator]
    sample_period_s = 0.005
    cutoff_rad_s = 15.0
    impact_threshold_nm = 0.01
    settle_s = 0.3

A file may give any subset of the sections and of their keys; every key it leaves out takes
the prototype's value. A file that changes the beam's geometry (length, diameter or second
moment) without giving its mass or linear density keeps the prototype's mass, and the loader
warns (:class:`~beaksense.errors.ConfigWarning`) naming both keys. ``[control]`` holds the
grasp force controller's keys (``docs/control.md``).
"""

from __future__ import annotations

import json
import math
import numbers
import reprlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, cast

from beaksense.errors import ConfigError, ConfigWarning, IgnoredKeysWarning

STANDARD_GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class KeySpec:
    """One configuration key: where it lives, its default, unit, meaning and bounds.

    Derived from the fields of the section dataclasses (see :data:`KEYS`), never written
    by hand.

    Attributes
    ----------
    section, name
        The TOML table and key, e.g. ``"beam"``, ``"length_m"``.
    default
        The paper's prototype value; ``None`` for an alternative key that is unset by default.
    unit
        Unit of the value: SI, or raw units and counts for ``[calibration]``.
    doc
        One-line meaning, shown by ``beaksense config show`` and in ``docs/config.md``.
    minimum
        Smallest allowed value when ``strictly_positive`` is false.
    strictly_positive
        The value must be > 0 (then ``minimum`` is not used).
    maximum
        Largest allowed value: a number, or a function of the whole configuration (a bound
        derived from its other keys, e.g. the gauges' range and the beam's length). For a
        key that may take either sign (``minimum`` = -inf) it bounds the magnitude.
    maximum_text
        The maximum as written in ``docs/config.md`` and the error (``"range_nm / x2_m"``).
    reason
        One line: why a larger value is physically impossible or meaningless.
    """

    section: str
    name: str
    default: float | str | None
    unit: str
    doc: str
    minimum: float = 0.0
    strictly_positive: bool = True
    choices: tuple[str, ...] = ()
    maximum: float | DerivedBound = math.inf
    maximum_text: str = ""
    reason: str = ""

    def upper_bound(self, cfg: SensorConfig) -> float:
        """The largest allowed value in ``cfg`` (``inf`` when the bound cannot be computed:
        the other keys it depends on are then wrong themselves and named by their check)."""
        if not isinstance(self.maximum, DerivedBound):
            return self.maximum
        try:
            bound = float(self.maximum.bound(cfg))
        except (OverflowError, ZeroDivisionError, ValueError):
            return math.inf
        return bound if not math.isnan(bound) else math.inf


def _key(
    default: float | None,
    unit: str,
    doc: str,
    *,
    minimum: float = 0.0,
    strictly_positive: bool = True,
    maximum: float | DerivedBound,
    reason: str,
) -> Any:
    """A dataclass field that is a configuration key: the one place its facts are written.

    The default is the field's default; unit, doc and bounds go into the field's metadata
    under the names of the :class:`KeySpec` attributes, from which :data:`KEYS` is built.
    ``maximum`` is a number or a :class:`DerivedBound` (from the configuration's other
    keys); ``reason`` says in one line why a larger value is impossible or meaningless.
    """
    text = maximum.text if isinstance(maximum, DerivedBound) else f"{maximum:g}"
    metadata = {
        "unit": unit,
        "doc": doc,
        "minimum": minimum,
        "strictly_positive": strictly_positive,
        "maximum": maximum,
        "maximum_text": text,
        "reason": reason,
    }
    return field(default=default, metadata=metadata)


def _choice(default: str, choices: tuple[str, ...], doc: str) -> Any:
    """A configuration key whose value is one of the names ``choices`` (a TOML string)."""
    metadata = {"unit": "name", "doc": doc, "choices": choices}
    return field(default=default, metadata=metadata)


#: Bounds of a key that may take either sign (gains, offsets, angles); its maximum bounds
#: the magnitude.
_ANY_VALUE: dict[str, Any] = {"minimum": -math.inf, "strictly_positive": False}


@dataclass(frozen=True)
class DerivedBound:
    """An upper bound computed from the configuration's other keys.

    Attributes
    ----------
    text
        The bound as a formula of the other keys, for the docs and the error message.
    bound
        The bound's value for a configuration.
    """

    text: str
    bound: Callable[[SensorConfig], float]


#: Longest time span or memory of any key [s]: no grasp or session lasts an hour, so a
#: longer span would never end within a recording.
LONGEST_SPAN_S = 3600.0
#: A filter bandwidth ω above this many times 1/T (T the sample period) gives a
#: discrete pole exp(−ωT) below 1e-43: the filter passes each sample unchanged.
FILTER_BANDWIDTH_SAMPLES = 100.0
#: Largest raw reading any ADC or amplifier gives: a 32-bit count.
LARGEST_RAW_UNITS = 2.0**31
#: Density of osmium, the densest element [kg/m³].
DENSEST_KG_M3 = 22_600.0
_DENSEST_REASON = (
    "heavier than osmium (the densest element) filling the thickest slender section, a "
    "solid circle of diameter L/4"
)


_SPAN = LONGEST_SPAN_S
_FILTER = DerivedBound(
    "100 / sample_period_s",
    lambda cfg: FILTER_BANDWIDTH_SAMPLES / cfg.estimator.sample_period_s,
)
_FILTER_REASON = (
    "above 100/T the filter's pole exp(−ωT) is below 1e-43: it passes each sample unchanged"
)
_RANGE = DerivedBound("range_nm", lambda cfg: cfg.gauges.range_nm)
_GAIN = DerivedBound("10⁶ range_nm per unit", lambda cfg: 1e6 * cfg.gauges.range_nm)
_GAIN_REASON = (
    "the gauges' full scale would be under a millionth of a raw unit: below any ADC's count "
    "or voltmeter's µV"
)
_LENGTH = DerivedBound("length_m", lambda cfg: cfg.length_m)
_FORCE_RANGE = DerivedBound("range_nm / x2_m", lambda cfg: cfg.gauges.range_nm / cfg.gauges.x2_m)
_FORCE_REASON = (
    "a larger force saturates the base gauge (Γ1 = F x_c ≥ range_nm) wherever it acts in the "
    "grasp zone: no reading ever shows it"
)
_RATE = DerivedBound("π / sample_period_s", lambda cfg: math.pi / cfg.estimator.sample_period_s)
_RATE_REASON = (
    "faster than half a turn per sample, the command jumps past any contact between samples"
)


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


#: Values of ``[estimator] method``.
ESTIMATOR_METHODS: tuple[str, ...] = ("beaksense", "paper")


@dataclass(frozen=True)
class EstimatorConfig:
    """Real-time estimator settings (paper IV, V, and the tracking estimator)."""

    method: str = _choice(
        "beaksense",
        ESTIMATOR_METHODS,
        "Contact estimator: 'beaksense' (tracks through the transient, auto-zero, 1σ) or "
        "'paper' (eqs. 10–12 on low-passed moments after settle_s).",
    )
    sample_period_s: float = _key(
        0.005,
        "s",
        "Sampling period of the recording/stream.",
        maximum=1.0,
        reason=(
            "sampled slower than 1 Hz, a contact (settle_s, release_s: tenths of a second) falls "
            "between samples"
        ),
    )
    cutoff_rad_s: float = _key(
        15.0,
        "rad/s",
        "Cut-off ωc of the first-order low-pass filters.",
        maximum=DerivedBound(
            "π / sample_period_s", lambda cfg: math.pi / cfg.estimator.sample_period_s
        ),
        reason=(
            "above the Nyquist frequency π/T the low-pass passes everything the samples can hold:"
            " no filter"
        ),
    )
    impact_threshold_nm: float = _key(
        0.01,
        "N·m",
        "Impact threshold γ on |Γ1^p − Γ1|.",
        maximum=_RANGE,
        reason=(
            "a residue beyond the gauges' full scale is a saturated, invalid sample: the impact "
            "is never detected"
        ),
    )
    settle_s: float = _key(
        0.3,
        "s",
        "Δt1: time from the detected impact to the first estimate.",
        maximum=_SPAN,
        reason="no grasp lasts an hour: the first estimate would never come",
    )
    release_force_n: float = _key(
        0.03,
        "N",
        "Filtered force below which a contact is released.",
        maximum=_FORCE_RANGE,
        reason=_FORCE_REASON,
    )
    steady_rate_per_s: float = _key(
        2.0,
        "1/s",
        "An estimate is valid only while the filtered force changes by at most this "
        "fraction per second (steady state).",
        maximum=DerivedBound(
            "1 / sample_period_s", lambda cfg: 1.0 / cfg.estimator.sample_period_s
        ),
        reason="a change of more than 100 % per sample passes any force: no steady-state test",
    )
    grasp_zone_tolerance_m: float = _key(
        0.002,
        "m",
        "Estimates up to this far outside [x2, L] still count as inside the grasp zone.",
        strictly_positive=False,
        maximum=DerivedBound("length_m − x2_m", lambda cfg: cfg.length_m - cfg.gauges.x2_m),
        reason="wider than the grasp zone itself, any estimate counts as inside it",
    )
    attitude_filter_rad_s: float = _key(
        20.0,
        "rad/s",
        "First-order low-pass on θl (IMU) before the free-motion model; 0 turns it off.",
        strictly_positive=False,
        maximum=_FILTER,
        reason=_FILTER_REASON,
    )
    rearm_s: float = _key(
        0.2,
        "s",
        "Time after a release before the impact detector re-arms.",
        maximum=_SPAN,
        reason="no grasp lasts an hour: the detector would never re-arm within a session",
    )
    acceleration_filter_rad_s: float = _key(
        50.0,
        "rad/s",
        "Bandwidth ω_a of the filter that gives θ̈u to the free-motion model.",
        maximum=_FILTER,
        reason=_FILTER_REASON,
    )
    modal_damping_ratio: float = _key(
        0.01,
        "1",
        "Damping ratio of the first free mode in the free-motion model.",
        strictly_positive=False,
        maximum=1.0,
        reason=(
            "a first mode damped at or beyond critical has no ring to model (the rule below asks "
            "< 1)"
        ),
    )
    impact_method: str = _choice(
        "innovations",
        ("innovations", "fixed"),
        "beaksense method: impact detector; 'innovations' is a CUSUM on both gauges' "
        "free-motion innovations over the contact cone (impact_drift_sigmas, "
        "impact_alarm_sigmas), 'fixed' the paper's |residue| > impact_threshold_nm.",
    )
    force_model: str = _choice(
        "blend",
        ("blend", "modal", "static"),
        "beaksense method: force from the gauge weights the first contact mode does not "
        "disturb ('modal'), eq. 11 ('static'), or 'blend': modal while the contact mode "
        "rings, the least-noise mix of the two as the ring dies out.",
    )
    statics: str = _choice(
        "elastica",
        ("auto", "linear", "elastica"),
        "beaksense method: statics behind the contact point and force: 'linear' (eqs. "
        "10–12, tip deflection ≤ 10 % of L), 'elastica' (exact large-deflection statics, "
        "the default: linear statics lose up to 1 mm and 1 % even at small deflection on "
        "a tilted beam) or 'auto' (linear inside its validity map, 1 mm and 1 %, elastica "
        "beyond); the 'paper' method is always linear.",
    )
    point_memory_s: float = _key(
        0.25,
        "s",
        "beaksense method: memory (time constant) of the contact-point fit over the samples "
        "since the impact.",
        maximum=_SPAN,
        reason="no grasp lasts an hour: the fit would never forget the impact's samples",
    )
    release_s: float = _key(
        0.05,
        "s",
        "beaksense method: the force must stay below release_force_n this long for a release.",
        maximum=_SPAN,
        reason="no grasp lasts an hour: a contact would never be released",
    )
    light_contact_s: float = _key(
        1.0,
        "s",
        "beaksense method: a contact whose force has not reached release_force_n this long "
        "after the impact is closed as too light (earlier, the force may still be rising).",
        maximum=_SPAN,
        reason="no grasp lasts an hour: a light contact would never be closed",
    )
    max_point_std_m: float = _key(
        0.007,
        "m",
        "beaksense method: an estimate is valid only while 1σ of x_c is below this.",
        maximum=DerivedBound("10 length_m", lambda cfg: 10.0 * cfg.length_m),
        reason="a 1σ of ten beam lengths accepts any estimate: no validity test",
    )
    model_point_std_m: float = _key(
        0.00007,
        "m",
        "beaksense method: 1σ of the contact point that no averaging removes (the statics "
        "model and the beam's parameters), added in quadrature to the noise's in the "
        "reported uncertainty.",
        strictly_positive=False,
        maximum=_LENGTH,
        reason="a 1σ wider than the beam says nothing about the contact point",
    )
    model_force_std_fraction: float = _key(
        0.0013,
        "1",
        "beaksense method: the same for the force, as a fraction of it.",
        strictly_positive=False,
        maximum=1.0,
        reason="a 1σ above 100 % of the force says nothing about it",
    )
    gauge_noise_std_nm: float = _key(
        0.0,
        "N·m",
        "beaksense method: 1σ gauge noise for the uncertainty; 0 estimates it online.",
        strictly_positive=False,
        maximum=_RANGE,
        reason="noise beyond the gauges' full scale leaves no reading",
    )
    offset_memory_s: float = _key(
        2.0,
        "s",
        "beaksense method: longest memory of the online gauge-offset estimate in free motion; "
        "0 turns auto-zero off.",
        strictly_positive=False,
        maximum=_SPAN,
        reason="no session lasts an hour in free motion: the offsets would never be learned",
    )
    servo_compliance_rad_per_nm: float = _key(
        0.0,
        "rad/(N·m)",
        "beaksense method: hub rotation per unit base moment (servo compliance, 1/k_s), for "
        "the clamp attitude in the gravity terms and the servo's dynamics in the free-motion "
        "model; 0 for a rigid servo.",
        strictly_positive=False,
        maximum=DerivedBound("2π / range_nm", lambda cfg: 2.0 * math.pi / cfg.gauges.range_nm),
        reason=(
            "more compliant, the gauges' full-scale moment would turn the hub more than a full turn"
        ),
    )
    servo_damping_nms_per_rad: float = _key(
        0.01,
        "N·m·s/rad",
        "beaksense method, compliant servo: the damping c_s between the command and the hub "
        "(the prototype's servo: 0.01).",
        strictly_positive=False,
        maximum=DerivedBound("range_nm · 1 s/rad", lambda cfg: cfg.gauges.range_nm * 1.0),
        reason=(
            "more, the drag at 1 rad/s alone would exceed the gauges' full-scale moment: the beak"
            " could not move"
        ),
    )
    hub_inertia_kg_m2: float = _key(
        2e-6,
        "kg·m^2",
        "beaksense method, compliant servo: moment of inertia of the hub and clamp about the "
        "joint (the prototype's: 2e-6).",
        strictly_positive=False,
        maximum=DerivedBound(
            "1000 × mass · length_m²", lambda cfg: 1000.0 * cfg.beam.mass * cfg.length_m**2
        ),
        reason=(
            "a hub a thousand times the beam's own inertia about the joint (m L²) is no beak's hub"
        ),
    )
    body_pivot_m: float = _key(
        0.0,
        "m",
        "beaksense method: the body (lower mandible) pitches about an axis this far behind "
        "the beak's joint (a flapping robot's centre of mass): the hub's translation in the "
        "free-motion model; 0 for an axis through the joint.",
        strictly_positive=False,
        maximum=DerivedBound("100 × length_m", lambda cfg: 100.0 * cfg.length_m),
        reason=(
            "a body pitching about an axis 100 beam lengths behind the beak is no flapping robot"
        ),
    )
    body_load: str = _choice(
        "rigid",
        ("rigid", "off"),
        "beaksense method: the d'Alembert load of a pitching body on the held beam, "
        "removed from the tracker's moments: 'rigid' (the rigid beam's A(x) θ̈l + B(x) p θ̈l, "
        "θ̈l from the body-motion observer, at the share the held samples show: 1 for an "
        "object that moves with the body, 0 for one fixed in the world) or 'off'.",
    )
    body_motion_memory_s: float = _key(
        0.1,
        "s",
        "beaksense method: time constant of the body-motion observer's attitude and "
        "flapping phasors (its resonator's bandwidth is about 2 / this).",
        maximum=_SPAN,
        reason="no flight lasts an hour at one flapping amplitude",
    )
    body_min_frequency_hz: float = _key(
        1.0,
        "Hz",
        "beaksense method: lowest flapping frequency the body-motion observer tracks (its "
        "DC block's corner).",
        maximum=DerivedBound(
            "body_max_frequency_hz", lambda cfg: cfg.estimator.body_max_frequency_hz
        ),
        reason="the band would be empty",
    )
    body_max_frequency_hz: float = _key(
        20.0,
        "Hz",
        "beaksense method: highest flapping frequency the body-motion observer tracks (its "
        "low-pass's corner).",
        maximum=DerivedBound(
            "1 / (2 sample_period_s)", lambda cfg: 0.5 / cfg.estimator.sample_period_s
        ),
        reason="above the Nyquist frequency no sample sees the flapping",
    )
    observer_filter_rad_s: float = _key(
        1000.0,
        "rad/s",
        "beaksense method: bandwidth of the filters that give the free-motion observer the "
        "derivatives of its input angles (a rigid servo's θ̈u, a compliant servo's command "
        "rate, a pitching body's θ̈l); the observer weighs their noise itself.",
        maximum=_FILTER,
        reason=_FILTER_REASON,
    )
    imu_noise_std_rad: float = _key(
        math.radians(0.05),
        "rad",
        "beaksense method: 1σ white noise of θl (the IMU) per sample, with the encoder's "
        "quantisation the input noise of the free-motion observer.",
        strictly_positive=False,
        maximum=math.pi,
        reason="a 1σ of half a turn gives no attitude",
    )
    impact_drift_sigmas: float = _key(
        1.0,
        "1",
        "beaksense method: drift κ of the impact detector's CUSUM, in σ of its whitened "
        "statistic (evidence below it per sample is forgotten).",
        maximum=DerivedBound("impact_alarm_sigmas", lambda cfg: cfg.estimator.impact_alarm_sigmas),
        reason=(
            "a drift above the alarm level forgets more per sample than an alarm needs: only a "
            "single huge sample could trip it"
        ),
    )
    impact_alarm_sigmas: float = _key(
        10.0,
        "1",
        "beaksense method: alarm level h of the impact detector's CUSUM, in σ of its "
        "whitened statistic (larger: fewer false alarms, later detection).",
        maximum=1e6,
        reason=(
            "beyond 10⁶ σ of the innovation noise only a reading far past the gauges' range could"
            " trip the alarm"
        ),
    )
    detection_memory_s: float = _key(
        2.0,
        "s",
        "beaksense method: memory of the impact detector's learned innovation covariance in "
        "free motion.",
        maximum=_SPAN,
        reason="no session lasts an hour in free motion: the covariance would never be learned",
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


#: The sections of a file, in the order they are written (every one is optional).
SECTIONS_REQUIRED: tuple[str, ...] = ("beam", "gauges", "estimator")
SECTIONS_OPTIONAL: tuple[str, ...] = ("environment", "calibration", "control")
SECTIONS: tuple[str, ...] = (*SECTIONS_REQUIRED, *SECTIONS_OPTIONAL)
_SECTION_CLASSES: dict[str, type] = {
    "beam": BeamConfig,
    "gauges": GaugeConfig,
    "estimator": EstimatorConfig,
    "environment": EnvironmentConfig,
    "calibration": CalibrationConfig,
    "control": ControlConfig,
}

#: Every configuration key, section by section in field order, built from the dataclass
#: fields declared with :func:`_key` (the only place a default, unit, doc or bound is
#: written). A section field declared without :func:`_key` fails here, at import.
KEYS: tuple[KeySpec, ...] = tuple(
    KeySpec(section, f.name, cast("float | str | None", f.default), **f.metadata)  # via _key
    for section, cls in _SECTION_CLASSES.items()
    for f in fields(cls)
)
_KEY_INDEX: dict[tuple[str, str], KeySpec] = {(s.section, s.name): s for s in KEYS}
#: (section, key, alternative): set exactly one of the two; the prototype sets the key.
_ALTERNATIVES: tuple[tuple[str, str, str], ...] = (
    ("beam", "mass_kg", "linear_density_kg_m"),
    ("beam", "diameter_m", "second_moment_m4"),
)
#: The (section, key) of both keys of each alternative pair: only they may be None.
_ALTERNATIVE_KEYS: frozenset[tuple[str, str]] = frozenset(
    (s, k) for s, *pair in _ALTERNATIVES for k in pair
)
#: The table of a recording's metadata (version, units, ...) that a configuration file may
#: contain and the loader ignores, so that a recording's sidecar is a valid ``--config``.
PROVENANCE_TABLE = "beaksense"
#: The alternative key pairs, (section, key, alternative), for other modules.
ALTERNATIVES = _ALTERNATIVES
#: Keys that change the beam's geometry, and the keys that give its mass.
_GEOMETRY_KEYS: tuple[str, ...] = ("length_m", "diameter_m", "second_moment_m4")
_MASS_KEYS: tuple[str, ...] = ("mass_kg", "linear_density_kg_m")


def _warn_geometry_without_mass(
    stated: set[str] | frozenset[str], before: BeamConfig, after: BeamConfig, source: str
) -> None:
    """Warn when ``stated`` (``"section.key"`` names) changes the geometry from ``before`` to
    ``after`` but states neither mass key, so that ``mass_kg`` (or ``linear_density_kg_m``)
    of ``before`` is kept for a different beam."""
    geometry = [
        k
        for k in _GEOMETRY_KEYS
        if f"beam.{k}" in stated and getattr(after, k) != getattr(before, k)
    ]
    if geometry and not any(f"beam.{k}" in stated for k in _MASS_KEYS):
        if before.linear_density_kg_m is not None:
            kept = f"linear density ({before.linear_density_kg_m:g} kg/m)"
        else:
            kept = f"mass ({before.mass_kg:g} kg)"
        whose = "the prototype's" if before == BeamConfig() else "the earlier"
        warnings.warn(
            f"{source}: [beam] {', '.join(geometry)} changed without mass_kg or "
            f"linear_density_kg_m: {whose} {kept} is kept; give one of "
            "mass_kg and linear_density_kg_m for this beam",
            ConfigWarning,
            stacklevel=3,
        )


def ignored_keys(cfg: SensorConfig) -> dict[str, list[str]]:
    """The keys of ``[estimator]`` that the configured estimator does not read, by why.

    Read from the key declarations: a key documented as ``"beaksense method: ..."`` is read
    by the ``'beaksense'`` estimator only; ``"beaksense method, compliant servo: ..."``
    only with a servo compliance > 0; the CUSUM's keys (``impact_drift_sigmas``,
    ``impact_alarm_sigmas``, ``detection_memory_s``) only by ``impact_method =
    'innovations'``.

    Returns
    -------
    dict
        ``{why: [key, ...]}``, e.g. ``{"method = 'paper'": ["offset_memory_s"]}``; empty
        when every key is read.
    """
    est = cfg.estimator
    out: dict[str, list[str]] = {}
    for spec in KEYS:
        if spec.section != "estimator":
            continue
        if est.method == "paper" and spec.doc.startswith("beaksense method"):
            out.setdefault(f"method = {est.method!r}", []).append(spec.name)
        elif est.method == "paper":
            continue
        elif spec.doc.startswith("beaksense method, compliant servo") and (
            est.servo_compliance_rad_per_nm == 0.0
        ):
            out.setdefault("servo_compliance_rad_per_nm = 0 (a rigid servo)", []).append(spec.name)
        elif spec.name in _CUSUM_KEYS and est.impact_method != "innovations":
            out.setdefault(f"impact_method = {est.impact_method!r}", []).append(spec.name)
    return out


#: The keys only the innovations impact detector (a CUSUM) reads.
_CUSUM_KEYS: tuple[str, ...] = ("impact_drift_sigmas", "impact_alarm_sigmas", "detection_memory_s")


def _warn_ignored_keys(cfg: SensorConfig) -> None:
    """Warn once (:class:`~beaksense.errors.IgnoredKeysWarning`, a :class:`ConfigWarning`)
    when keys the file gave (:attr:`SensorConfig.stated`) with another value than the
    default are ones the configured estimator ignores (:func:`ignored_keys`); nothing for
    defaults."""
    stated = cfg.stated
    if stated is None:
        return
    parts = []
    for why, names in ignored_keys(cfg).items():
        written = [
            n
            for n in names
            if f"estimator.{n}" in stated
            and not same_value(getattr(cfg.estimator, n), key_spec("estimator", n).default)
        ]
        if written:
            parts.append(f"{', '.join(written)} (with {why})")
    if parts:
        warnings.warn(
            f"{cfg.source}: [estimator] the configured estimator ignores "
            f"{'; '.join(parts)}: they have no effect",
            IgnoredKeysWarning,
            stacklevel=3,
        )


def key_spec(section: str, name: str) -> KeySpec:
    """Return the :class:`KeySpec` of ``[section] name``.

    Raises
    ------
    KeyError
        If there is no such key.
    """
    try:
        return _KEY_INDEX[(section, name)]
    except KeyError:
        raise KeyError(f"[{section}] {name}") from None


@dataclass(frozen=True)
class SensorConfig:
    """Complete sensor configuration. ``SensorConfig()`` is the paper's prototype."""

    beam: BeamConfig = field(default_factory=BeamConfig)
    gauges: GaugeConfig = field(default_factory=GaugeConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    environment: EnvironmentConfig = field(default_factory=EnvironmentConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    source: str = "<built-in prototype>"
    #: The keys the configuration's author gave (``"section.key"``), e.g. those a TOML file
    #: sets; ``None`` when every key counts as given (a configuration built directly).
    stated: frozenset[str] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        validate(self)

    # --- derived quantities -------------------------------------------------------
    @property
    def length_m(self) -> float:
        """L [m]."""
        return self.beam.length_m

    @property
    def flexural_rigidity_nm2(self) -> float:
        """EI [N·m²]."""
        return self.beam.flexural_rigidity

    @property
    def linear_density_kg_m(self) -> float:
        """ρ [kg/m]."""
        return self.beam.linear_density

    @property
    def grasp_zone_m(self) -> tuple[float, float]:
        """Interval [x2, L] in which eqs. 10–12 hold (contact beyond the second gauge)."""
        return (self.gauges.x2_m, self.beam.length_m)

    def gravity_stiffness(self, theta_u_rad: float) -> float:
        """K = ρ g cos θu / EI [1/m³] (paper eq. 4)."""
        return (
            self.beam.linear_density
            * self.environment.gravity_m_s2
            * math.cos(theta_u_rad)
            / self.beam.flexural_rigidity
        )

    def with_values(self, **changes: Any) -> SensorConfig:
        """Return a copy with ``section__key=value`` changes, e.g. ``estimator__settle_s=0.2``.

        Alternative keys are resolved as the TOML loader does: setting
        ``beam__linear_density_kg_m`` unsets ``mass_kg`` (and ``second_moment_m4`` unsets
        ``diameter_m``), and the other way round; giving both of a pair is an error.
        Changing the geometry without the mass warns (:class:`ConfigWarning`).

        Raises
        ------
        ConfigError
            An unknown section or key, both keys of an alternative pair, or an impossible
            value.
        """
        parts: dict[str, dict[str, Any]] = {}
        for dotted, value in changes.items():
            section, _, name = dotted.partition("__")
            if not name:
                raise ConfigError(f"with_values: use section__key, got {dotted!r}")
            parts.setdefault(section, {})[name] = value
        new = {}
        given: set[str] = set()
        for section, values in parts.items():
            current = getattr(self, section, None) if section in _SECTION_CLASSES else None
            if current is None:
                raise ConfigError(f"with_values: unknown section [{section}]")
            for name in values:
                if name not in {f.name for f in fields(current)}:
                    raise ConfigError(f"with_values: unknown key {name!r} in [{section}]")
                if values[name] is not None:  # None unsets an alternative
                    values[name] = _parse_value(
                        values[name], _KEY_INDEX[(section, name)], "with_values"
                    )
            given.update(f"{section}.{name}" for name in values)
            for sec, primary, alternative in _ALTERNATIVES:
                if sec != section:
                    continue
                if primary in values and alternative in values:
                    if values[primary] is not None and values[alternative] is not None:
                        raise ConfigError(
                            f"with_values: [{section}] give only one of {primary} and {alternative}"
                        )
                elif alternative in values and values[alternative] is not None:
                    values[primary] = None
                elif primary in values and values[primary] is not None:
                    values[alternative] = None
            new[section] = replace(current, **values)
        _warn_geometry_without_mass(given, self.beam, new.get("beam", self.beam), "with_values")
        stated = None if self.stated is None else self.stated | given
        # no warning for keys the estimator ignores: the library itself sets them for
        # every method (a comparison of both); load_config warns for a file's keys
        return replace(self, **new, stated=stated)

    def is_stated(self, section: str, name: str) -> bool:
        """Whether the configuration's author gave ``[section] name`` (see :attr:`stated`)."""
        return self.stated is None or f"{section}.{name}" in self.stated

    def sensor_differences(self, other: SensorConfig) -> list[str]:
        """How ``other`` describes another sensor than this configuration.

        Compares what the measurements depend on: the beam (L, ρ and EI, whichever keys
        give them), the gauges, the environment, the calibration and the sampling period;
        the estimator's own settings may differ.

        Returns
        -------
        list of str
            One ``"quantity: this value vs other value"`` per difference (empty: the same
            sensor).
        """
        out = []

        def differ(a: Any, b: Any) -> bool:
            return not same_value(a, b)

        beam = {
            "[beam] length_m": (self.length_m, other.length_m),
            "[beam] linear density [kg/m]": (self.linear_density_kg_m, other.linear_density_kg_m),
            "[beam] EI [N·m²]": (self.flexural_rigidity_nm2, other.flexural_rigidity_nm2),
            "[estimator] sample_period_s": (
                self.estimator.sample_period_s,
                other.estimator.sample_period_s,
            ),
        }
        for name, (a, b) in beam.items():
            if differ(a, b):
                out.append(f"{name}: {a!r} vs {b!r}")
        for section in ("gauges", "environment", "calibration"):
            mine, theirs = getattr(self, section), getattr(other, section)
            for f in fields(mine):
                a, b = getattr(mine, f.name), getattr(theirs, f.name)
                if differ(a, b):
                    out.append(f"[{section}] {f.name}: {a!r} vs {b!r}")
        return out


def same_value(a: Any, b: Any) -> bool:
    """Whether two configuration values are the same: floats to 1e-12 relative (a value
    through a TOML round trip, or computed from its twin key), anything else exactly."""
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    return bool(a == b)


def _check_bounds(value: float, spec: KeySpec, source: str) -> None:
    """Raise :class:`ConfigError` if ``value`` is not finite or below the key's lower bound."""
    where = f"{source}: [{spec.section}] {spec.name} = {value}"
    if not math.isfinite(value):
        raise ConfigError(f"{where} is not finite")
    if spec.strictly_positive and value <= 0:
        raise ConfigError(f"{where} must be > 0 ({spec.unit})")
    if not spec.strictly_positive and value < spec.minimum:
        raise ConfigError(f"{where} must be >= {spec.minimum}")


def _check_upper_bound(value: float, spec: KeySpec, cfg: SensorConfig) -> None:
    """Raise :class:`ConfigError` if ``value`` is above the key's upper bound in ``cfg`` (its
    magnitude, for a key of either sign); the message gives the bound and its reason."""
    bound = spec.upper_bound(cfg)
    either_sign = spec.minimum == -math.inf and not spec.strictly_positive
    size = abs(value) if either_sign else value
    if size <= bound:
        return
    what = f"|{spec.name}|" if either_sign else spec.name
    formula = "" if spec.maximum_text == f"{bound:g}" else f"{spec.maximum_text} = "
    raise ConfigError(
        f"{cfg.source}: [{spec.section}] {spec.name} = {value:g} {spec.unit}: {what} must be "
        f"<= {formula}{bound:.6g} {spec.unit}: {spec.reason}"
    )


def _check_rules(cfg: SensorConfig) -> None:
    """Raise :class:`ConfigError` on what a key's bounds cannot say about the gauges' places
    (checked before the upper bounds, some of which are derived from them)."""
    src, b, g = cfg.source, cfg.beam, cfg.gauges
    if g.x2_m >= b.length_m:
        raise ConfigError(
            f"{src}: [gauges] x2_m = {g.x2_m} must be < [beam] length_m = {b.length_m}"
        )
    if g.x2_m <= g.x1_m:
        raise ConfigError(f"{src}: [gauges] x2_m = {g.x2_m} must be > x1_m = {g.x1_m}")
    if g.x1_m != 0.0:
        raise ConfigError(
            f"{src}: [gauges] x1_m = {g.x1_m}: the estimator (eqs. 10-12) needs the first "
            "gauge at the clamp, x1_m = 0"
        )


def _check_derived_rules(cfg: SensorConfig) -> None:
    """Raise :class:`ConfigError` on the rules checked after the upper bounds (the derived
    I, ρ and EI, gains, the controller's force and angles, damping)."""
    src, b = cfg.source, cfg.beam
    for name in ("gauge1_gain_nm_per_unit", "gauge2_gain_nm_per_unit"):
        if getattr(cfg.calibration, name) == 0.0:
            raise ConfigError(f"{src}: [calibration] {name} must not be 0")
    for name, value, unit in (
        ("second moment of area I", b.second_moment, "m^4"),
        ("linear density", b.linear_density, "kg/m"),
        ("flexural rigidity EI", b.flexural_rigidity, "N·m^2"),
    ):
        if not (math.isfinite(value) and value > 1e-300):
            raise ConfigError(
                f"{src}: [beam] the {name} = {value:g} {unit} (from the [beam] keys) must be "
                "finite and > 0: a value under- or overflows"
            )
    ctl = cfg.control
    if ctl.force_n >= ctl.force_limit_n:
        raise ConfigError(
            f"{src}: [control] force_n = {ctl.force_n} must be < force_limit_n = "
            f"{ctl.force_limit_n}"
        )
    if ctl.open_angle_rad <= ctl.min_angle_rad:
        raise ConfigError(
            f"{src}: [control] open_angle_rad = {ctl.open_angle_rad} must be > min_angle_rad "
            f"= {ctl.min_angle_rad}"
        )
    if cfg.estimator.modal_damping_ratio >= 1.0:
        raise ConfigError(
            f"{src}: [estimator] modal_damping_ratio = {cfg.estimator.modal_damping_ratio} "
            "must be < 1 (under-damped first mode)"
        )


def validate(cfg: SensorConfig) -> None:
    """Check every value of a configuration; :class:`SensorConfig` calls it on creation.

    Each set key must be a finite number within the bounds of its :class:`KeySpec` (the
    upper ones, with their reasons, in ``docs/config.md``), exactly one
    key of each alternative pair must be set, the gauges must lie at 0 = x1 < x2 < L, the
    gauge gains must not be 0 and the modal damping ratio must be < 1.

    Raises
    ------
    ConfigError
        On the first impossible value; the message names the source and the key.
    """
    for section, cls in _SECTION_CLASSES.items():
        part = getattr(cfg, section)
        if not isinstance(part, cls):
            raise ConfigError(
                f"{cfg.source}: [{section}] must be a {cls.__name__}, got "
                f"{type(part).__name__} {part!r:.60}"
            )
    for spec in KEYS:
        value = getattr(getattr(cfg, spec.section), spec.name)
        if spec.choices:
            if value not in spec.choices:
                raise ConfigError(
                    f"{cfg.source}: [{spec.section}] {spec.name} must be one of "
                    f"{', '.join(repr(c) for c in spec.choices)}, got {short_repr(value)}"
                )
        elif value is not None or (spec.section, spec.name) not in _ALTERNATIVE_KEYS:
            _check_bounds(_as_float(value, spec, cfg.source), spec, cfg.source)
    for section, primary, alternative in _ALTERNATIVES:
        part = getattr(cfg, section)
        if (getattr(part, primary) is None) == (getattr(part, alternative) is None):
            raise ConfigError(
                f"{cfg.source}: [{section}] give exactly one of {primary} and {alternative}"
            )
    _check_rules(cfg)
    # upper bounds next: a derived one is computed from other keys, each checked above; a
    # key left at the prototype's value is not held to a bound derived from keys that were
    # changed (range_nm = 0.001 keeps the default release_force_n valid: its contacts are
    # flagged as saturated, not its file refused for a key it never wrote)
    for spec in KEYS:
        value = getattr(getattr(cfg, spec.section), spec.name)
        if spec.choices or value is None:
            continue
        if isinstance(spec.maximum, DerivedBound) and same_value(float(value), spec.default):
            continue
        _check_upper_bound(float(value), spec, cfg)
    _check_derived_rules(cfg)


def _as_float(value: Any, spec: KeySpec, source: str) -> float:
    """A key's value as a float; :class:`ConfigError` naming the key if it is not a number
    (a section dataclass built directly, e.g. ``BeamConfig(length_m="0.3")``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(
            f"{source}: [{spec.section}] {spec.name} must be a number in {spec.unit}, "
            f"got {type(value).__name__} {short_repr(value)}"
        )
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(
            f"{source}: [{spec.section}] {spec.name} = {str(value)[:20]}... is too large "
            f"({len(str(value))} digits)"
        ) from None


def _parse_value(raw: Any, spec: KeySpec, source: str) -> float | str:
    """A TOML value as a float (or a name, for a choice key); :class:`ConfigError` if it is
    not a number (or a boolean), or not one of the names."""
    if spec.choices:
        if not isinstance(raw, str) or raw not in spec.choices:
            raise ConfigError(
                f"{source}: [{spec.section}] {spec.name} must be one of "
                f"{', '.join(repr(c) for c in spec.choices)}, got {short_repr(raw)}"
            )
        return raw
    if isinstance(raw, bool) or not isinstance(raw, numbers.Real):
        raise ConfigError(
            f"{source}: [{spec.section}] {spec.name} must be a number in {spec.unit}, "
            f"got {type(raw).__name__} {short_repr(raw)}"
        )
    try:
        return float(raw)
    except OverflowError:
        raise ConfigError(
            f"{source}: [{spec.section}] {spec.name} = {str(raw)[:20]}... is too large "
            f"({len(str(raw))} digits)"
        ) from None


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, 60, 60


def short_repr(value: Any) -> str:
    """``repr`` of a value from a file, cut short: a few levels and items of a nested
    array or table (a 10 000-deep array would exhaust the recursion limit of ``repr``)."""
    return _REPR.repr(value)


#: Why a TOML document nested deeper than the parser's recursion can follow is refused.
TOML_TOO_DEEP = "nested too deeply (arrays or inline tables within each other)"


def parse_toml(text: str, source: str, error: type[Exception] = ConfigError) -> dict[str, Any]:
    """Parse a TOML document; every failure is ``error`` (a :mod:`beaksense.errors` class)
    naming ``source``.

    Parameters
    ----------
    text
        The document.
    source
        The file it comes from; every message starts with it.
    error
        The exception class to raise (:class:`ConfigError` for a configuration,
        :class:`~beaksense.errors.LogFormatError` for a recording's sidecar).

    Raises
    ------
    ConfigError
        (or ``error``) Not TOML, or nested so deeply (``a = [[[[...]]]]``, thousands of
        levels) that the parser's recursion gives up.
    """
    from beaksense.compat import tomllib  # only to read TOML: not needed to write a log

    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{source}: not valid here: {TOML_TOO_DEEP}") from None


def _check_layout(data: dict[str, Any], source: str) -> None:
    """Raise :class:`ConfigError` on a key outside any section or an unknown section."""
    for name, value in data.items():
        if name in _SECTION_CLASSES or (name == PROVENANCE_TABLE and isinstance(value, dict)):
            continue
        if isinstance(value, dict):
            known = ", ".join(_SECTION_CLASSES)
            raise ConfigError(f"{source}: unknown section [{name}] (known: {known})")
        owners = [s.section for s in KEYS if s.name == name]
        hint = f"; put it under [{owners[0]}]" if owners else ""
        raise ConfigError(f"{source}: key {name!r} is outside any section{hint}")


def _section_values(section: str, table: Any, source: str) -> dict[str, float | str | None]:
    """The keys a TOML table sets in ``section``, parsed, with alternatives resolved."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [{section}] must be a table, got {short_repr(table)}")
    values: dict[str, float | str | None] = {}
    for name, raw in table.items():
        spec = _KEY_INDEX.get((section, name))
        if spec is None:
            known = ", ".join(sorted(s.name for s in KEYS if s.section == section))
            raise ConfigError(f"{source}: unknown key {name!r} in [{section}] (known: {known})")
        values[name] = _parse_value(raw, spec, source)
    _resolve_alternatives(section, values, source)
    return values


def _resolve_alternatives(section: str, values: dict[str, float | str | None], source: str) -> None:
    """Setting an alternative unsets its twin (``linear_density_kg_m`` unsets ``mass_kg``)."""
    for sec, primary, alternative in _ALTERNATIVES:
        if sec != section or alternative not in values:
            continue
        if primary in values:
            raise ConfigError(f"{source}: [{section}] give only one of {primary} and {alternative}")
        values[primary] = None


def config_from_mapping(data: dict[str, Any], source: str = "<mapping>") -> SensorConfig:
    """Build a :class:`SensorConfig` from a parsed TOML mapping, validating every key.

    Parameters
    ----------
    data
        The mapping, one table per section (as :func:`tomllib.loads` returns it); any
        subset of the sections and keys, the prototype's value for the others.
    source
        Where the mapping comes from (a file name); every error message starts with it.

    Returns
    -------
    SensorConfig
        With :attr:`SensorConfig.stated` the keys the mapping gives.

    Raises
    ------
    ConfigError
        On a key outside any section, an unknown section or key, a wrong type or an
        impossible value.

    Warns
    -----
    ConfigWarning
        The geometry changes (``length_m``, ``diameter_m``, ``second_moment_m4``) without
        ``mass_kg`` or ``linear_density_kg_m``.
    """
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: a configuration is a table of sections, got {short_repr(data)}"
        )
    _check_layout(data, source)
    parts = {}
    stated: set[str] = set()
    for section, cls in _SECTION_CLASSES.items():
        values = _section_values(section, data.get(section, {}), source)
        stated.update(f"{section}.{name}" for name in values)
        parts[section] = cls(**values)
    cfg = SensorConfig(**parts, source=source, stated=frozenset(stated))
    _warn_geometry_without_mass(stated, BeamConfig(), parts["beam"], source)
    return cfg


def load_config(path: str | Path | None = None) -> SensorConfig:
    """Load a sensor configuration from TOML; ``None`` gives the built-in prototype.

    Raises
    ------
    ConfigError
        On a TOML syntax error, an unknown section or key, a wrong type or an impossible
        value; the message names the file and the key.
    """
    if path is None:
        return SensorConfig()
    p = Path(path)
    try:
        data_bytes = p.read_bytes()
    except FileNotFoundError as exc:
        raise ConfigError(f"{p}: configuration file not found") from exc
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a directory, not a configuration file") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read the configuration ({exc.strerror})") from None
    try:
        # a UTF-8 byte-order mark (some Windows editors write one) is skipped
        text = data_bytes.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{p}: not UTF-8 text (byte {exc.start}: {exc.reason}); save it as UTF-8"
        ) from None
    cfg = config_from_mapping(parse_toml(text, str(p)), source=str(p))
    _warn_ignored_keys(cfg)
    return cfg


def toml_value(value: float | str) -> str:
    """A TOML literal: a float in ``repr`` precision (exact round trip) or a basic string."""
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    return repr(float(value))


def config_to_toml(cfg: SensorConfig) -> str:
    """Every set key of ``cfg`` as TOML tables, floats in ``repr`` precision.

    :func:`config_from_toml` (and :func:`load_config` on a file of this text) gives back the
    same values exactly.
    """
    lines: list[str] = []
    for section in SECTIONS:
        lines.append(f"[{section}]")
        part = getattr(cfg, section)
        for f in fields(part):
            value = getattr(part, f.name)
            if value is not None:
                lines.append(f"{f.name} = {toml_value(value)}")
        lines.append("")
    return "\n".join(lines)


def config_from_toml(text: str, source: str) -> SensorConfig:
    """A configuration from TOML text (a ``[beaksense]`` provenance table is ignored).

    Raises
    ------
    ConfigError
        Not TOML, an unknown section or key, or a bad value; the message starts with
        ``source``.
    """
    return config_from_mapping(parse_toml(text, source), source)


def _short(value: float | str) -> str:
    """A TOML literal, six significant digits when they give the value exactly."""
    if isinstance(value, str):
        return toml_value(value)
    short = f"{value:.6g}"
    if "." not in short and "e" not in short:
        short += ".0"
    return short if float(short) == value else toml_value(value)


def config_template() -> str:
    """A commented configuration file: every key, its unit, meaning and prototype value.

    Every key line is commented out (``# length_m = 0.3``), so the file as written is the
    paper's prototype; uncomment and edit the lines of the keys that differ. Each key of an
    alternative pair names its twin. ``beaksense config init FILE`` writes this text.
    """
    lines = [
        "# beaksense sensor configuration.",
        "#",
        "# Every key is optional: a key left commented out takes the paper's prototype value",
        "# (shown). Uncomment and edit the keys of your sensor. SI units unless stated; give",
        "# one of mass_kg and linear_density_kg_m, and one of diameter_m and second_moment_m4.",
        "# Changing length_m or the section without the mass keeps the prototype's mass",
        "# (a warning says so).",
        "",
    ]
    twins = {k: a for _, k, a in _ALTERNATIVES} | {a: k for _, k, a in _ALTERNATIVES}
    prototype = SensorConfig()
    for section, cls in _SECTION_CLASSES.items():
        doc = (cls.__doc__ or "").strip().splitlines()[0]
        lines += [f"[{section}]", f"# {doc}"]
        for spec in KEYS:
            if spec.section != section:
                continue
            twin = twins.get(spec.name)
            note = f" Give it or {twin}, not both." if twin else ""
            choices = f" One of: {', '.join(spec.choices)}." if spec.choices else ""
            lines.append(f"# {spec.doc}{note}{choices} [{spec.unit}]")
            value = spec.default
            if value is None:  # an alternative: the prototype's value in this key's terms
                value = {"linear_density_kg_m": prototype.beam.linear_density}.get(
                    spec.name, prototype.beam.second_moment
                )
            lines.append(f"# {spec.name} = {_short(value)}")
        lines.append("")
    return "\n".join(lines)


def derived_quantities(cfg: SensorConfig) -> list[tuple[str, float, str]]:
    """Derived quantities as (name, value, unit) rows, for display and reports."""
    b = cfg.beam
    return [
        ("second moment of area I", b.second_moment, "m^4"),
        ("linear density rho", b.linear_density, "kg/m"),
        ("mass m", b.mass, "kg"),
        ("flexural rigidity EI", b.flexural_rigidity, "N·m^2"),
        ("gravity stiffness K at theta_u = 0", cfg.gravity_stiffness(0.0), "1/m^3"),
        ("grasp zone start x2", cfg.grasp_zone_m[0], "m"),
        ("grasp zone end L", cfg.grasp_zone_m[1], "m"),
        (
            "base moment of gravity, horizontal, -rho g L^2/2",
            -b.linear_density * cfg.environment.gravity_m_s2 * b.length_m**2 / 2,
            "N·m",
        ),
    ]


def format_config(cfg: SensorConfig) -> str:
    """Human-readable resolved configuration with derived quantities and units."""
    lines = [f"# sensor configuration from {cfg.source}"]
    for section in SECTIONS:
        lines.append(f"[{section}]")
        part = getattr(cfg, section)
        for f in fields(part):
            value = getattr(part, f.name)
            if value is None:
                continue
            spec = key_spec(section, f.name)
            text = f'"{value}"' if spec.choices else f"{value:.6g}"
            lines.append(f"{f.name:<22} = {text:<12} # {spec.unit}: {spec.doc}")
        lines.append("")
    lines.append("# derived")
    for name, value, unit in derived_quantities(cfg):
        lines.append(f"# {name:<48} {value:.6g} {unit}")
    return "\n".join(lines)


def valid_range(spec: KeySpec) -> str:
    """The documented valid range of a key, as checked by :func:`validate` (the rules of
    :func:`_check_rules` that tie keys together are in ``docs/config.md``); the reason for
    the upper bound is :attr:`KeySpec.reason`."""
    if spec.choices:
        return "one of " + ", ".join(f"`{c}`" for c in spec.choices)
    upper = f"<= {spec.maximum_text}"
    if spec.strictly_positive:
        return f"> 0, {upper}"
    if spec.minimum == -math.inf:
        return f"\\|value\\| {upper}"
    return f">= {spec.minimum:g}, {upper}"


def format_key_tables() -> str:
    """Markdown tables of every key (key, default, unit, meaning, valid range, the reason
    for its upper bound), one per section.

    This is the end of ``docs/config.md`` from its ``## [beam]`` heading on; a test checks
    that the committed file still ends with this text.

    Returns
    -------
    str
        One ``## [section]`` heading and table per section, ``—`` for no default.
    """
    blocks = []
    for section in _SECTION_CLASSES:
        rows = [
            f"## [{section}]",
            "",
            "| key | default | unit | meaning | valid range | why not larger |",
            "|---|---|---|---|---|---|",
        ]
        for spec in KEYS:
            if spec.section == section:
                if spec.choices:
                    default = f'`"{spec.default}"`'
                else:
                    default = "—" if spec.default is None else f"{spec.default:g}"
                meaning = spec.doc.replace("|", "\\|")
                reason = spec.reason.replace("|", "\\|") or "—"
                rows.append(
                    f"| `{spec.name}` | {default} | {spec.unit} | {meaning} | "
                    f"{valid_range(spec)} | {reason} |"
                )
        blocks.append("\n".join(rows) + "\n")
    return "\n".join(blocks)
