"""A configuration key: how it is declared (:class:`KeySpec`, the field makers :func:`_key`
and :func:`_choice`), the upper bounds shared by several keys (:class:`DerivedBound`, the
longest span, the filter and rate limits) with the reasons they give, and one value checked
against its key (parsed from TOML or as given, compared by :func:`same_value`, shown cut
short by :func:`short_repr`).

The section dataclasses (:mod:`beaksense.config.sections`,
:mod:`beaksense.config.estimator`) declare every key with these; :data:`KEYS
<beaksense.config.keys.KEYS>` is built from their fields.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from beaksense.errors import ConfigError

#: A :class:`~beaksense.config.SensorConfig`, typed loosely here: the configuration is
#: built on this module, so naming its class would be an import cycle.
AnyConfig = Any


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

    def upper_bound(self, cfg: AnyConfig) -> float:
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
    bound: Callable[[AnyConfig], float]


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


def same_value(a: Any, b: Any) -> bool:
    """Whether two configuration values are the same: floats to 1e-12 relative (a value
    through a TOML round trip, or computed from its twin key), anything else exactly."""
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    return bool(a == b)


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
