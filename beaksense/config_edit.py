"""Edit a sensor configuration file in place, keeping its comments and layout.

:func:`set_config_values` sets ``[section] key = value`` pairs in a TOML configuration with
``tomlkit``, which keeps every comment, blank line and the order of the keys. Keys that
are already there keep their line (and their end-of-line comment); new keys are appended
to their section (on the commented line of a ``beaksense config init`` template, if it has
one); a missing section is appended to the file. A link is followed (the file it points
to is edited); the file keeps its permission bits, byte-order mark and line endings. The
edited text is validated as a whole configuration (unknown keys, units, bounds) before the
file is replaced, so a bad value leaves the file untouched.
"""

from __future__ import annotations

import codecs
import contextlib
import os
import re
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path

from beaksense.compat import tomllib
from beaksense.config import TOML_TOO_DEEP, SensorConfig, config_from_mapping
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
    target = p.resolve() if p.is_symlink() else p  # edit the file a link points to
    bom, crlf = b"", False
    if target.exists():
        raw = target.read_bytes()
        if raw.startswith(codecs.BOM_UTF8):
            bom, raw = codecs.BOM_UTF8, raw[len(codecs.BOM_UTF8) :]
        crlf = b"\r\n" in raw
        try:
            text = raw.decode("utf-8").replace("\r\n", "\n")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    elif create:
        text = MINIMAL_CONFIG
    else:
        raise ConfigError(f"{p}: configuration file not found")
    too_deep = ConfigError(f"{p}: not valid here: {TOML_TOO_DEEP}")
    try:
        text = _uncomment_template_lines(text, tomllib.loads(text), values)
    except tomllib.TOMLDecodeError:
        pass  # tomlkit names the error below
    except RecursionError:
        raise too_deep from None
    try:
        doc = tomlkit.parse(text)
    except TOMLKitError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from exc
    except RecursionError:
        raise too_deep from None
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
    if crlf:
        new_text = new_text.replace("\n", "\r\n")
    _replace_file(target, bom + new_text.encode("utf-8"))
    return cfg


def _uncomment_template_lines(
    text: str, parsed: Mapping[str, object], values: Mapping[str, Mapping[str, Value]]
) -> str:
    """Turn a template's commented key line (``# key = value``, as ``beaksense config init``
    writes it) into the key's line when the key is set and not yet in its section, so the
    value lands where the template documents it rather than at the section's end."""
    lines = text.split("\n")
    for section, pairs in values.items():
        present = parsed.get(section, {})
        if not isinstance(present, Mapping):
            continue
        header = re.compile(rf"^\s*\[\s*{re.escape(section)}\s*\]\s*(#.*)?$")
        start = next((i for i, line in enumerate(lines) if header.match(line)), None)
        if start is None:
            continue
        end = next(
            (i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("[")),
            len(lines),
        )
        for key in pairs:
            if key in present:
                continue
            commented = re.compile(rf"^#\s?({re.escape(key)}\s*=.*)$")
            for i in range(start + 1, end):
                match = commented.match(lines[i])
                if match:
                    lines[i] = match.group(1)
                    break
    candidate = "\n".join(lines)
    try:
        tomllib.loads(candidate)
    except tomllib.TOMLDecodeError:
        return text  # a commented line that is not TOML: leave the text as it was
    return candidate


def _replace_file(path: Path, data: bytes) -> None:
    """Write ``data`` to a unique temporary file beside ``path``, fsync it and rename it
    over ``path``: ``path`` is never cut, and no other file is touched. The file keeps its
    permission bits (a new file gets the usual ones, 0666 less the umask)."""
    if path.exists():
        mode = stat.S_IMODE(path.stat().st_mode)
    else:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(dir=path.parent or ".", prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fchmod(handle.fileno(), mode)
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


__all__ = ["MINIMAL_CONFIG", "set_config_values"]
