"""Configuration files: parsing TOML with clear errors, building a configuration from a
mapping (unknown sections and keys, alternatives, wrong types named with the file),
:func:`load_config`, writing a configuration back as TOML, and the commented template that
``beaksense config init`` writes.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

from beaksense.config.keys import (
    _ALTERNATIVES,
    _KEY_INDEX,
    _SECTION_CLASSES,
    KEYS,
    PROVENANCE_TABLE,
    SECTIONS,
    _warn_geometry_without_mass,
)
from beaksense.config.keyspec import _parse_value, short_repr
from beaksense.config.sections import BeamConfig
from beaksense.config.sensor import SensorConfig, _warn_ignored_keys
from beaksense.errors import ConfigError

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
    from beaksense.compat import tomllib  # start-up: only to read TOML, not to write a log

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
        import json  # start-up: only for a name's value, not at each configuration load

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
