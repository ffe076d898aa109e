"""The log CSV (docs/log-format.md): read with line-and-column errors, write, iterate.

Format (see ``docs/log-format.md``): one header row, then one row per sample; the writer
puts the sensor configuration, the software version and its comments in a sidecar
``NAME.csv.toml`` (:mod:`beaksense.io.provenance`), so that ``pandas.read_csv`` reads the
CSV without options. Readers still skip ``#`` comment lines (older logs have them).
Required columns ``t, gamma1, gamma2, theta_m``; optional ``theta_l``
(default 0); any other column is carried as an extra and ignored by the estimator. Time
must be finite and strictly increasing; signal cells may be ``nan`` (a missing reading,
flagged by the pipeline) but must parse as numbers.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
from collections.abc import Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from beaksense.errors import LogFormatError
from beaksense.recording import COLUMN_UNITS, OPTIONAL_COLUMNS, REQUIRED_COLUMNS, Recording

if TYPE_CHECKING:
    from beaksense.config import SensorConfig

HEADER_HINT = "t,gamma1,gamma2,theta_m[,theta_l]"


class CsvSampleReader:
    """Row parser with file:line:column errors for the log CSV and the raw CSV.

    Skips ``#`` comments, checks the header for ``required`` columns and duplicates, then
    yields every row as floats in header order, checking field counts, numbers and strictly
    increasing finite time ``t``.
    """

    def __init__(
        self,
        handle: io.TextIOBase,
        source: str,
        required: tuple[str, ...] = REQUIRED_COLUMNS,
        optional: tuple[str, ...] = OPTIONAL_COLUMNS,
        hint: str = HEADER_HINT,
    ) -> None:
        self.source = source
        self.rows = csv.reader(handle)
        self.line = 0
        header = None
        for row in self.rows:
            self.line = self.rows.line_num
            if not row or (row[0].lstrip().startswith("#")):
                continue
            header = [h.strip() for h in row]
            break
        if header is None:
            raise LogFormatError(f"{source}: file is empty (expected a header row {hint})")
        missing = [c for c in required if c not in header]
        if missing:
            raise LogFormatError(
                f"{source}:{self.line}: header lacks column(s) {', '.join(missing)} "
                f"(expected {hint}; got {','.join(header)})"
            )
        dup = sorted({h for h in header if header.count(h) > 1})
        if dup:
            raise LogFormatError(f"{source}:{self.line}: duplicated column(s) {', '.join(dup)}")
        self.header = header
        self.index = {name: i for i, name in enumerate(header)}
        self.extras = [h for h in header if h not in required + optional]
        self.last_t = -math.inf
        self.count = 0

    def __iter__(self) -> Iterator[list[float]]:
        """Yield each sample as floats in header order."""
        return self.parse(self.rows)

    def parse(self, rows: Iterator[list[str]], line_offset: int = 0) -> Iterator[list[float]]:
        """Check and convert body rows (a ``csv.reader``) that start after ``line_offset``
        lines of the file; continues the time check from ``last_t``."""
        width = len(self.header)
        src = self.source
        t_col = self.index["t"]
        for row in rows:
            line = rows.line_num + line_offset
            if not row or row[0].lstrip().startswith("#"):
                continue
            if len(row) != width:
                raise LogFormatError(f"{src}:{line}: {len(row)} fields, the header has {width}")
            values = []
            for name, cell in zip(self.header, row, strict=True):
                try:
                    values.append(float(cell))
                except ValueError:
                    raise LogFormatError(
                        f"{src}:{line}: column {name!r}: {cell.strip()!r} is not a number"
                    ) from None
            t = values[t_col]
            if not math.isfinite(t):
                raise LogFormatError(f"{src}:{line}: column 't': time {t} is not finite")
            if t <= self.last_t:
                raise LogFormatError(
                    f"{src}:{line}: column 't': time {t!r} s is not greater than the previous "
                    f"{self.last_t!r} s (time must increase strictly)"
                )
            self.last_t = t
            self.count += 1
            yield values


#: Bytes of a CSV body that ``numpy.loadtxt`` and ``float`` read the same way: digits,
#: signs, exponents, the letters of nan/inf/infinity, commas and line ends. A chunk made of
#: anything else (spaces, quotes, comments, other characters) is read by the Python parser.
_PLAIN_BYTES = b"0123456789.eE+-,\n\rnaNAiIfFtTyY"
CHUNK_BYTES = 1 << 20
BLOCK_ROWS = 65_536


def iter_csv_blocks(
    path: str | Path,
    required: tuple[str, ...] = REQUIRED_COLUMNS,
    optional: tuple[str, ...] = OPTIONAL_COLUMNS,
    hint: str = HEADER_HINT,
) -> Iterator[dict[str, NDArray[np.float64]]]:
    """Blocks of columns (float64, header order) of a CSV recording, in constant memory.

    Same checks, values and error messages as :class:`CsvSampleReader` row by row:
    chunks of plain numeric text (about 1 MiB) are parsed in C by ``numpy.loadtxt``; from
    the first chunk that is not plain, fails to parse or breaks the time check, the rest of
    the file goes through the row parser, which names the offending line.

    Raises
    ------
    LogFormatError
        As :func:`read_log_csv`, when the bad row is reached.
    """
    p = Path(path)
    try:
        handle = p.open("rb")
    except FileNotFoundError as exc:
        raise LogFormatError(f"{p}: no such log file") from exc
    with handle:
        head = bytearray()
        while True:  # comment and blank lines, then the header
            line = handle.readline()
            head += line
            text = line.decode("utf-8")
            row = next(csv.reader([text]), [])
            if not line or (row and not row[0].lstrip().startswith("#")):
                break
        if b'"' in head:  # quoted header: leave everything to the row parser
            handle.seek(0)
            yield from _python_blocks(handle, None, 0, str(p), required, optional, hint)
            return
        reader = CsvSampleReader(
            io.StringIO(head.decode("utf-8")), str(p), required, optional, hint
        )
        lines_done = reader.line
        offset = len(head)
        tail = b""
        while True:
            data = handle.read(CHUNK_BYTES)
            chunk = tail + data
            cut = chunk.rfind(b"\n") + 1 if data else len(chunk)
            chunk, tail = chunk[:cut], chunk[cut:]
            if not chunk:
                if not data:
                    break
                continue
            cols = _plain_chunk(chunk, reader)
            if cols is None:
                handle.seek(offset)
                yield from _python_blocks(
                    handle, reader, lines_done, str(p), required, optional, hint
                )
                return
            offset += len(chunk)
            lines_done += chunk.count(b"\n")
            yield cols
        if reader.count == 0:
            raise LogFormatError(f"{p}: header only, no samples")


def _plain_chunk(chunk: bytes, reader: CsvSampleReader) -> dict[str, NDArray[np.float64]] | None:
    """The columns of a chunk of plain rows, or ``None`` to hand the chunk to the row parser.

    ``numpy.loadtxt`` converts each cell with CPython's own string-to-double routine, so a
    plain chunk gives exactly the values of ``float(cell)``.
    """
    if (
        chunk.translate(None, _PLAIN_BYTES)
        or chunk.startswith((b"\n", b"\r"))
        or b"\n\n" in chunk
        or (b"\r" in chunk and (b"\n\r" in chunk or chunk.count(b"\r") != chunk.count(b"\r\n")))
    ):
        return None
    width = len(reader.header)
    try:
        data = np.loadtxt(io.BytesIO(chunk), delimiter=",", dtype=float, comments=None, ndmin=2)
    except ValueError:
        return None
    if data.shape[1] != width:
        return None
    columns = np.ascontiguousarray(data.T)
    t = columns[reader.index["t"]]
    if not (
        t.size
        and np.isfinite(t).all()
        and t[0] > reader.last_t
        and (t.size == 1 or bool((t[1:] > t[:-1]).all()))
    ):
        return None
    reader.last_t = float(t[-1])
    reader.count += t.size
    return dict(zip(reader.header, columns, strict=True))


def _python_blocks(
    handle: IO[bytes],
    reader: CsvSampleReader | None,
    lines_done: int,
    source: str,
    required: tuple[str, ...],
    optional: tuple[str, ...],
    hint: str,
) -> Iterator[dict[str, NDArray[np.float64]]]:
    """Blocks from the row parser, from the handle's position (``lines_done`` lines in)."""
    text = io.TextIOWrapper(handle, encoding="utf-8", newline="")
    if reader is None:
        reader = CsvSampleReader(text, source, required, optional, hint)
        rows = iter(reader)
    else:
        rows = reader.parse(csv.reader(text), lines_done)
    try:
        while True:
            block = list(itertools.islice(rows, BLOCK_ROWS))
            if not block:
                break
            data = np.array(block, dtype=float)
            yield {name: data[:, i] for i, name in enumerate(reader.header)}
        if reader.count == 0:
            raise LogFormatError(f"{source}: header only, no samples")
    finally:
        text.detach()


def iter_log_blocks(path: str | Path) -> Iterator[Recording]:
    """Blocks of a log CSV as :class:`Recording` objects (``iter_csv_blocks``)."""
    p = Path(path)
    known = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
    for cols in iter_csv_blocks(p):
        yield Recording.from_arrays(
            cols["t"],
            cols["gamma1"],
            cols["gamma2"],
            cols["theta_m"],
            cols.get("theta_l"),
            extras={k: v for k, v in cols.items() if k not in known},
            source=str(p),
        )


def iter_log_samples(
    path: str | Path,
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield (t, gamma1, gamma2, theta_m, theta_l) per sample, in constant memory.

    Raises
    ------
    LogFormatError
        As :func:`read_log_csv`, when the bad row is reached.
    """
    p = Path(path)
    with p.open(newline="", encoding="utf-8") as handle:
        reader = CsvSampleReader(handle, str(p))
        it, i1, i2, im = (reader.index[c] for c in REQUIRED_COLUMNS)
        il = reader.index.get("theta_l")
        for v in reader:
            yield v[it], v[i1], v[i2], v[im], (v[il] if il is not None else 0.0)
        if reader.count == 0:
            raise LogFormatError(f"{p}: header only, no samples")


def read_log_csv(path: str | Path) -> Recording:
    """Read a whole log CSV (docs/log-format.md) into a :class:`Recording`.

    Raises
    ------
    LogFormatError
        Empty file, header only, missing column, wrong field count, non-numeric cell
        (naming line and column) or non-increasing time (naming the line).
    """
    return concatenate_blocks(list(iter_log_blocks(path)), str(Path(path)))


def concatenate_blocks(blocks: list[Recording], source: str) -> Recording:
    """One recording from consecutive blocks (the extras of the first block)."""
    first = blocks[0]
    cols = {
        c: np.concatenate([getattr(b, c) for b in blocks])
        for c in ("t", "gamma1", "gamma2", "theta_m", "theta_l")
    }
    extras = {k: np.concatenate([b.extras[k] for b in blocks]) for k in first.extras}
    return Recording.from_arrays(**cols, extras=extras, source=source)


def write_log_csv(
    recording: Recording,
    path: str | Path,
    comments: list[str] | None = None,
    cfg: SensorConfig | None = None,
) -> None:
    """Write a recording as a log CSV (``repr`` precision: lossless round trip).

    The CSV holds the header and the rows only; the sidecar ``NAME.csv.toml`` holds the
    software version, the units, ``comments`` and the configuration (``cfg``, else the
    recording's own, if any).
    """
    p = Path(path)
    cols = recording.columns()
    names = list(cols)
    with p.open("w", newline="", encoding="utf-8") as handle:
        handle.write(",".join(names) + "\n")
        arrays = [cols[n] for n in names]
        for i in range(len(recording)):
            handle.write(",".join(repr(float(a[i])) for a in arrays) + "\n")
    write_csv_sidecar(p, names, cfg if cfg is not None else recording.config, comments)


def write_csv_sidecar(
    path: Path,
    names: list[str],
    cfg: SensorConfig | None,
    comments: list[str] | tuple[str, ...] | None,
    *,
    complete: bool = True,
) -> None:
    """The sidecar of a CSV just written: units of ``names``, ``comments``, ``cfg``
    (``complete=False``: the CSV is still being written, see
    :func:`beaksense.io.provenance.write_sidecar`)."""
    from beaksense.io.provenance import write_sidecar

    units = {n: COLUMN_UNITS.get(n, "") for n in names}
    write_sidecar(path, cfg, units, comments, complete=complete)
