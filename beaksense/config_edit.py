"""Edit a sensor configuration file in place, keeping its comments and layout.

:func:`set_config_values` sets ``[section] key = value`` pairs in a TOML configuration with
``tomlkit``, which keeps every comment, blank line and the order of the keys. Keys that
are already there keep their line (and their end-of-line comment); new keys are appended
to their section; a missing section is appended to the file. The edited text is validated
as a whole configuration (unknown keys, units, bounds) before the file is replaced, so a
bad value leaves the file untouched.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import tomllib
from collections.abc import Mapping
from pathlib import Path

from beaksense.config import SensorConfig, config_from_mapping
from beaksense.errors import ConfigError

#: The text a missing file starts from: the required sections, empty (prototype values).
MINIMAL_CONFIG = "[beam]\n\n[gauges]\n\n[estimator]\n"

Value = float | int | str | bool


def set_config_values(
    path: str | Path, values: Mapping[str, Mapping[str, Value]], *, create: bool = True
) -> SensorConfig:
    """Set ``values[section][key]`` in the TOML file ``path``, keeping comments and layout.

    Parameters
    ----------
    path : str or Path
        The configuration file. A missing file is created from :data:`MINIMAL_CONFIG`
        when ``create`` is true.
    values : mapping of section -> mapping of key -> value
        E.g. ``{"estimator": {"cutoff_rad_s": 15.4, "impact_threshold_nm": 0.012}}``.
    create : bool
        Create a missing file (otherwise a missing file is an error).

    Returns
    -------
    SensorConfig
        The configuration of the edited file.

    Raises
    ------
    ConfigError
        The file is not valid TOML, or the edited configuration is not valid (the message
        names the file and the key); the file is then left unchanged.
    """
    from beaksense.extras import require

    tomlkit = require("tomlkit", "editing a configuration file")
    TOMLKitError = require("tomlkit.exceptions").TOMLKitError

    p = Path(path)
    if p.exists():
        text = p.read_text(encoding="utf-8")
    elif create:
        text = MINIMAL_CONFIG
    else:
        raise ConfigError(f"{p}: configuration file not found")
    try:
        doc = tomlkit.parse(text)
    except TOMLKitError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from exc
    for section, pairs in values.items():
        if section not in doc:
            doc.add(tomlkit.nl())
            doc.add(section, tomlkit.table())
        table = doc[section]
        if not isinstance(table, Mapping):
            raise ConfigError(f"{p}: {section!r} is not a table")
        for key, value in pairs.items():
            number = isinstance(value, int | float) and not isinstance(value, bool)
            table[key] = float(value) if number else value  # type: ignore[index]
    new_text = tomlkit.dumps(doc)
    if not new_text.endswith("\n"):
        new_text += "\n"
    cfg = config_from_mapping(tomllib.loads(new_text), source=str(p))
    _replace_file(p, new_text)
    return cfg


def _replace_file(path: Path, text: str) -> None:
    """Write ``text`` to a unique temporary file beside ``path``, fsync it and rename it
    over ``path``: ``path`` is never cut, and no other file is touched."""
    fd, tmp = tempfile.mkstemp(dir=path.parent or ".", prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


__all__ = ["MINIMAL_CONFIG", "set_config_values"]
