"""Parquet recordings (pyarrow): the log columns (docs/log-format.md) as float64, extras after them.

One column per log column (``t, gamma1, gamma2, theta_m, theta_l``) plus one per extra, all
float64, in that order. Each field's metadata carries its ``unit``; the schema metadata
carries the sensor configuration and the software version (``beaksense.config``,
``beaksense.version``: :mod:`beaksense.io.provenance`) and, for older readers,
``beaksense.units`` (JSON). Every data page is written with its CRC-32 checksum and the
checksums are verified on read: a corrupt page is an error, never a number. The footer,
which page checksums do not cover, carries ``beaksense.digest``: a SHA-256 over the column
names, units, configuration and version, verified on read. Reading
accepts any numeric column type, refuses duplicated columns, checks the required columns
and strictly increasing time (naming the file, row and column) and iterates in row
batches (constant memory).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from beaksense import __version__
from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError
from beaksense.extras import require
from beaksense.io.provenance import (
    CONFIG_METADATA_KEY,
    VERSION_METADATA_KEY,
    Provenance,
    comments_metadata,
    provenance_from_metadata,
    provenance_metadata,
)
from beaksense.recording import (
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    Recording,
    check_extra_names,
    column_unit,
    first_inexact_integer,
    warn_inexact_integer,
)

BATCH_ROWS = 65_536
#: Schema metadata key of the SHA-256 over the footer's names, units and configuration.
DIGEST_METADATA_KEY = "beaksense.digest"
#: Rows per row group written by :class:`ParquetBlockWriter` (as :func:`write_parquet`).
ROW_GROUP_ROWS = BATCH_ROWS * 4


def _pq():

    return require("pyarrow.parquet", "Parquet")


def _open(path: Path):
    pq = _pq()
    if not path.exists():
        raise LogFormatError(f"{path}: no such recording")
    try:
        pf = pq.ParquetFile(path, page_checksum_verification=True)
    except Exception as exc:  # pyarrow raises several types for corrupt files
        raise LogFormatError(f"{path}: not a readable Parquet file ({exc})") from None
    names = pf.schema_arrow.names
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise LogFormatError(f"{path}: duplicated Parquet column(s) {', '.join(dup)}")
    _check_digest(pf.schema_arrow, path)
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

    pa = require("pyarrow", "Parquet")

    pf = _open(path)
    row = 0
    last_t = -math.inf
    rounded: set[str] = set()  # columns already warned about: integers float64 rounds
    try:
        for batch in _row_group_batches(pf):
            cols: dict[str, np.ndarray] = {}
            for name, arr in zip(batch.schema.names, batch.columns, strict=True):
                if not (pa.types.is_floating(arr.type) or pa.types.is_integer(arr.type)):
                    raise LogFormatError(
                        f"{path}: column {name!r} has type {arr.type}, expected a number"
                    )
                values = arr.to_numpy(zero_copy_only=False)
                if name not in rounded and (at := first_inexact_integer(values)) is not None:
                    rounded.add(name)
                    warn_inexact_integer(f"{path}: row {row + at}", name, int(values[at]), 4)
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
                    f"{path}: row {row + i}: column 't': time {float(t[i])} is not finite"
                )
            prev = np.concatenate([[last_t], t[:-1]])
            bad = t <= prev
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise LogFormatError(
                    f"{path}: row {row + i}: column 't': time {float(t[i])!r} s is not greater "
                    f"than the previous {float(prev[i])!r} s (time must increase strictly)"
                )
            if t.size:
                last_t = float(t[-1])
            yield row, cols
            row += t.size
    except LogFormatError:
        raise
    except Exception as exc:  # corrupt pages (checksum), decompression errors
        raise LogFormatError(
            f"{path}: row {row}: corrupt or unreadable Parquet data ({exc})"
        ) from None
    if row == 0:
        raise LogFormatError(f"{path}: no samples")


def _schema_digest(names: list[str], units: list[str], meta: dict[bytes, bytes]) -> str:
    """SHA-256 over the column names, their units, the configuration and the version: the
    footer is not covered by the page checksums, so this guards what beaksense reads there."""
    doc = {
        "columns": names,
        "units": units,
        "config": meta.get(CONFIG_METADATA_KEY.encode(), b"").decode("utf-8", "replace"),
        "version": meta.get(VERSION_METADATA_KEY.encode(), b"").decode("utf-8", "replace"),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode("utf-8")).hexdigest()


def _field_units(schema) -> list[str]:
    return [(f.metadata or {}).get(b"unit", b"").decode("utf-8", "replace") for f in schema]


def _check_digest(schema, path: Path) -> None:
    """Raise :class:`LogFormatError` when a beaksense file's footer does not match its digest."""
    meta = schema.metadata or {}
    stored = meta.get(DIGEST_METADATA_KEY.encode())
    if stored is None:  # not written by beaksense (or by an older one): nothing to check
        return
    if stored.decode("utf-8", "replace") != _schema_digest(
        schema.names, _field_units(schema), meta
    ):
        raise LogFormatError(
            f"{path}: corrupt Parquet footer: the column names, units or recorded "
            "configuration do not match their SHA-256 digest"
        )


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
    """Read a Parquet recording into a :class:`Recording` (with its configuration).

    Raises
    ------
    LogFormatError
        Not Parquet, a corrupt page (checksum), a duplicated, missing or non-numeric column,
        or non-increasing time.
    """
    p = Path(path)
    parts: dict[str, list[np.ndarray]] = {}
    for _, cols in _batches(p):
        for name, values in cols.items():
            parts.setdefault(name, []).append(values)
    col = {name: np.concatenate(v) for name, v in parts.items()}
    rec = _recording(col, str(p))
    prov = read_parquet_provenance(p)
    rec.config = prov.config if prov is not None else None
    return rec


def read_parquet_provenance(path: str | Path) -> Provenance | None:
    """The configuration, version and units a Parquet file carries (None: none recorded).

    Raises
    ------
    LogFormatError
        Not a readable Parquet file.
    beaksense.errors.ConfigError
        The recorded configuration has a bad key or value.
    """
    p = Path(path)
    pf = _open(p)
    schema = pf.schema_arrow
    meta = {
        k.decode("utf-8", "replace"): v.decode("utf-8", "replace")
        for k, v in (schema.metadata or {}).items()
    }
    prov = provenance_from_metadata(meta, str(p))
    units = {}
    for f in schema:
        unit = (f.metadata or {}).get(b"unit")
        if unit is not None:
            units[f.name] = unit.decode("utf-8", "replace")
    if prov is None:
        return Provenance(None, None, units) if units else None
    return Provenance(prov.version, prov.config, units, prov.comments)


def _schema(
    pa: Any, names: list[str], cfg: SensorConfig | None, comments: Sequence[str] = ()
) -> Any:
    """The file's schema: float64 fields with their unit (field metadata ``unit``); the
    schema metadata carries the configuration (if any), the software version and the digest
    over names, units and metadata."""
    units = {k: column_unit(k) for k in names}
    schema = pa.schema([pa.field(k, pa.float64(), metadata={"unit": units[k]}) for k in names])
    meta = {"beaksense.units": json.dumps(units)}
    if cfg is not None:
        meta.update(provenance_metadata(cfg))
    else:
        meta[VERSION_METADATA_KEY] = __version__
    meta.update(comments_metadata(comments))
    encoded = {k.encode(): v.encode() for k, v in meta.items()}
    meta[DIGEST_METADATA_KEY] = _schema_digest(names, list(units.values()), encoded)
    return schema.with_metadata(meta)


class ParquetBlockWriter:
    """Writes a recording block by block (constant memory), float64 columns with their
    units, the configuration and page checksums. Use as a context manager.

    Parameters
    ----------
    path : path
        The file to write (the caller makes it atomic).
    cfg : SensorConfig, optional
        The configuration to record (else the first block's own, if any).
    comments : sequence of str
        The writer's comments, recorded in the metadata (``beaksense.comments``).
    """

    def __init__(
        self, path: str | Path, cfg: SensorConfig | None = None, comments: Sequence[str] = ()
    ) -> None:
        self.path = Path(path)
        self.cfg = cfg
        self.comments = tuple(comments)
        self._writer: Any = None
        self._schema: Any = None
        self._pending: list[Any] = []
        self._rows = 0

    def write(self, recording: Recording) -> None:
        """Append one block (the first one fixes the columns); blocks are gathered into
        row groups of :data:`ROW_GROUP_ROWS` rows.

        Raises
        ------
        LogFormatError
            An extra has the name of a core column
            (:func:`~beaksense.recording.check_extra_names`), checked before the file is
            created.
        """

        pa = require("pyarrow", "Parquet")
        check_extra_names(recording.extras, "write Parquet", recording.source)
        cols = recording.columns()
        if self._writer is None:
            cfg = self.cfg if self.cfg is not None else recording.config
            self._schema = _schema(pa, list(cols), cfg, self.comments)
            self._writer = _pq().ParquetWriter(
                self.path, self._schema, use_dictionary=False, write_page_checksum=True
            )
        arrays = [pa.array(np.asarray(v, dtype=float)) for v in cols.values()]
        self._pending.append(pa.Table.from_arrays(arrays, schema=self._schema))
        self._rows += len(recording)
        if self._rows >= ROW_GROUP_ROWS:
            self._flush()

    def _flush(self) -> None:

        pa = require("pyarrow", "Parquet")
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

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is not None and self._writer is None:
            return  # refused before the file was created: leave no file behind
        self.close()


def write_parquet(recording: Recording, path: str | Path, cfg: SensorConfig | None = None) -> None:
    """Write a recording as Parquet (float64 columns, lossless, page checksums).

    Each field carries its unit (field metadata ``unit``); the schema metadata carries the
    configuration (``cfg``, else the recording's own, if any) and the software version.
    """
    with ParquetBlockWriter(path, cfg) as writer:
        writer.write(recording)
