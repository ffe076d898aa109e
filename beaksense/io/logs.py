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

import codecs
import csv
import io
import itertools
import math
import re
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError
from beaksense.io.output import atomic_open
from beaksense.io.provenance import write_sidecar
from beaksense.recording import (
    EXACT_INTEGER_LIMIT,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    Recording,
    check_extra_names,
    column_unit,
    warn_inexact_integer,
)

if TYPE_CHECKING:

    class _CsvRows(Iterator[list[str]], Protocol):
        """What ``csv.reader`` returns: rows, and the line number of the last one read."""

        line_num: int


HEADER_HINT = "t,gamma1,gamma2,theta_m[,theta_l]"

#: The number grammar of the text formats: optional sign, ASCII digits with an optional
#: decimal point, an optional exponent; or nan, inf, infinity (any case); spaces or tabs
#: around. Python's ``float`` also takes ``1_000`` and non-ASCII digits: those are refused.
_NUMBER = re.compile(
    r"[ \t]*[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)[ \t]*",
    re.IGNORECASE | re.ASCII,
)
#: A cell that is an integer (for :func:`warn_inexact_integer`).
_INTEGER = re.compile(r"[ \t]*[+-]?[0-9]+[ \t]*", re.ASCII)
#: Longest row of a text recording [characters]; a longer one is an error naming its line,
#: so a corrupt file cannot make the reader hold an unbounded line in memory.
MAX_ROW_CHARS = 65_536


def parse_number(cell: str) -> float:
    """A cell of a text recording as a float, by the strict grammar of :data:`_NUMBER`.

    Raises
    ------
    ValueError
        The cell is not a number by that grammar (empty, ``1_000``, ``１``, ``0x10``, ...).
    """
    if _NUMBER.fullmatch(cell) is None:
        raise ValueError(cell)
    return float(cell)


def capped_lines(
    handle: Iterable[str] | IO[str], source: str, line_offset: int = 0
) -> Iterator[str]:
    """The lines of a text stream, each at most :data:`MAX_ROW_CHARS` long.

    Raises
    ------
    LogFormatError
        A line is longer (the message names the file and the line).
    """
    readline = handle.readline  # type: ignore[union-attr]
    line_no = line_offset
    while True:
        line = readline(MAX_ROW_CHARS + 1)
        if not line:
            return
        line_no += 1
        if len(line) > MAX_ROW_CHARS and not line.endswith("\n"):
            raise LogFormatError(
                f"{source}:{line_no}: row longer than {MAX_ROW_CHARS} characters (a corrupt "
                "or binary file?)"
            )
        yield line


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
        self.rows = csv.reader(capped_lines(handle, source))
        self.line = 0
        header = None
        for row in self.rows:
            self.line = self.rows.line_num
            if row and self.line == 1:
                row[0] = row[0].removeprefix("\ufeff")  # a UTF-8 byte-order mark (Excel)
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
        #: Columns already warned about: integers above 2^53 that float64 rounds.
        self.rounded: set[str] = set()

    def __iter__(self) -> Iterator[list[float]]:
        """Yield each sample as floats in header order."""
        return self.parse(self.rows)

    def _check_integer(self, name: str, cell: str, value: float, line: int) -> None:
        """Warn once per column when an integer cell is read rounded (above 2^53)."""
        if _INTEGER.fullmatch(cell) and int(cell) != int(value):
            self.rounded.add(name)
            warn_inexact_integer(f"{self.source}:{line}", name, int(cell), 5)

    def parse(self, rows: _CsvRows, line_offset: int = 0) -> Iterator[list[float]]:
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
                    value = parse_number(cell)
                except ValueError:
                    raise LogFormatError(
                        f"{src}:{line}: column {name!r}: {cell.strip()!r} is not a number "
                        "(ASCII digits, '.', an exponent, nan or inf)"
                    ) from None
                if abs(value) >= EXACT_INTEGER_LIMIT and name not in self.rounded:
                    self._check_integer(name, cell, value, line)
                values.append(value)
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


#: Bytes of a CSV body that ``numpy.loadtxt``, ``pyarrow.csv`` and ``float`` read the same
#: way: digits, signs, exponents, the letters of nan/inf/infinity, commas and line ends. A
#: chunk made of anything else (spaces, quotes, comments, other characters) is read by the
#: Python parser.
_PLAIN_BYTES = b"0123456789.eE+-,\n\rnaNAiIfFtTyY"
CHUNK_BYTES = 1 << 20
BLOCK_ROWS = 65_536
#: Bytes of a CSV read before its plain chunks go to ``pyarrow.csv`` (when installed)
#: instead of ``numpy.loadtxt``: importing pyarrow costs about 0.2 s, which its faster
#: parsing (about 10 against 27 ms of CPU per MiB) repays from about 15 MiB. Once pyarrow
#: is imported (by this or by anything else), every chunk goes to it.
ARROW_FROM_BYTES = 8 * CHUNK_BYTES


def iter_csv_blocks(
    path: str | Path,
    required: tuple[str, ...] = REQUIRED_COLUMNS,
    optional: tuple[str, ...] = OPTIONAL_COLUMNS,
    hint: str = HEADER_HINT,
    handle: IO[bytes] | None = None,
) -> Iterator[dict[str, NDArray[np.float64]]]:
    """Blocks of columns (float64, header order) of a CSV recording, in constant memory.

    Same checks, values and error messages as :class:`CsvSampleReader` row by row:
    chunks of plain numeric text (about 1 MiB) are parsed in C, by ``pyarrow.csv`` when
    pyarrow is installed (from :data:`ARROW_FROM_BYTES` into the file), else by
    ``numpy.loadtxt``; both convert decimal text correctly rounded, so the values are
    those of ``float(cell)`` bit for bit. From the first chunk that is not plain, fails
    to parse (any pyarrow or NumPy error) or breaks the time check, the rest of the file
    goes through the row parser, which names the offending line. Lines may end
    with ``\n``, ``\r\n`` or a lone ``\r`` (old Mac files: read by the row parser). The file is
    read once, front to back (never sought), so ``handle`` may be a pipe or a FIFO.

    Parameters
    ----------
    path : path
        The file, or the name to use in messages when ``handle`` is given.
    handle : binary stream, optional
        Read this instead of opening ``path`` (standard input, a FIFO).

    Raises
    ------
    LogFormatError
        As :func:`read_log_csv`, when the bad row is reached.
    """
    p = Path(path)
    if handle is None:
        try:
            handle = p.open("rb")
        except FileNotFoundError as exc:
            raise LogFormatError(f"{p}: no such log file") from exc
    source = str(p) if str(p) != "-" else "<stdin>"
    with handle:
        head = bytearray()
        n_head = 0
        while True:  # comment and blank lines, then the header
            line = handle.readline(MAX_ROW_CHARS + 1)
            n_head += 1
            if n_head == 1:
                line = line.removeprefix(codecs.BOM_UTF8)  # a byte-order mark (Excel)
            if b"\r" in line.replace(b"\r\n", b""):  # lines end with a lone \r (old Mac)
                head += line  # the row parser reads lines ending in \n, \r\n or \r
                yield from _python_blocks(
                    prefixed(bytes(head), handle), None, 0, source, required, optional, hint
                )
                return
            if len(line) > MAX_ROW_CHARS and not line.endswith(b"\n"):
                raise LogFormatError(
                    f"{source}:{n_head}: row longer than {MAX_ROW_CHARS} characters (a corrupt "
                    "or binary file?)"
                )
            head += line
            text = line.decode("utf-8")
            row = next(csv.reader([text]), [])
            if not line or (row and not row[0].lstrip().startswith("#")):
                break
        if b'"' in head:  # quoted header: leave everything to the row parser
            yield from _python_blocks(
                prefixed(bytes(head), handle), None, 0, source, required, optional, hint
            )
            return
        reader = CsvSampleReader(
            io.StringIO(head.decode("utf-8")), source, required, optional, hint
        )
        lines_done = reader.line
        tail = b""
        bytes_read = len(head)
        while True:
            data = handle.read(CHUNK_BYTES)
            bytes_read += len(data)
            chunk = tail + data
            cut = chunk.rfind(b"\n") + 1 if data else len(chunk)
            chunk, tail = chunk[:cut], chunk[cut:]
            if len(tail) > MAX_ROW_CHARS:
                line_no = lines_done + chunk.count(b"\n") + 1
                raise LogFormatError(
                    f"{source}:{line_no}: row longer than "
                    f"{MAX_ROW_CHARS} characters (a corrupt or binary file?)"
                )
            if not chunk:
                if not data:
                    break
                continue
            cols = _plain_chunk(chunk, reader, _arrow_csv(bytes_read))
            if cols is None:
                yield from _python_blocks(
                    prefixed(chunk + tail, handle),
                    reader,
                    lines_done,
                    source,
                    required,
                    optional,
                    hint,
                )
                return
            lines_done += chunk.count(b"\n")
            yield cols
        if reader.count == 0:
            raise LogFormatError(f"{source}: header only, no samples")


class _Prefixed(io.RawIOBase):
    """``prefix`` then the rest of ``stream``: a stream's bytes already read, put back."""

    def __init__(self, prefix: bytes, stream: IO[bytes]) -> None:
        self._prefix = memoryview(prefix)
        self._pos = 0
        self._stream = stream

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        left = len(self._prefix) - self._pos
        if left > 0:
            n = min(len(buffer), left)
            buffer[:n] = self._prefix[self._pos : self._pos + n]
            self._pos += n
            return n
        data = self._stream.read(len(buffer))
        n = len(data)
        buffer[:n] = data
        return n


def prefixed(prefix: bytes, stream: IO[bytes]) -> io.BufferedReader:
    """A buffered binary stream of ``prefix`` followed by the rest of ``stream``."""
    return io.BufferedReader(_Prefixed(prefix, stream))


def _arrow_csv(bytes_read: int) -> Any | None:
    """``pyarrow.csv`` for the next chunk, or ``None`` for ``numpy.loadtxt``: when pyarrow
    is installed and either already imported or the file is past :data:`ARROW_FROM_BYTES`.
    """
    if bytes_read < ARROW_FROM_BYTES and "pyarrow.csv" not in sys.modules:
        return None
    try:
        import pyarrow.csv
    except ImportError:  # a core install: NumPy parses every chunk
        return None
    return pyarrow.csv


def _arrow_rows(chunk: bytes, width: int, pacsv: Any) -> NDArray[np.float64] | None:
    """The cells of a plain chunk as a (width, rows) array parsed by ``pyarrow.csv`` (every
    column float64, no null spellings, no quotes), or ``None`` on any error."""
    import pyarrow as pa

    names = [str(i) for i in range(width)]
    try:
        table = pacsv.read_csv(
            pa.py_buffer(chunk),
            read_options=pacsv.ReadOptions(
                column_names=names, use_threads=False, block_size=len(chunk) + 1
            ),
            parse_options=pacsv.ParseOptions(
                delimiter=",",
                quote_char=False,
                double_quote=False,
                escape_char=False,
                newlines_in_values=False,
                ignore_empty_lines=False,
            ),
            convert_options=pacsv.ConvertOptions(
                column_types=dict.fromkeys(names, pa.float64()),
                null_values=[],
                true_values=[],
                false_values=[],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except (pa.ArrowException, ValueError, TypeError):
        return None
    if table.num_columns != width or any(c.null_count for c in table.columns):
        return None
    out = np.empty((width, table.num_rows))
    for i, column in enumerate(table.columns):
        if column.type != pa.float64():
            return None
        out[i] = column.to_numpy()
    return out


def _plain_chunk(
    chunk: bytes, reader: CsvSampleReader, pacsv: Any | None = None
) -> dict[str, NDArray[np.float64]] | None:
    """The columns of a chunk of plain rows, or ``None`` to hand the chunk to the row parser.

    ``pacsv`` (the ``pyarrow.csv`` module) or else ``numpy.loadtxt`` parses the chunk.
    ``numpy.loadtxt`` converts each cell with CPython's own string-to-double routine, and
    pyarrow with a correctly rounded one (``fast_float``) that reads the plain bytes'
    spellings of nan and inf as CPython does, so a plain chunk gives exactly the values of
    ``float(cell)`` with either (``tests/test_csv_arrow.py``).
    """
    if (
        chunk.translate(None, _PLAIN_BYTES)
        or chunk.startswith((b"\n", b"\r"))
        or b"\n\n" in chunk
        or (b"\r" in chunk and (b"\n\r" in chunk or chunk.count(b"\r") != chunk.count(b"\r\n")))
    ):
        return None
    width = len(reader.header)
    if pacsv is not None:
        columns = _arrow_rows(chunk, width, pacsv)
        if columns is None:
            return None
    else:
        try:
            data = np.loadtxt(io.BytesIO(chunk), delimiter=",", dtype=float, comments=None, ndmin=2)
        except ValueError:
            return None
        if data.shape[1] != width:
            return None
        columns = np.ascontiguousarray(data.T)
    big = np.abs(columns) >= EXACT_INTEGER_LIMIT
    if big.any() and np.isfinite(columns[big]).any():
        return None  # an integer float64 may round: the row parser checks its text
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
        rows = reader.parse(csv.reader(capped_lines(text, source, lines_done)), lines_done)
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


def iter_log_blocks(path: str | Path, handle: IO[bytes] | None = None) -> Iterator[Recording]:
    """Blocks of a log CSV as :class:`Recording` objects (``iter_csv_blocks``; ``handle``
    to read a stream instead of opening ``path``)."""
    p = Path(path)
    known = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
    for cols in iter_csv_blocks(p, handle=handle):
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
    path: str | Path, handle: IO[bytes] | None = None
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield (t, gamma1, gamma2, theta_m, theta_l) per sample, in constant memory
    (``handle``: a binary stream to read instead of opening ``path``).

    Raises
    ------
    LogFormatError
        As :func:`read_log_csv`, when the bad row is reached.
    """
    p = Path(path)
    stream = (
        p.open(newline="", encoding="utf-8")
        if handle is None
        else io.TextIOWrapper(handle, encoding="utf-8", newline="")
    )
    with stream as text:
        reader = CsvSampleReader(text, str(p) if handle is None else "<stdin>")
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

    The CSV holds the header and the rows only (written to a temporary file and renamed);
    the sidecar ``NAME.csv.toml`` holds the software version, the units, ``comments`` and
    the configuration (``cfg``, else the recording's own, if any).

    Raises
    ------
    LogFormatError
        An extra has the name of a core column (:func:`~beaksense.recording.check_extra_names`)
        or a name a CSV header cannot carry (:func:`check_csv_column_names`); nothing is
        written then.
    """

    p = Path(path)
    check_extra_names(recording.extras, "write a CSV", recording.source)
    cols = recording.columns()
    names = list(cols)
    check_csv_column_names(names)  # before the temporary file exists
    with atomic_open(p, "w") as handle:
        write_csv_header(handle, names)
        write_csv_rows(handle, [cols[n] for n in names])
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

    units = {n: column_unit(n) for n in names}
    write_sidecar(path, cfg, units, comments, complete=complete)


def check_csv_column_names(names: list[str]) -> None:
    """Refuse column names that a CSV header cannot carry back unchanged.

    The header is one unquoted line that the readers split at commas and strip, so a name
    must be non-empty, without a comma, quote, line break or ``#`` start, and without
    surrounding spaces (Parquet and MCAP carry any name; convert to those instead).

    Raises
    ------
    LogFormatError
        Naming the first column that cannot be written, and why.
    """
    for name in names:
        why = None
        if not name:
            why = "is empty"
        elif any(c in name for c in ',"\r\n'):
            why = "holds a comma, a quote or a line break"
        elif name != name.strip():
            why = "starts or ends with white space"
        elif name.startswith("#"):
            why = "starts with '#' (a comment line)"
        if why is not None:
            raise LogFormatError(
                f"column {name!r} {why}: a CSV header cannot carry it; rename the column or "
                "write .parquet or .mcap"
            )


def write_csv_header(handle: IO[str], names: list[str]) -> None:
    """The header row of a CSV recording (its comments go to the sidecar).

    Raises
    ------
    LogFormatError
        A name the header cannot carry (:func:`check_csv_column_names`).
    """
    check_csv_column_names(names)
    handle.write(",".join(names) + "\n")


def write_csv_rows(handle: IO[str], arrays: list[Any]) -> None:
    """Rows of columns, ``repr`` precision (lossless round trip), in constant memory."""
    lists = [np.asarray(a, dtype=float).tolist() for a in arrays]
    handle.writelines(",".join(map(repr, row)) + "\n" for row in zip(*lists, strict=True))
