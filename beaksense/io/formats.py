"""One entry point for every recording format, chosen by extension (and CSV header).

========== ======================================= =========================================
extension  format                                  module
========== ======================================= =========================================
``.csv``   log CSV (header has ``gamma1``)          :mod:`beaksense.io.logs`
``.csv``   raw gauge/encoder CSV (``gauge1_raw``)   :mod:`beaksense.io.rawcsv` (calibrated
                                                   with ``cfg.calibration``)
``.parquet`` Parquet, log columns                   :mod:`beaksense.io.parquet`
``.mcap``  MCAP, ROS 2 messages                    :mod:`beaksense.io.mcap_io`
========== ======================================= =========================================

Every file beaksense writes carries its sensor configuration and the software version
(:mod:`beaksense.io.provenance`: a sidecar ``NAME.csv.toml`` next to a CSV, the metadata of
Parquet and MCAP); :func:`read_provenance` returns it, :func:`read_recording` sets it as the
recording's ``config``, and a raw CSV read without ``cfg`` is calibrated with it.

``read_recording`` loads a whole file; ``iter_samples`` yields (t, Γ1, Γ2, θm, θl) tuples and
``iter_blocks`` yields blocks of samples as :class:`~beaksense.recording.Recording` objects,
both in constant memory. Every reader
raises :class:`~beaksense.errors.LogFormatError` naming the file and the line/row/message.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path

from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError
from beaksense.io.provenance import Provenance
from beaksense.recording import Recording

FORMATS: tuple[str, ...] = ("csv", "raw-csv", "parquet", "mcap")
_EXTENSIONS = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".mcap": "mcap"}


def detect_format(path: str | Path, for_writing: bool = False) -> str:
    """The format name of ``path``: ``csv``, ``raw-csv``, ``parquet`` or ``mcap``.

    A ``.csv`` file being read is ``raw-csv`` when its header has ``gauge1_raw`` and no
    ``gamma1``; a written ``.csv`` is the log CSV unless asked otherwise.
    """
    p = Path(path)
    fmt = _EXTENSIONS.get(p.suffix.lower())
    if fmt is None:
        raise LogFormatError(
            f"{p}: unknown recording extension {p.suffix!r} (known: .csv, .parquet, .mcap)"
        )
    if fmt == "csv" and not for_writing:
        from beaksense.io.rawcsv import first_header, is_raw_header

        if not p.exists():
            raise LogFormatError(f"{p}: no such recording")
        header = first_header(p)
        if header is not None and is_raw_header(header):
            return "raw-csv"
    return fmt


def _need(fmt: str) -> None:
    """Raise :class:`~beaksense.errors.MissingExtraError` (naming the pip extra) when the
    optional packages of ``fmt`` are not installed."""
    from beaksense.extras import require

    if fmt == "parquet":
        require("pyarrow.parquet", "Parquet")
    elif fmt == "mcap":
        require("mcap.reader", "MCAP")
        require("mcap_ros2.decoder", "MCAP")


def _text_error(path: str | Path, exc: Exception) -> LogFormatError:
    if isinstance(exc, UnicodeDecodeError):
        return LogFormatError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})")
    return LogFormatError(f"{path}: not a CSV file ({exc})")


def _guarded(path: str | Path, it: Iterator) -> Iterator:
    """Turn text-decoding and csv-module errors of a CSV iterator into LogFormatError."""
    try:
        yield from it
    except (UnicodeDecodeError, csv.Error) as exc:
        raise _text_error(path, exc) from None


def read_provenance(path: str | Path, fmt: str | None = None) -> Provenance | None:
    """The configuration, software version and units a recording carries; None if none.

    CSV: the sidecar ``NAME.csv.toml`` (an error if it no longer matches the CSV); Parquet:
    the schema and field metadata; MCAP: the metadata record, when the MCAP module offers
    ``read_mcap_provenance``.

    Raises
    ------
    LogFormatError
        The file or its sidecar is unreadable.
    beaksense.errors.ConfigError
        The recorded configuration has a bad key or value.
    """
    from beaksense.io import provenance

    fmt = fmt or detect_format(path)
    if fmt in ("csv", "raw-csv"):
        if not Path(path).exists():
            raise LogFormatError(f"{path}: no such recording")
        return provenance.read_sidecar(path)
    _need(fmt)
    if fmt == "parquet":
        from beaksense.io.parquet import read_parquet_provenance

        return read_parquet_provenance(path)
    if fmt == "mcap":
        from beaksense.io import mcap_io

        reader = getattr(mcap_io, "read_mcap_provenance", None)
        return reader(path) if reader is not None else None
    raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def recorded_config(path: str | Path, fmt: str | None = None) -> SensorConfig | None:
    """The sensor configuration a recording carries (:func:`read_provenance`), or None."""
    prov = read_provenance(path, fmt)
    return prov.config if prov is not None else None


def _calibration_config(path: str | Path, cfg: SensorConfig | None) -> SensorConfig | None:
    """``cfg``, or the raw CSV's own configuration when ``cfg`` is None."""
    return cfg if cfg is not None else recorded_config(path, "raw-csv")


def read_recording(
    path: str | Path, cfg: SensorConfig | None = None, fmt: str | None = None
) -> Recording:
    """Read any supported recording into a :class:`Recording` (SI units).

    The recording's ``config`` is the configuration the file carries (None if none).

    Parameters
    ----------
    path : path
    cfg : SensorConfig, optional
        Its ``[calibration]`` converts a raw CSV (default: the file's own configuration,
        else the prototype's).
    fmt : str, optional
        Force a format (one of ``FORMATS``) instead of detecting it.
    """
    try:
        fmt = fmt or detect_format(path)
        if fmt == "csv":
            from beaksense.io.logs import read_log_csv

            rec = read_log_csv(path)
            rec.config = recorded_config(path, fmt)
            return rec
        if fmt == "raw-csv":
            from beaksense.io.rawcsv import read_raw_csv

            own = recorded_config(path, fmt)
            rec = read_raw_csv(path, cfg if cfg is not None else own)
            rec.config = own
            return rec
    except (UnicodeDecodeError, csv.Error) as exc:
        raise _text_error(path, exc) from None
    _need(fmt)
    if fmt == "parquet":
        from beaksense.io.parquet import read_parquet

        return read_parquet(path)
    if fmt == "mcap":
        from beaksense.io.mcap_io import read_mcap

        return read_mcap(path)
    raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def iter_samples(
    path: str | Path, cfg: SensorConfig | None = None, fmt: str | None = None
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield (t [s], Γ1 [N·m], Γ2 [N·m], θm [rad], θl [rad]) per sample, constant memory."""
    try:
        fmt = fmt or detect_format(path)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise _text_error(path, exc) from None
    if fmt == "csv":
        from beaksense.io.logs import iter_log_samples

        p = Path(path)
        if not p.exists():
            raise LogFormatError(f"{p}: no such log file")
        return _guarded(p, iter_log_samples(p))
    if fmt == "raw-csv":
        from beaksense.io.rawcsv import iter_raw_samples

        return _guarded(path, iter_raw_samples(path, _calibration_config(path, cfg)))
    _need(fmt)
    if fmt == "parquet":
        from beaksense.io.parquet import iter_parquet_samples

        return iter_parquet_samples(path)
    if fmt == "mcap":
        from beaksense.io.mcap_io import iter_mcap_samples

        return iter_mcap_samples(path)
    raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def iter_blocks(
    path: str | Path, cfg: SensorConfig | None = None, fmt: str | None = None
) -> Iterator[Recording]:
    """Yield the recording in blocks (:class:`Recording` objects), constant memory.

    CSV in chunks parsed with pyarrow (row by row where the text needs it, with the same
    checks and messages), Parquet by row batch, MCAP in groups of sample messages.
    """
    try:
        fmt = fmt or detect_format(path)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise _text_error(path, exc) from None
    if fmt == "csv":
        from beaksense.io.logs import iter_log_blocks

        return _guarded(path, iter_log_blocks(path))
    if fmt == "raw-csv":
        from beaksense.io.rawcsv import iter_raw_blocks

        return _guarded(path, iter_raw_blocks(path, _calibration_config(path, cfg)))
    _need(fmt)
    if fmt == "parquet":
        from beaksense.io.parquet import iter_parquet_blocks

        return iter_parquet_blocks(path)
    if fmt == "mcap":
        from beaksense.io.mcap_io import iter_mcap_blocks

        return iter_mcap_blocks(path)
    raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def write_recording(
    recording: Recording,
    path: str | Path,
    cfg: SensorConfig | None = None,
    fmt: str | None = None,
    comments: list[str] | None = None,
) -> None:
    """Write a recording; the format follows the extension (``fmt="raw-csv"`` for raw CSV).

    The file carries ``cfg`` (else the recording's own configuration) and the software
    version: a sidecar ``NAME.csv.toml`` next to a CSV, the metadata of Parquet.
    """
    fmt = fmt or detect_format(path, for_writing=True)
    _need(fmt)
    if fmt == "csv":
        from beaksense.io.logs import write_log_csv

        write_log_csv(recording, path, comments, cfg)
    elif fmt == "raw-csv":
        from beaksense.io.rawcsv import write_raw_csv

        write_raw_csv(recording, path, cfg, comments)
    elif fmt == "parquet":
        from beaksense.io.parquet import write_parquet

        write_parquet(recording, path, cfg)
    elif fmt == "mcap":
        from dataclasses import replace

        from beaksense.io.mcap_io import write_mcap

        if cfg is not None:  # the MCAP writer records the recording's configuration
            recording = replace(recording, config=cfg)
        write_mcap(recording, path)
    else:
        raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")
