"""Raw CSV: gauge readings (ADC counts or volts) and encoder counts, before calibration.

Format (``docs/formats.md``): optional ``#`` comment lines, one header row, one row per
sample. Required columns ``t`` [s], ``gauge1_raw``, ``gauge2_raw`` [raw units: V or ADC
counts] and ``encoder_counts`` [counts]; optional ``theta_l`` [rad]; other columns (for
example the live recorder's ``seq``) are carried as extras. The file is told apart from a
log CSV (docs/log-format.md) by its header: it has ``gauge1_raw`` and no ``gamma1``.

Conversion uses the ``[calibration]`` section of the sensor configuration::

    Γi = gain_i · (raw_i − offset_i)                 [N·m]
    θm = theta_m_zero_rad + counts · rad_per_count    [rad]

The raw columns are kept as extras of the converted :class:`~beaksense.recording.Recording`
so that raw → log → raw is lossless.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import numpy as np

from beaksense.config import CalibrationConfig, SensorConfig
from beaksense.errors import LogFormatError
from beaksense.io.logs import (
    CsvSampleReader,
    capped_lines,
    concatenate_blocks,
    iter_csv_blocks,
    write_csv_header,
    write_csv_rows,
    write_csv_sidecar,
)
from beaksense.io.output import atomic_open
from beaksense.recording import Recording, check_extra_names

RAW_REQUIRED: tuple[str, ...] = ("t", "gauge1_raw", "gauge2_raw", "encoder_counts")
RAW_OPTIONAL: tuple[str, ...] = ("theta_l",)
#: The raw readings of a raw CSV, carried as extras of the calibrated recording.
RAW_COLUMNS: tuple[str, ...] = ("gauge1_raw", "gauge2_raw", "encoder_counts")
RAW_HINT = "t,gauge1_raw,gauge2_raw,encoder_counts[,theta_l]"


def raw_to_si(
    cal: CalibrationConfig, gauge1: float, gauge2: float, counts: float
) -> tuple[float, float, float]:
    """(Γ1 [N·m], Γ2 [N·m], θm [rad]) from raw readings with the calibration."""
    return (
        cal.gauge1_gain_nm_per_unit * (gauge1 - cal.gauge1_offset_units),
        cal.gauge2_gain_nm_per_unit * (gauge2 - cal.gauge2_offset_units),
        cal.theta_m_zero_rad + counts * cal.rad_per_count,
    )


def si_to_raw(
    cal: CalibrationConfig, gamma1: float, gamma2: float, theta_m: float
) -> tuple[float, float, float]:
    """Inverse of :func:`raw_to_si` (counts not rounded)."""
    return (
        gamma1 / cal.gauge1_gain_nm_per_unit + cal.gauge1_offset_units,
        gamma2 / cal.gauge2_gain_nm_per_unit + cal.gauge2_offset_units,
        (theta_m - cal.theta_m_zero_rad) / cal.rad_per_count,
    )


def is_raw_header(header: list[str]) -> bool:
    """True if a CSV header names a raw recording (``gauge1_raw`` and no ``gamma1``)."""
    names = {h.strip() for h in header}
    return "gauge1_raw" in names and "gamma1" not in names


def first_header(path: str | Path) -> list[str] | None:
    """The header row of a CSV file (skipping ``#`` comments), or ``None`` if empty."""

    with Path(path).open(newline="", encoding="utf-8", errors="replace") as handle:
        for row in csv.reader(capped_lines(handle, str(path))):
            if not row or row[0].lstrip().startswith("#"):
                continue
            return [h.strip() for h in row]
    return None


def _raw_reader(handle: io.TextIOBase, source: str) -> CsvSampleReader:
    """The shared CSV row parser, with the raw recording's columns."""
    return CsvSampleReader(handle, source, RAW_REQUIRED, RAW_OPTIONAL, RAW_HINT)


def _open(path: Path) -> io.TextIOBase:
    try:
        return path.open(newline="", encoding="utf-8")
    except FileNotFoundError as exc:
        raise LogFormatError(f"{path}: no such recording") from exc


def iter_raw_samples(
    path: str | Path, cfg: SensorConfig | None = None, handle: IO[bytes] | None = None
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield calibrated (t, Γ1, Γ2, θm, θl) per row of a raw CSV, in constant memory
    (``handle``: a binary stream to read instead of opening ``path``)."""
    p = Path(path)
    cal = (cfg or SensorConfig()).calibration
    stream = _open(p) if handle is None else io.TextIOWrapper(handle, encoding="utf-8", newline="")
    with stream as text:
        reader = _raw_reader(text, str(p) if handle is None else "<stdin>")
        it, i1, i2, ie = (reader.index[c] for c in RAW_REQUIRED)
        il = reader.index.get("theta_l")
        for v in reader:
            g1, g2, tm = raw_to_si(cal, v[i1], v[i2], v[ie])
            yield v[it], g1, g2, tm, (v[il] if il is not None else 0.0)
        if reader.count == 0:
            raise LogFormatError(f"{p}: header only, no samples")


def read_raw_csv(path: str | Path, cfg: SensorConfig | None = None) -> Recording:
    """Read a raw CSV and convert it with ``cfg.calibration`` into a :class:`Recording`.

    The raw columns ``gauge1_raw``, ``gauge2_raw``, ``encoder_counts`` and any other extra
    column are kept in ``extras``.

    Raises
    ------
    LogFormatError
        Empty file, header only, missing column, wrong field count, non-numeric cell or
        non-increasing time, naming the file, line and column.
    """
    p = Path(path)
    return concatenate_blocks(list(iter_raw_blocks(p, cfg)), str(p))


def iter_raw_blocks(
    path: str | Path, cfg: SensorConfig | None = None, handle: IO[bytes] | None = None
) -> Iterator[Recording]:
    """Blocks of a raw CSV, calibrated like :func:`read_raw_csv`, in constant memory
    (``handle``: a binary stream to read instead of opening ``path``)."""
    p = Path(path)
    for cols in iter_csv_blocks(p, RAW_REQUIRED, RAW_OPTIONAL, RAW_HINT, handle=handle):
        yield _calibrated(cols, cfg, str(p))


def _calibrated(col: dict[str, np.ndarray], cfg: SensorConfig | None, source: str) -> Recording:
    """A recording from raw columns with ``cfg.calibration``; raw columns kept as extras."""
    cal = (cfg or SensorConfig()).calibration
    g1 = cal.gauge1_gain_nm_per_unit * (col["gauge1_raw"] - cal.gauge1_offset_units)
    g2 = cal.gauge2_gain_nm_per_unit * (col["gauge2_raw"] - cal.gauge2_offset_units)
    tm = cal.theta_m_zero_rad + col["encoder_counts"] * cal.rad_per_count
    known = RAW_REQUIRED + RAW_OPTIONAL
    extras = {name: col[name] for name in RAW_COLUMNS}
    extras.update({name: v for name, v in col.items() if name not in known})
    return Recording.from_arrays(
        col["t"], g1, g2, tm, col.get("theta_l"), extras=extras, source=source
    )


def raw_columns(
    recording: Recording, cfg: SensorConfig | None = None
) -> tuple[list[str], list[np.ndarray]]:
    """Names and columns of a recording as a raw CSV (see :func:`write_raw_csv`).

    The raw columns are the extras :data:`RAW_COLUMNS` when the recording has all three,
    else computed from Γ1, Γ2, θm with the inverse calibration.

    Raises
    ------
    LogFormatError
        An extra has the name of a core column
        (:func:`~beaksense.recording.check_extra_names`), or some but not all of the raw
        columns are extras (the computed raw columns would replace them).
    """
    check_extra_names(recording.extras, "write a raw CSV", recording.source)
    cfg = cfg if cfg is not None else recording.config
    cal = (cfg or SensorConfig()).calibration
    ex = recording.extras
    present = [k for k in RAW_COLUMNS if k in ex]
    if len(present) == len(RAW_COLUMNS):
        g1, g2, enc = (ex[k] for k in RAW_COLUMNS)
    elif present:
        missing = [k for k in RAW_COLUMNS if k not in ex]
        raise LogFormatError(
            f"cannot write a raw CSV: {recording.source} has the extra column(s) "
            f"{', '.join(present)} but not {', '.join(missing)}; the raw CSV would compute "
            "all three from gamma1, gamma2, theta_m and replace them: rename the extra(s) "
            "or give all three"
        )
    else:
        g1 = recording.gamma1 / cal.gauge1_gain_nm_per_unit + cal.gauge1_offset_units
        g2 = recording.gamma2 / cal.gauge2_gain_nm_per_unit + cal.gauge2_offset_units
        enc = (recording.theta_m - cal.theta_m_zero_rad) / cal.rad_per_count
    others = {k: v for k, v in ex.items() if k not in RAW_COLUMNS}
    names = ["t", "gauge1_raw", "gauge2_raw", "encoder_counts", "theta_l", *others]
    arrays = [recording.t, g1, g2, enc, recording.theta_l, *others.values()]
    return names, arrays


def write_raw_csv(
    recording: Recording,
    path: str | Path,
    cfg: SensorConfig | None = None,
    comments: list[str] | None = None,
) -> None:
    """Write a recording as a raw CSV (atomically: a temporary file renamed into place).

    The raw columns come from the recording's extras when present (lossless for a recording
    read from a raw CSV); otherwise they are computed with the inverse calibration (and the
    encoder counts are then not rounded). The sidecar ``NAME.csv.toml`` holds the version,
    ``comments`` and the configuration (``cfg``, else the recording's own, if any).
    """

    cfg = cfg if cfg is not None else recording.config
    names, arrays = raw_columns(recording, cfg)
    with atomic_open(path, "w") as handle:
        write_csv_header(handle, names)
        write_csv_rows(handle, arrays)
    write_csv_sidecar(Path(path), names, cfg, comments)
