"""One entry point for every recording format, chosen by extension (and CSV header).

========== ======================================= =========================================
extension  format                                  module
========== ======================================= =========================================
``.csv``   log CSV (header has ``gamma1``)          :mod:`beaksense.io.logs`
``.csv``   raw gauge/encoder CSV (``gauge1_raw``)   :mod:`beaksense.io.rawcsv` (calibrated
                                                   with ``cfg.calibration``)
``.parquet`` Parquet, log columns                   :mod:`beaksense.io.parquet`
``.mcap``  MCAP, ROS 2 messages                    :mod:`beaksense.io.mcap_io`
directory  rosbag2 (sqlite3 or MCAP storage), read   :mod:`beaksense.io.rosbag`
========== ======================================= =========================================

Every file beaksense writes carries its sensor configuration and the software version
(:mod:`beaksense.io.provenance`: a sidecar ``NAME.csv.toml`` next to a CSV, the metadata of
Parquet and MCAP); :func:`read_provenance` returns it, :func:`read_recording` sets it as the
recording's ``config``, and a raw CSV read without ``cfg`` is calibrated with it.

``read_recording`` loads a whole file; ``iter_samples`` yields (t, Γ1, Γ2, θm, θl) tuples and
``iter_blocks`` yields blocks of samples as :class:`~beaksense.recording.Recording` objects,
both in constant memory. Every reader
raises :class:`~beaksense.errors.LogFormatError` naming the file and the line/row/message.

MCAP files and rosbag2 directories hold ROS 2 topics: ``topic`` (``--topic`` on the command
line) names the samples topic or its namespace (``/robot1`` for
``/robot1/beaksense/samples``); by default ``/beaksense/samples``, else the only topic
ending in it (:mod:`beaksense.io.topics`). The other formats have no topics, and refuse one.

``-`` (standard input), a pipe or a FIFO is read once, front to back, as a CSV (log or
raw, by its header); Parquet and MCAP need a regular file.

Writing goes through :mod:`beaksense.io.output`: ``write_recording`` and
``convert_recording`` (block by block, constant memory) write a temporary file beside the
output and rename it when complete.
"""

from __future__ import annotations

import csv
import os
import re
import stat
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError, UsageError
from beaksense.extras import require
from beaksense.io.logs import (
    MAX_ROW_CHARS,
    concatenate_blocks,
    iter_log_blocks,
    iter_log_samples,
    prefixed,
    read_log_csv,
    write_csv_header,
    write_csv_rows,
    write_csv_sidecar,
)
from beaksense.io.output import atomic_path, output_format
from beaksense.io.provenance import Provenance, read_sidecar
from beaksense.io.rawcsv import (
    first_header,
    is_raw_header,
    iter_raw_blocks,
    iter_raw_samples,
    raw_columns,
    read_raw_csv,
)
from beaksense.recording import Recording, check_extra_names

# start-up: the Parquet, MCAP and rosbag2 modules are imported by the functions that read
# or write them, so that a CSV run loads none of them

FORMATS: tuple[str, ...] = ("csv", "raw-csv", "parquet", "mcap", "rosbag2")
_EXTENSIONS = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".mcap": "mcap"}


def detect_format(path: str | Path, for_writing: bool = False) -> str:
    """The format name of ``path``: ``csv``, ``raw-csv``, ``parquet`` or ``mcap``.

    A ``.csv`` file being read is ``raw-csv`` when its header has ``gauge1_raw`` and no
    ``gamma1``; a written ``.csv`` is the log CSV unless asked otherwise.
    """
    p = Path(path)
    if not for_writing and p.is_dir():
        from beaksense.io.rosbag import is_rosbag2

        if is_rosbag2(p):
            return "rosbag2"
        raise LogFormatError(f"{p}: is a directory but not a rosbag2 one (no metadata.yaml)")
    fmt = _EXTENSIONS.get(p.suffix.lower())
    if fmt is None:
        raise LogFormatError(
            f"{p}: unknown recording extension {p.suffix!r} (known: .csv, .parquet, .pq, "
            ".mcap, or a rosbag2 directory)"
        )
    if fmt == "csv" and not for_writing:
        if not p.exists():
            raise LogFormatError(f"{p}: no such recording")
        header = first_header(p)
        if header is not None and is_raw_header(header):
            return "raw-csv"
    return fmt


def _need(fmt: str) -> None:
    """Raise :class:`~beaksense.errors.MissingExtraError` (naming the pip extra) when the
    optional packages of ``fmt`` are not installed."""

    if fmt == "parquet":
        require("pyarrow.parquet", "Parquet")
    elif fmt == "mcap":
        require("mcap.reader", "MCAP")
        require("mcap_ros2.decoder", "MCAP")
    elif fmt == "rosbag2":
        require("rosbags.rosbag2", "a rosbag2 directory")


def is_stream(path: str | Path) -> bool:
    """True for ``-`` (standard input) and for paths that are not regular files (a FIFO,
    a character device): those are read once, as a stream."""
    if str(path) == "-":
        return True
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


def open_stream(path: str | Path) -> tuple[str, IO[bytes]]:
    """Open a stream (:func:`is_stream`): its format (``csv`` or ``raw-csv``, from the
    header) and a binary stream that starts at its first byte again.

    Raises
    ------
    LogFormatError
        A ``.parquet`` or ``.mcap`` name (checked before opening: a FIFO without a writer
        would block), Parquet or MCAP bytes (they need a regular file), or a header that
        is not text.
    """

    name = "<stdin>" if str(path) == "-" else str(path)
    kind = {"parquet": "Parquet", "mcap": "MCAP"}.get(
        _EXTENSIONS.get(Path(path).suffix.lower(), "")
    )
    if str(path) != "-" and kind is not None:  # checked before open(): a FIFO would block
        raise LogFormatError(
            f"{name}: {kind} needs a seekable regular file, and this is a pipe or device "
            "(only a CSV can be read as a stream); copy it to a file first"
        )
    raw = sys.stdin.buffer if str(path) == "-" else open(path, "rb")  # noqa: SIM115
    head = bytearray()
    header: list[str] | None = None
    while len(head) < 16 * MAX_ROW_CHARS:
        line = raw.readline(MAX_ROW_CHARS + 1)
        head += line
        if head.startswith((b"PAR1", b"\x89MCAP")):
            kind = "Parquet" if head.startswith(b"PAR1") else "MCAP"
            raise LogFormatError(
                f"{name}: {kind} cannot be read from a pipe or standard input (it needs a "
                "regular file); convert it or give the file"
            )
        if not line:
            break
        # lines end with \n, \r\n or a lone \r (an old Mac file: one readline holds many)
        for part in re.split(rb"\r\n|\r|\n", line):
            try:
                text = part.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise _text_error(name, exc) from None
            row = next(csv.reader([text]), [])
            if row and not row[0].lstrip().startswith("#"):
                header = [h.strip() for h in row]
                break
        if header is not None:
            break
    fmt = "raw-csv" if header is not None and is_raw_header(header) else "csv"
    return fmt, prefixed(bytes(head), raw)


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

    if is_stream(path):  # standard input or a FIFO: read once, as samples; no sidecar
        return None
    fmt = fmt or detect_format(path)
    if fmt in ("csv", "raw-csv"):
        if not Path(path).exists():
            raise LogFormatError(f"{path}: no such recording")
        return read_sidecar(path)
    _need(fmt)
    if fmt == "parquet":
        from beaksense.io.parquet import read_parquet_provenance

        return read_parquet_provenance(path)
    if fmt == "mcap":
        from beaksense.io import mcap_io

        reader = getattr(mcap_io, "read_mcap_provenance", None)
        return reader(path) if reader is not None else None
    if fmt == "rosbag2":
        return None  # a bag records no beaksense configuration
    raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def recorded_config(path: str | Path, fmt: str | None = None) -> SensorConfig | None:
    """The sensor configuration a recording carries (:func:`read_provenance`), or None."""
    prov = read_provenance(path, fmt)
    return prov.config if prov is not None else None


def _calibration_config(path: str | Path, cfg: SensorConfig | None) -> SensorConfig | None:
    """``cfg``, or the raw CSV's own configuration when ``cfg`` is None."""
    return cfg if cfg is not None else recorded_config(path, "raw-csv")


def read_recording(
    path: str | Path,
    cfg: SensorConfig | None = None,
    fmt: str | None = None,
    topic: str | None = None,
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
    topic : str, optional
        MCAP and rosbag2: the samples topic or its namespace (default
        ``/beaksense/samples``, else the only topic ending in it); refused for the others.
    """
    if is_stream(path):
        _check_topic(path, "csv", topic)
        return concatenate_blocks(list(iter_blocks(path, cfg, fmt)), _name(path))
    try:
        fmt = fmt or detect_format(path)
        _check_topic(path, fmt, topic)
        if fmt == "csv":
            rec = read_log_csv(path)
            rec.config = recorded_config(path, fmt)
            return rec
        if fmt == "raw-csv":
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

        return read_mcap(path, topic=topic)
    if fmt == "rosbag2":
        from beaksense.io.rosbag import read_rosbag

        return read_rosbag(path, topic)
    raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def iter_samples(
    path: str | Path,
    cfg: SensorConfig | None = None,
    fmt: str | None = None,
    topic: str | None = None,
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield (t [s], Γ1 [N·m], Γ2 [N·m], θm [rad], θl [rad]) per sample, constant memory
    (``topic``: as for :func:`read_recording`)."""
    if is_stream(path):
        _check_topic(path, "csv", topic)

        sfmt, handle = open_stream(path)
        if sfmt == "raw-csv":
            return _guarded(_name(path), iter_raw_samples(path, cfg, handle))
        return _guarded(_name(path), iter_log_samples(path, handle))
    try:
        fmt = fmt or detect_format(path)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise _text_error(path, exc) from None
    _check_topic(path, fmt, topic)
    if fmt == "csv":
        p = Path(path)
        if not p.exists():
            raise LogFormatError(f"{p}: no such log file")
        return _guarded(p, iter_log_samples(p))
    if fmt == "raw-csv":
        return _guarded(path, iter_raw_samples(path, _calibration_config(path, cfg)))
    _need(fmt)
    if fmt == "parquet":
        from beaksense.io.parquet import iter_parquet_samples

        return iter_parquet_samples(path)
    if fmt == "mcap":
        from beaksense.io.mcap_io import iter_mcap_samples

        return iter_mcap_samples(path, topic=topic)
    if fmt == "rosbag2":
        from beaksense.io.rosbag import iter_rosbag_samples

        return iter_rosbag_samples(path, topic)
    raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def iter_blocks(
    path: str | Path,
    cfg: SensorConfig | None = None,
    fmt: str | None = None,
    topic: str | None = None,
) -> Iterator[Recording]:
    """Yield the recording in blocks (:class:`Recording` objects), constant memory.

    CSV in chunks parsed in C (``pyarrow.csv`` when installed, else ``numpy.loadtxt``;
    row by row where the text needs it, with the same checks and messages), Parquet by
    row batch, MCAP in groups of sample messages (``topic``: as for
    :func:`read_recording`).
    """
    if is_stream(path):
        _check_topic(path, "csv", topic)

        sfmt, handle = open_stream(path)
        if sfmt == "raw-csv":
            return _guarded(_name(path), iter_raw_blocks(path, cfg, handle))
        return _guarded(_name(path), iter_log_blocks(path, handle))
    try:
        fmt = fmt or detect_format(path)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise _text_error(path, exc) from None
    _check_topic(path, fmt, topic)
    if fmt == "csv":
        return _guarded(path, iter_log_blocks(path))
    if fmt == "raw-csv":
        return _guarded(path, iter_raw_blocks(path, _calibration_config(path, cfg)))
    _need(fmt)
    if fmt == "parquet":
        from beaksense.io.parquet import iter_parquet_blocks

        return iter_parquet_blocks(path)
    if fmt == "mcap":
        from beaksense.io.mcap_io import iter_mcap_blocks

        return iter_mcap_blocks(path, topic=topic)
    if fmt == "rosbag2":
        from beaksense.io.rosbag import iter_rosbag_blocks

        return iter_rosbag_blocks(path, topic=topic)
    raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")


#: The formats whose recordings hold ROS 2 topics (``topic`` chooses the samples topic).
TOPIC_FORMATS: tuple[str, ...] = ("mcap", "rosbag2")


def _check_topic(path: str | Path, fmt: str, topic: str | None) -> None:
    """A ``topic`` given for a format without topics is a :class:`UsageError`."""
    if topic is not None and fmt not in TOPIC_FORMATS:
        raise UsageError(
            f"--topic {topic}: {_name(path)} is {fmt}, which has no topics (only MCAP files "
            "and rosbag2 directories do)"
        )


def _name(path: str | Path) -> str:
    return "<stdin>" if str(path) == "-" else str(path)


def write_recording(
    recording: Recording,
    path: str | Path,
    cfg: SensorConfig | None = None,
    fmt: str | None = None,
    comments: list[str] | None = None,
) -> None:
    """Write a recording; the format follows the extension (``fmt="raw-csv"`` for raw CSV).

    The file carries ``cfg`` (else the recording's own configuration) and the software
    version: a sidecar ``NAME.csv.toml`` next to a CSV, the metadata of Parquet and MCAP.
    It is written to a temporary file beside ``path`` and renamed when complete
    (:mod:`beaksense.io.output`): on an error ``path`` keeps what it had.

    Raises
    ------
    OutputError
        An extension that is not a recording format.
    """
    write_blocks([recording], path, cfg, fmt, comments)


def write_blocks(
    blocks: Iterable[Recording],
    path: str | Path,
    cfg: SensorConfig | None = None,
    fmt: str | None = None,
    comments: list[str] | None = None,
    stamp_start_ns: int = 0,
) -> int:
    """Write consecutive blocks of one recording to ``path``, in constant memory.

    The format follows the extension (``fmt="raw-csv"`` for a raw CSV); written to a
    temporary file and renamed when every block is in. Returns the number of samples.
    ``stamp_start_ns`` [ns]: an MCAP's stamps and log/publish times are this UNIX time
    plus the sample time (:class:`~beaksense.io.mcap_io.McapRecordingWriter`); other
    formats refuse a non-zero one.
    """

    fmt = fmt or output_format(path, "recording")
    if fmt not in FORMATS:
        raise LogFormatError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")
    if stamp_start_ns and fmt != "mcap":
        raise UsageError(f"{path}: a stamp start applies to an MCAP output, not to {fmt}")
    _need(fmt)
    first: list[Recording] = []

    def remember(items: Iterable[Recording]) -> Iterator[Recording]:
        for block in items:
            if not first:
                first.append(block)
            yield block

    with atomic_path(path) as tmp:
        n, names = _write_blocks(remember(blocks), tmp, cfg, fmt, comments or (), stamp_start_ns)
    if fmt in ("csv", "raw-csv"):  # the sidecar: version, units, comments, configuration
        own = first[0].config if first else None
        write_csv_sidecar(Path(path), names, cfg if cfg is not None else own, comments)
    return n


def _write_blocks(
    blocks: Iterator[Recording],
    tmp: Path,
    cfg: SensorConfig | None,
    fmt: str,
    comments: list[str] | tuple[str, ...] = (),
    stamp_start_ns: int = 0,
) -> tuple[int, list[str]]:
    """Write the blocks to ``tmp``; (samples, column names). ``comments`` go into a binary
    format's metadata (a CSV's go to its sidecar, written by the caller);
    ``stamp_start_ns``: an MCAP's stamp offset [ns]."""
    n = 0
    names: list[str] = []
    if fmt in ("csv", "raw-csv"):
        with tmp.open("w", encoding="utf-8", newline="") as handle:
            for i, block in enumerate(blocks):
                if fmt == "csv":
                    check_extra_names(block.extras, "write a CSV", block.source)
                    cols = block.columns()
                    names, arrays = list(cols), list(cols.values())
                else:
                    names, arrays = raw_columns(block, cfg)
                if i == 0:
                    write_csv_header(handle, names)
                write_csv_rows(handle, arrays)
                n += len(block)
            if not names:  # no block: the log CSV's header alone
                names = list(Recording.from_arrays([], [], [], [], None).columns())
                write_csv_header(handle, names)
        return n, names
    if fmt == "parquet":
        from beaksense.io.parquet import ParquetBlockWriter

        with ParquetBlockWriter(tmp, cfg, comments) as parquet_writer:
            for block in blocks:
                parquet_writer.write(block)
                n += len(block)
        return n, names
    from beaksense.io.mcap_io import McapRecordingWriter

    writer = None
    try:
        for block in blocks:
            if writer is None:
                own = cfg if cfg is not None else block.config
                writer = McapRecordingWriter(
                    tmp,
                    list(block.extras),
                    block.source,
                    own,
                    comments=comments,
                    stamp_start_ns=stamp_start_ns,
                )
            extras = [block.extras[k].tolist() for k in writer.extras]
            required = (block.t, block.gamma1, block.gamma2, block.theta_m, block.theta_l)
            rows = zip(*(c.tolist() for c in required), strict=True)
            for i, (t, g1, g2, th_m, th_l) in enumerate(rows):
                writer.write_sample(t, g1, g2, th_m, th_l, extras=[a[i] for a in extras])
            n += len(block)
        if writer is None:
            writer = McapRecordingWriter(
                tmp, (), "", cfg, comments=comments, stamp_start_ns=stamp_start_ns
            )
    finally:
        if writer is not None:
            writer.close()
    return n, names


def convert_recording(
    src: str | Path,
    dst: str | Path,
    cfg: SensorConfig | None = None,
    fmt: str | None = None,
    topic: str | None = None,
    stamp_start_ns: int = 0,
) -> tuple[int, int]:
    """Convert ``src`` to ``dst`` block by block (constant memory); the format of ``dst``
    from its extension (``fmt="raw-csv"`` for a raw CSV). ``dst`` records ``cfg``, else the
    configuration ``src`` carries (if any), and ``src``'s comments. ``topic``: the samples
    topic of an MCAP or rosbag2 ``src`` (:func:`read_recording`); ``stamp_start_ns``: an
    MCAP ``dst``'s stamp offset [ns] (:func:`write_blocks`).

    Returns
    -------
    (samples, extra columns)
    """
    extras: list[int] = []
    prov = read_provenance(src)
    comments = list(prov.comments) if prov is not None else []  # they travel too
    source = iter_blocks(src, cfg, topic=topic)  # every format's blocks carry the extras

    def blocks() -> Iterator[Recording]:
        for block in source:
            if not extras:
                extras.append(len(block.extras))
            yield block

    record = cfg if cfg is not None else (prov.config if prov is not None else None)
    n = write_blocks(blocks(), dst, record, fmt, comments, stamp_start_ns)
    return n, extras[0] if extras else 0
