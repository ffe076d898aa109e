"""The DESIGN §4 log (CSV): read with line-and-column errors, write, iterate in O(1) memory.

Format (see ``docs/log-format.md``): optional ``#`` comment lines, one header row, then one
row per sample. Required columns ``t, gamma1, gamma2, theta_m``; optional ``theta_l``
(default 0); any other column is carried as an extra and ignored by the estimator. Time
must be finite and strictly increasing; signal cells may be ``nan`` (a missing reading,
flagged by the pipeline) but must parse as numbers.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from beaksense.errors import LogFormatError
from beaksense.recording import OPTIONAL_COLUMNS, REQUIRED_COLUMNS, Recording

HEADER_HINT = "t,gamma1,gamma2,theta_m[,theta_l]"


class CsvSampleReader:
    """Row parser with file:line:column errors for the §4 log and the raw CSV.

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
        self.has_theta_l = "theta_l" in self.index
        self.last_t = -math.inf
        self.count = 0

    def __iter__(self) -> Iterator[list[float]]:
        """Yield each sample as floats in header order."""
        width = len(self.header)
        src = self.source
        t_col = self.index["t"]
        for row in self.rows:
            line = self.rows.line_num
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
    """Read a whole DESIGN §4 log into a :class:`Recording`.

    Raises
    ------
    LogFormatError
        Empty file, header only, missing column, wrong field count, non-numeric cell
        (naming line and column) or non-increasing time (naming the line).
    """
    p = Path(path)
    try:
        handle = p.open(newline="", encoding="utf-8")
    except FileNotFoundError as exc:
        raise LogFormatError(f"{p}: no such log file") from exc
    with handle:
        reader = CsvSampleReader(handle, str(p))
        rows = list(reader)
    if not rows:
        raise LogFormatError(f"{p}: header only, no samples")
    data = np.array(rows, dtype=float)
    col = {name: data[:, i] for name, i in reader.index.items()}
    return Recording.from_arrays(
        col["t"],
        col["gamma1"],
        col["gamma2"],
        col["theta_m"],
        col.get("theta_l"),
        extras={name: col[name] for name in reader.extras},
        source=str(p),
    )


def write_log_csv(
    recording: Recording, path: str | Path, comments: list[str] | None = None
) -> None:
    """Write a recording as a DESIGN §4 log (``repr`` precision: lossless round trip)."""
    p = Path(path)
    cols = recording.columns()
    names = list(cols)
    with p.open("w", newline="", encoding="utf-8") as handle:
        for line in comments or []:
            handle.write(f"# {line}\n")
        handle.write(",".join(names) + "\n")
        arrays = [cols[n] for n in names]
        for i in range(len(recording)):
            handle.write(",".join(repr(float(a[i])) for a in arrays) + "\n")
