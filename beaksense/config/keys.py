"""The index of the configuration's keys: the sections in file order, :data:`KEYS` built
from the section dataclasses' fields, :func:`key_spec`, the alternative key pairs, the
provenance table a file may carry, and the warning for a geometry changed without its mass.
"""

from __future__ import annotations

import warnings
from dataclasses import fields
from typing import cast

from beaksense.config.estimator import EstimatorConfig
from beaksense.config.keyspec import KeySpec
from beaksense.config.sections import (
    BeamConfig,
    CalibrationConfig,
    ControlConfig,
    EnvironmentConfig,
    GaugeConfig,
)
from beaksense.errors import ConfigWarning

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
