"""Sensor configuration: the beam, the gauges and the estimator, loaded from TOML.

The paper's prototype (section V of the paper) is the default for every key. Only what
the user states is stored; derived quantities (second moment of area I, linear density ρ,
flexural rigidity EI, the gravity stiffness K at an attitude, the grasp zone [x2, L]) are
computed by properties and methods.

This package re-exports every name of its modules, each with one job: ``keyspec`` (how a
key and its bounds are declared, and one value checked against them), ``sections`` and
``estimator`` (the section dataclasses), ``keys`` (the key index and alternative pairs),
``sensor`` (:class:`SensorConfig`, its validation and the keys its estimator does not
read), ``toml_io`` (reading and writing files) and ``display`` (the text of ``config show``
and the docs' key tables). Import the names from here.

Each key is written once: as a field of its section's dataclass, declared with
:func:`~beaksense.config.keyspec._key`, which puts the default in the field and the unit,
meaning and bounds in the field's metadata. :data:`KEYS` (and :func:`key_spec`), the
validation, the error messages, ``beaksense config show`` and the key tables of
``docs/config.md`` (:func:`format_key_tables`) are derived from those fields.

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

from beaksense.config.display import (
    derived_quantities,
    format_config,
    format_key_tables,
    valid_range,
)
from beaksense.config.estimator import (
    ESTIMATOR_METHODS,
    EstimatorConfig,
)
from beaksense.config.keys import (
    ALTERNATIVES,
    KEYS,
    PROVENANCE_TABLE,
    SECTIONS,
    SECTIONS_OPTIONAL,
    SECTIONS_REQUIRED,
    key_spec,
)
from beaksense.config.keys import _warn_geometry_without_mass as _warn_geometry_without_mass
from beaksense.config.keyspec import (
    DENSEST_KG_M3,
    FILTER_BANDWIDTH_SAMPLES,
    LARGEST_RAW_UNITS,
    LONGEST_SPAN_S,
    DerivedBound,
    KeySpec,
    same_value,
    short_repr,
)
from beaksense.config.sections import (
    STANDARD_GRAVITY_M_S2,
    BeamConfig,
    CalibrationConfig,
    ControlConfig,
    EnvironmentConfig,
    GaugeConfig,
)
from beaksense.config.sensor import (
    SensorConfig,
    ignored_keys,
    validate,
)
from beaksense.config.toml_io import (
    TOML_TOO_DEEP,
    config_from_mapping,
    config_from_toml,
    config_template,
    config_to_toml,
    load_config,
    parse_toml,
    toml_value,
)

__all__ = [
    "ALTERNATIVES",
    "DENSEST_KG_M3",
    "ESTIMATOR_METHODS",
    "FILTER_BANDWIDTH_SAMPLES",
    "KEYS",
    "LARGEST_RAW_UNITS",
    "LONGEST_SPAN_S",
    "PROVENANCE_TABLE",
    "SECTIONS",
    "SECTIONS_OPTIONAL",
    "SECTIONS_REQUIRED",
    "STANDARD_GRAVITY_M_S2",
    "TOML_TOO_DEEP",
    "BeamConfig",
    "CalibrationConfig",
    "ControlConfig",
    "DerivedBound",
    "EnvironmentConfig",
    "EstimatorConfig",
    "GaugeConfig",
    "KeySpec",
    "SensorConfig",
    "config_from_mapping",
    "config_from_toml",
    "config_template",
    "config_to_toml",
    "derived_quantities",
    "format_config",
    "format_key_tables",
    "ignored_keys",
    "key_spec",
    "load_config",
    "parse_toml",
    "same_value",
    "short_repr",
    "toml_value",
    "valid_range",
    "validate",
]
