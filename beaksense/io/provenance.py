"""The sensor travels with its data: the configuration and software version in every file.

Every recording beaksense writes carries the full resolved sensor configuration and the
version of beaksense that wrote it, as one TOML document (:func:`config_to_metadata`)::

    [beaksense]
    version = "0.1.0"
    config_source = "lab-beak.toml"

    [beam]
    length_m = 0.2
    mass_kg = 0.004
    ...

It is stored in the Parquet schema metadata and the MCAP metadata under
:data:`CONFIG_METADATA_KEY` (the version also under :data:`VERSION_METADATA_KEY`), and in a
sidecar file ``NAME.csv.toml`` next to a CSV (:func:`sidecar_path`), so that the CSV itself
stays plain and ``pandas.read_csv`` reads it without options.

Reading, the recording's own configuration is the default. A configuration the user gives
as well (``--config``) is checked against it by :func:`check_config_agrees`: the keys that
describe the sensor (:data:`SENSOR_SECTIONS` and ``[estimator] sample_period_s``) must
agree, otherwise the error names each differing key with both values (a warning instead
with ``force``); the other ``[estimator]`` keys say how to estimate, not what was measured,
so the user's values apply.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from beaksense import __version__
from beaksense.config import (
    ALTERNATIVES,
    PROVENANCE_TABLE,
    SECTIONS,
    BeamConfig,
    SensorConfig,
    _warn_geometry_without_mass,
    config_from_mapping,
    config_to_toml,
    parse_toml,
    same_value,
    toml_value,
)
from beaksense.errors import BeaksenseWarning, ConfigError, ConfigWarning, LogFormatError

#: Metadata key (Parquet schema metadata, MCAP metadata record) of the TOML document.
CONFIG_METADATA_KEY = "beaksense.config"
#: Metadata key of the software version that wrote the file.
VERSION_METADATA_KEY = "beaksense.version"
#: Metadata key of the writer's comments (a JSON list of strings) in Parquet and MCAP.
COMMENTS_METADATA_KEY = "beaksense.comments"
#: Sections whose every key describes the sensor itself (checked against ``--config``).
SENSOR_SECTIONS: tuple[str, ...] = ("beam", "gauges", "environment", "calibration")
#: ``[estimator]`` keys that describe the recording rather than the estimation.
SENSOR_ESTIMATOR_KEYS: tuple[str, ...] = ("sample_period_s",)
#: Suffix added to a CSV's name for its sidecar (``run.csv`` → ``run.csv.toml``).
SIDECAR_SUFFIX = ".toml"
_PROVENANCE_TABLE = PROVENANCE_TABLE
_SIDECAR_FORMAT = 1


def config_to_metadata(cfg: SensorConfig) -> str:
    """The full resolved configuration and the software version as one TOML document.

    Parameters
    ----------
    cfg : SensorConfig

    Returns
    -------
    str
        A ``[beaksense]`` table (``version``, ``config_source``) and one table per section
        with every key that is set; :func:`config_from_metadata` reads it back exactly.
    """
    head = [
        f"[{_PROVENANCE_TABLE}]",
        f"version = {toml_value(__version__)}",
        f"config_source = {toml_value(cfg.source)}",
        "",
    ]
    return "\n".join(head) + "\n" + config_to_toml(cfg)


def provenance_metadata(cfg: SensorConfig) -> dict[str, str]:
    """Key–value metadata for a binary format: the configuration document and the version."""
    return {CONFIG_METADATA_KEY: config_to_metadata(cfg), VERSION_METADATA_KEY: __version__}


def config_from_metadata(text: str, source: str) -> SensorConfig:
    """The configuration stored by :func:`config_to_metadata` (its ``[beaksense]`` table is
    provenance, not configuration).

    Parameters
    ----------
    text : str
        The TOML document.
    source : str
        The recording it comes from; the configuration's ``source`` is
        ``"SOURCE (recorded configuration)"`` and every error starts with it.

    Raises
    ------
    ConfigError
        Not TOML, an unknown section or key (a typo, or a file written by a newer
        beaksense), or a bad value; the message names the section or key and ``source``.
    """
    where = f"{source} (recorded configuration)"
    return config_from_mapping(parse_toml(text, where), where)


def metadata_version(text: str) -> str | None:
    """The beaksense version recorded in a :func:`config_to_metadata` document, if any."""
    try:
        table = parse_toml(text, "<metadata>").get(_PROVENANCE_TABLE, {})
    except ConfigError:
        return None
    version = table.get("version") if isinstance(table, dict) else None
    return version if isinstance(version, str) else None


# --- the check against a user's configuration ------------------------------------------


def _sensor_keys() -> list[tuple[str, str]]:
    keys = [
        (section, f.name)
        for section in SENSOR_SECTIONS
        for f in fields(getattr(SensorConfig(), section))
    ]
    return keys + [("estimator", name) for name in SENSOR_ESTIMATOR_KEYS]


def config_differences(file_cfg: SensorConfig, user_cfg: SensorConfig) -> list[str]:
    """The sensor keys ``user_cfg`` gives with another value than ``file_cfg``.

    Only keys ``user_cfg`` states (:meth:`SensorConfig.is_stated`) are compared. A key of
    an alternative pair (mass/density, diameter/second moment) is compared with the value
    the recording's configuration gives for it, so ``mass_kg = 0.0055`` agrees with a
    recorded ``linear_density_kg_m`` of 0.0055 / L.

    Returns
    -------
    list of str
        One ``"[section] key = user value (recording: file value)"`` per difference.
    """
    out: list[str] = []
    for section, name in _sensor_keys():
        if not user_cfg.is_stated(section, name):
            continue
        mine = getattr(getattr(user_cfg, section), name)
        if mine is None:  # the unset twin of an alternative pair: its twin is compared
            continue
        theirs = _as_key(file_cfg, section, name)
        if not same_value(mine, theirs):
            out.append(f"[{section}] {name} = {mine!r} (recording: {theirs!r})")
    return out


def _as_key(cfg: SensorConfig, section: str, name: str) -> Any:
    """The value of ``[section] name`` in ``cfg``, computed from its twin when that is set."""
    b = cfg.beam
    if section == "beam" and name == "mass_kg":
        return b.mass
    if section == "beam" and name == "linear_density_kg_m":
        return b.linear_density
    if section == "beam" and name == "second_moment_m4":
        return b.second_moment
    if section == "beam" and name == "diameter_m":
        return (
            b.diameter_m if b.diameter_m is not None else (64 * b.second_moment / math.pi) ** 0.25
        )
    return getattr(getattr(cfg, section), name)


def _overlay(file_cfg: SensorConfig, user_cfg: SensorConfig) -> SensorConfig:
    """``file_cfg`` with every key ``user_cfg`` states taken from ``user_cfg``."""
    if user_cfg.stated is None:
        return user_cfg
    parts = {}
    for section in SECTIONS:
        mine, theirs = getattr(user_cfg, section), getattr(file_cfg, section)
        changes = {}
        for f in fields(mine):
            if user_cfg.is_stated(section, f.name):
                changes[f.name] = getattr(mine, f.name)
        for sec, primary, alternative in ALTERNATIVES:
            if sec == section and (primary in changes or alternative in changes):
                changes[primary] = getattr(mine, primary)
                changes[alternative] = getattr(mine, alternative)
        parts[section] = replace(theirs, **changes)
    source = f"{file_cfg.source} with {user_cfg.source}"
    return SensorConfig(**parts, source=source, stated=None)


def check_config_agrees(
    file_cfg: SensorConfig | None,
    user_cfg: SensorConfig | None,
    *,
    force: bool = False,
) -> SensorConfig:
    """The configuration to estimate a recording with, from its own and the user's.

    Parameters
    ----------
    file_cfg : SensorConfig or None
        The recording's configuration (None: the file carries none).
    user_cfg : SensorConfig or None
        The user's (``--config``; None: not given).
    force : bool
        On a disagreement, warn (:class:`ConfigWarning`) and use the user's values.

    Returns
    -------
    SensorConfig
        ``user_cfg`` (or the prototype) when the file has none; ``file_cfg`` when the user
        gives none; otherwise ``file_cfg`` with the keys ``user_cfg`` states taken from it.

    Raises
    ------
    ConfigError
        A sensor key of ``user_cfg`` disagrees with the recording's (see
        :func:`config_differences`) and ``force`` is false; the message names every key.
    """
    if file_cfg is None:
        if user_cfg is None:
            return SensorConfig()
        _warn_mass_kept(user_cfg, BeamConfig(), user_cfg.beam)
        return user_cfg
    if user_cfg is None:
        return file_cfg
    diffs = config_differences(file_cfg, user_cfg)
    if diffs:
        what = (
            f"{user_cfg.source} disagrees with the configuration recorded in "
            f"{file_cfg.source.removesuffix(' (recorded configuration)')}: {'; '.join(diffs)}"
        )
        if not force:
            raise ConfigError(
                f"{what}. Leave out --config to use the recording's, or give --force to use yours"
            )
        warnings.warn(f"{what}; using yours (--force)", ConfigWarning, stacklevel=2)
    merged = _overlay(file_cfg, user_cfg)
    _warn_mass_kept(user_cfg, file_cfg.beam, merged.beam)
    return merged


def _warn_mass_kept(user_cfg: SensorConfig, before: BeamConfig, after: BeamConfig) -> None:
    """The geometry-without-mass warning of ``user_cfg``, against the beam it is laid over
    (the recording's, or the prototype's when the recording carries none), so that it names
    the mass that is really kept. A loader that hands its result to
    :func:`check_config_agrees` may silence its own warning (it measured against the
    prototype)."""
    if user_cfg.stated is not None:
        _warn_geometry_without_mass(user_cfg.stated, before, after, user_cfg.source)


# --- the CSV sidecar ---------------------------------------------------------------------


def sidecar_path(path: str | Path) -> Path:
    """The sidecar of a CSV: ``run.csv`` → ``run.csv.toml``."""
    p = Path(path)
    return p.with_name(p.name + SIDECAR_SUFFIX)


def file_digest(path: str | Path) -> tuple[int, str]:
    """(size in bytes, SHA-256 hex digest) of a file, read in constant memory."""
    h = hashlib.sha256()
    size = 0
    with Path(path).open("rb") as handle:
        while chunk := handle.read(1 << 20):
            h.update(chunk)
            size += len(chunk)
    return size, h.hexdigest()


def write_sidecar(
    path: str | Path,
    cfg: SensorConfig | None,
    columns: dict[str, str] | None = None,
    comments: list[str] | tuple[str, ...] | None = None,
    *,
    complete: bool = True,
) -> Path:
    """Write the sidecar of the CSV ``path``.

    It holds the software version, the CSV's size and SHA-256 (so that a sidecar left
    beside a replaced CSV is not believed), the columns' units, the writer's comments and
    the configuration (when ``cfg`` is given). With ``complete=False`` (a CSV still being
    written, such as a live recording, whose sidecar is written again when it is closed)
    the size and digest are left out and ``complete = false`` says why.

    Returns
    -------
    Path
        The sidecar's path.
    """
    lines = [
        f"# beaksense metadata of {Path(path).name}: sensor configuration and provenance",
        *(f"# {c}" for c in comments or ()),
        f"[{_PROVENANCE_TABLE}]",
        f"version = {toml_value(__version__)}",
        f"sidecar_format = {_SIDECAR_FORMAT}",
        f"data_file = {toml_value(Path(path).name)}",
    ]
    if complete:
        size, digest = file_digest(path)
        lines += [f"data_bytes = {size}", f"data_sha256 = {toml_value(digest)}"]
    else:
        lines.append("complete = false")
    if cfg is not None:
        lines.append(f"config_source = {toml_value(cfg.source)}")
    if comments:
        lines.append(f"comments = [{', '.join(toml_value(c) for c in comments)}]")
    lines.append("")
    if columns:
        lines.append(f"[{_PROVENANCE_TABLE}.units]")
        lines += [f"{json.dumps(k)} = {toml_value(u)}" for k, u in columns.items()]
        lines.append("")
    if cfg is not None:
        lines.append(config_to_toml(cfg))
    side = sidecar_path(path)
    side.write_text("\n".join(lines), encoding="utf-8")
    return side


@dataclass(frozen=True)
class Provenance:
    """What a recording says about itself.

    Attributes
    ----------
    version : str or None
        The beaksense version that wrote it.
    config : SensorConfig or None
        Its sensor configuration.
    units : dict
        Column → unit.
    comments : tuple of str
        The writer's comments (e.g. the simulator's ground truth of the grasp).
    """

    version: str | None
    config: SensorConfig | None
    units: dict[str, str]
    comments: tuple[str, ...] = ()


def read_sidecar(path: str | Path) -> Provenance | None:
    """The provenance in the sidecar of the CSV ``path``; None without a sidecar.

    Raises
    ------
    LogFormatError
        The sidecar is unreadable or belongs to another content of the CSV (size or
        SHA-256 differ: the CSV changed after the sidecar was written). A sidecar marked
        ``complete = false`` (a live recording that was not closed) is not checked; a
        :class:`~beaksense.errors.BeaksenseWarning` says so.
    ConfigError
        Its configuration has an unknown section or key, or a bad value (the message
        names the section or key and the sidecar).
    """
    side = sidecar_path(path)
    if not side.is_file():
        return None
    try:
        text = side.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise LogFormatError(f"{side}: unreadable metadata sidecar ({exc})") from None
    data = parse_toml(text, f"{side}: unreadable metadata sidecar", LogFormatError)
    table = data.get(_PROVENANCE_TABLE, {})
    if not isinstance(table, dict):
        raise LogFormatError(f"{side}: [{_PROVENANCE_TABLE}] must be a table")
    if table.get("complete", True) is False:
        warnings.warn(
            f"{path}: its recording was not closed (a live session killed or cut off?): the "
            "samples up to its last whole line are read; its size and checksum were never "
            "recorded",
            BeaksenseWarning,
            stacklevel=2,
        )
    elif _digest_differs(path, table):
        raise LogFormatError(
            f"{side}: the metadata sidecar does not belong to {path} as it is now (size or "
            "SHA-256 differ: the CSV changed after it was written); delete or fix the sidecar"
        )
    cfg = None
    rest = {k: v for k, v in data.items() if k != _PROVENANCE_TABLE}
    if rest:  # an unknown section (a typo such as [beem]) is an error, not ignored
        cfg = config_from_mapping(rest, source=f"{side} (recorded configuration)")
    units = table.get("units", {})
    version = table.get("version")
    comments = table.get("comments", [])
    return Provenance(
        version if isinstance(version, str) else None,
        cfg,
        {str(k): str(v) for k, v in units.items()} if isinstance(units, dict) else {},
        tuple(str(c) for c in comments) if isinstance(comments, list) else (),
    )


def _digest_differs(path: str | Path, table: dict[str, Any]) -> bool:
    size, digest = file_digest(path)
    return table.get("data_bytes") != size or table.get("data_sha256") != digest


def provenance_from_metadata(metadata: dict[str, str], source: str) -> Provenance | None:
    """The provenance in a binary format's key–value metadata; None if it has none."""
    text = metadata.get(CONFIG_METADATA_KEY)
    version = metadata.get(VERSION_METADATA_KEY)
    if text is None and version is None:
        return None
    cfg = config_from_metadata(text, source) if text is not None else None
    if version is None and text is not None:
        version = metadata_version(text)
    return Provenance(version, cfg, {}, comments_from_metadata(metadata))


def comments_metadata(comments: Iterable[str] | None) -> dict[str, str]:
    """Key–value metadata for a binary format holding the writer's comments (none: {})."""
    items = [str(c) for c in comments or ()]
    return {COMMENTS_METADATA_KEY: json.dumps(items)} if items else {}


def comments_from_metadata(metadata: dict[str, str]) -> tuple[str, ...]:
    """The comments in a binary format's metadata (a JSON list; anything else: none)."""
    try:
        items = json.loads(metadata.get(COMMENTS_METADATA_KEY, "[]"))
    except ValueError:
        return ()
    return tuple(str(c) for c in items) if isinstance(items, list) else ()
