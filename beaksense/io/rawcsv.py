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

import numpy as np

from beaksense.config import CalibrationConfig, SensorConfig
from beaksense.errors import LogFormatError
from beaksense.io.logs import (
    CsvSampleReader,
    concatenate_blocks,
    iter_csv_blocks,
    write_csv_sidecar,
)
from beaksense.recording import Recording

RAW_REQUIRED: tuple[str, ...] = ("t", "gauge1_raw", "gauge2_raw", "encoder_counts")
RAW_OPTIONAL: tuple[str, ...] = ("theta_l",)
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
        for row in csv.reader(handle):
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
    path: str | Path, cfg: SensorConfig | None = None
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield calibrated (t, Γ1, Γ2, θm, θl) per row of a raw CSV, in constant memory."""
    p = Path(path)
    cal = (cfg or SensorConfig()).calibration
    with _open(p) as handle:
        reader = _raw_reader(handle, str(p))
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


def iter_raw_blocks(path: str | Path, cfg: SensorConfig | None = None) -> Iterator[Recording]:
    """Blocks of a raw CSV, calibrated like :func:`read_raw_csv`, in constant memory."""
    p = Path(path)
    for cols in iter_csv_blocks(p, RAW_REQUIRED, RAW_OPTIONAL, RAW_HINT):
        yield _calibrated(cols, cfg, str(p))


def _calibrated(col: dict[str, np.ndarray], cfg: SensorConfig | None, source: str) -> Recording:
    """A recording from raw columns with ``cfg.calibration``; raw columns kept as extras."""
    cal = (cfg or SensorConfig()).calibration
    g1 = cal.gauge1_gain_nm_per_unit * (col["gauge1_raw"] - cal.gauge1_offset_units)
    g2 = cal.gauge2_gain_nm_per_unit * (col["gauge2_raw"] - cal.gauge2_offset_units)
    tm = cal.theta_m_zero_rad + col["encoder_counts"] * cal.rad_per_count
    known = RAW_REQUIRED + RAW_OPTIONAL
    extras = {name: col[name] for name in ("gauge1_raw", "gauge2_raw", "encoder_counts")}
    extras.update({name: v for name, v in col.items() if name not in known})
    return Recording.from_arrays(
        col["t"], g1, g2, tm, col.get("theta_l"), extras=extras, source=source
    )


def write_raw_csv(
    recording: Recording,
    path: str | Path,
    cfg: SensorConfig | None = None,
    comments: list[str] | None = None,
) -> None:
    """Write a recording as a raw CSV.

    The raw columns come from the recording's extras when present (lossless for a recording
    read from a raw CSV); otherwise they are computed with the inverse calibration (and the
    encoder counts are then not rounded). The sidecar ``NAME.csv.toml`` holds the version,
    ``comments`` and the configuration (``cfg``, else the recording's own, if any).
    """
    cfg = cfg if cfg is not None else recording.config
    cal = (cfg or SensorConfig()).calibration
    n = len(recording)
    ex = recording.extras
    if all(k in ex for k in ("gauge1_raw", "gauge2_raw", "encoder_counts")):
        g1, g2, enc = ex["gauge1_raw"], ex["gauge2_raw"], ex["encoder_counts"]
    else:
        g1 = recording.gamma1 / cal.gauge1_gain_nm_per_unit + cal.gauge1_offset_units
        g2 = recording.gamma2 / cal.gauge2_gain_nm_per_unit + cal.gauge2_offset_units
        enc = (recording.theta_m - cal.theta_m_zero_rad) / cal.rad_per_count
    others = {
        k: v for k, v in ex.items() if k not in ("gauge1_raw", "gauge2_raw", "encoder_counts")
    }
    names = ["t", "gauge1_raw", "gauge2_raw", "encoder_counts", "theta_l", *others]
    arrays = [recording.t, g1, g2, enc, recording.theta_l, *others.values()]
    with Path(path).open("w", newline="", encoding="utf-8") as handle:
        handle.write(",".join(names) + "\n")
        for i in range(n):
            handle.write(",".join(repr(float(a[i])) for a in arrays) + "\n")
    write_csv_sidecar(Path(path), names, cfg, comments)
