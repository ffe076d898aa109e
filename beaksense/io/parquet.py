"""Parquet recordings (pyarrow): the log columns (docs/log-format.md) as float64, extras after them.

One column per log column (``t, gamma1, gamma2, theta_m, theta_l``) plus one per extra, all
float64, in that order; the schema metadata carries ``beaksense.units`` (JSON). Reading
accepts any numeric column type, checks the required columns and strictly increasing time
(naming the file, row and column) and iterates in row batches (constant memory).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from beaksense.errors import LogFormatError
from beaksense.recording import COLUMN_UNITS, OPTIONAL_COLUMNS, REQUIRED_COLUMNS, Recording

BATCH_ROWS = 65_536
#: Rows per row group written by :class:`ParquetBlockWriter` (as :func:`write_parquet`).
ROW_GROUP_ROWS = BATCH_ROWS * 4


def _open(path: Path):
    import pyarrow.parquet as pq

    if not path.exists():
        raise LogFormatError(f"{path}: no such recording")
    try:
        pf = pq.ParquetFile(path)
    except Exception as exc:  # pyarrow raises several types for corrupt files
        raise LogFormatError(f"{path}: not a readable Parquet file ({exc})") from None
    names = pf.schema_arrow.names
    _check_time_unit(path, pf)
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise LogFormatError(
            f"{path}: Parquet columns lack {', '.join(missing)} (got {', '.join(names)})"
        )
    return pf


#: Time units a Parquet file may declare for an integer or timestamp ``t`` column.
_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def _check_time_unit(path: Path, pf: Any) -> None:
    """Time must be float seconds; an integer or timestamp ``t`` (milliseconds? ticks?) is
    an error unless it is float, so that it is never silently taken as seconds."""
    import pyarrow as pa

    if "t" not in pf.schema_arrow.names:
        return
    ttype = pf.schema_arrow.field("t").type
    if pa.types.is_floating(ttype):
        return
    if pa.types.is_timestamp(ttype) or pa.types.is_duration(ttype):
        raise LogFormatError(
            f"{path}: column 't' is a {ttype}; write it as float64 seconds from the start"
        )
    raise LogFormatError(
        f"{path}: column 't' has integer type {ttype}, whose unit (s, ms, µs?) the file does "
        "not say; write t as float64 seconds"
    )


def _row_group_batches(pf: Any) -> Iterator[Any]:
    """Record batches, one row group at a time: ``iter_batches`` over the whole file reads
    ahead and keeps memory that grows with the file (159 MiB against 93 MiB for 2.9 M rows
    in 146 row groups); row group by row group, memory is bounded by one row group."""
    for i in range(pf.num_row_groups):
        yield from pf.iter_batches(batch_size=BATCH_ROWS, row_groups=[i])


def _batches(path: Path) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """Yield (first row index, columns as float64 arrays) per batch, checking time."""
    import pyarrow as pa

    pf = _open(path)
    row = 0
    last_t = -math.inf
    try:
        for batch in _row_group_batches(pf):
            cols: dict[str, np.ndarray] = {}
            for name, arr in zip(batch.schema.names, batch.columns, strict=True):
                if not (pa.types.is_floating(arr.type) or pa.types.is_integer(arr.type)):
                    raise LogFormatError(
                        f"{path}: column {name!r} has type {arr.type}, expected a number"
                    )
                values = arr.to_numpy(zero_copy_only=False)
                if arr.null_count:
                    values = np.where(
                        np.asarray(arr.is_null().to_numpy(zero_copy_only=False)),
                        np.nan,
                        values.astype(float),
                    )
                cols[name] = np.asarray(values, dtype=float)
            t = cols["t"]
            bad = ~np.isfinite(t)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise LogFormatError(
                    f"{path}: row {row + i}: column 't': time {t[i]} is not finite"
                )
            prev = np.concatenate([[last_t], t[:-1]])
            bad = t <= prev
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise LogFormatError(
                    f"{path}: row {row + i}: column 't': time {t[i]!r} s is not greater than "
                    f"the previous {prev[i]!r} s (time must increase strictly)"
                )
            if t.size:
                last_t = float(t[-1])
            yield row, cols
            row += t.size
    except LogFormatError:
        raise
    except Exception as exc:  # corrupt pages, decompression errors
        raise LogFormatError(f"{path}: row {row}: unreadable Parquet data ({exc})") from None
    if row == 0:
        raise LogFormatError(f"{path}: no samples")


def iter_parquet_samples(
    path: str | Path,
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield (t, Γ1, Γ2, θm, θl) per row, batch by batch (constant memory)."""
    for _, c in _batches(Path(path)):
        tl = c.get("theta_l")
        if tl is None:
            tl = np.zeros_like(c["t"])
        yield from zip(
            c["t"].tolist(),
            c["gamma1"].tolist(),
            c["gamma2"].tolist(),
            c["theta_m"].tolist(),
            tl.tolist(),
            strict=True,
        )


def iter_parquet_blocks(path: str | Path) -> Iterator[Recording]:
    """Row batches of a Parquet recording as :class:`Recording` objects (constant memory)."""
    p = Path(path)
    for _, cols in _batches(p):
        yield _recording(cols, str(p))


def _recording(col: dict[str, np.ndarray], source: str) -> Recording:
    known = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
    return Recording.from_arrays(
        col["t"],
        col["gamma1"],
        col["gamma2"],
        col["theta_m"],
        col.get("theta_l"),
        extras={k: v for k, v in col.items() if k not in known},
        source=source,
    )


def read_parquet(path: str | Path) -> Recording:
    """Read a Parquet recording into a :class:`Recording`.

    Raises
    ------
    LogFormatError
        Not Parquet, a missing column, a non-numeric column, or non-increasing time.
    """
    p = Path(path)
    parts: dict[str, list[np.ndarray]] = {}
    for _, cols in _batches(p):
        for name, values in cols.items():
            parts.setdefault(name, []).append(values)
    col = {name: np.concatenate(v) for name, v in parts.items()}
    return _recording(col, str(p))


class ParquetBlockWriter:
    """Writes a recording block by block (constant memory), the layout of
    :func:`write_parquet`, with page checksums. Use as a context manager.

    Parameters
    ----------
    path : path
        The file to write (the caller makes it atomic).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._writer: Any = None
        self._pending: list[Any] = []
        self._rows = 0

    def write(self, recording: Recording) -> None:
        """Append one block (the first one fixes the columns); blocks are gathered into
        row groups of :data:`ROW_GROUP_ROWS` rows."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        cols = recording.columns()
        table = pa.table({k: pa.array(np.asarray(v, dtype=float)) for k, v in cols.items()})
        if self._writer is None:
            units = {k: COLUMN_UNITS.get(k, "") for k in cols}
            schema = table.schema.with_metadata({"beaksense.units": json.dumps(units)})
            self._writer = pq.ParquetWriter(self.path, schema, write_page_checksum=True)
        self._pending.append(table.replace_schema_metadata(self._writer.schema.metadata))
        self._rows += table.num_rows
        if self._rows >= ROW_GROUP_ROWS:
            self._flush()

    def _flush(self) -> None:
        import pyarrow as pa

        if self._pending:
            table = pa.concat_tables(self._pending)
            self._writer.write_table(table, row_group_size=ROW_GROUP_ROWS)
            self._pending, self._rows = [], 0

    def close(self) -> None:
        """Finish the file (an empty recording gives the columns and no rows)."""
        if self._writer is None:
            self.write(Recording.from_arrays([], [], [], [], None))
        self._flush()
        self._writer.close()

    def __enter__(self) -> ParquetBlockWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_parquet(recording: Recording, path: str | Path) -> None:
    """Write a recording as Parquet (float64 columns, lossless)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = recording.columns()
    units = {k: COLUMN_UNITS.get(k, "") for k in cols}
    table = pa.table({k: pa.array(np.asarray(v, dtype=float)) for k, v in cols.items()})
    table = table.replace_schema_metadata({"beaksense.units": json.dumps(units)})
    pq.write_table(table, path, row_group_size=BATCH_ROWS * 4)
