"""The complete configuration, :class:`SensorConfig` (its sections, derived quantities,
``with_values`` and the sensor comparison), and its checks as a whole: :func:`validate`
(every key's bounds and the rules that tie keys together, when a configuration is created)
and :func:`ignored_keys` (the ``[estimator]`` keys the configured estimator does not read,
with the warning when a file sets one of them).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, fields, replace
from typing import Any

from beaksense.config.estimator import EstimatorConfig
from beaksense.config.keys import (
    _ALTERNATIVE_KEYS,
    _ALTERNATIVES,
    _KEY_INDEX,
    _SECTION_CLASSES,
    KEYS,
    _warn_geometry_without_mass,
    key_spec,
)
from beaksense.config.keyspec import (
    DerivedBound,
    KeySpec,
    _as_float,
    _parse_value,
    same_value,
    short_repr,
)
from beaksense.config.sections import (
    BeamConfig,
    CalibrationConfig,
    ControlConfig,
    EnvironmentConfig,
    GaugeConfig,
)
from beaksense.errors import ConfigError, IgnoredKeysWarning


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
