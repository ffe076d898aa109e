"""The file sinks of a run: per-sample outputs in memory (:class:`ArraySink`), to CSV or
Parquet (:class:`SamplesSink`) and to an MCAP with samples, phases, valid estimates and
events (:class:`McapSink`)."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from beaksense import __version__
from beaksense.config import SensorConfig
from beaksense.errors import UsageError
from beaksense.estimation.contact import REASONS, Reason
from beaksense.estimation.pipeline import PHASES, SAMPLE_UNITS, ContactEvent, PipelineResult
from beaksense.extras import require
from beaksense.io.output import PendingFile
from beaksense.io.provenance import provenance_metadata, write_sidecar
from beaksense.recording import Recording
from beaksense.runner.core import BaseSink

_VALID = Reason.VALID


class ArraySink(BaseSink):
    """Keeps every sample and its outputs in memory: :meth:`recording`, :meth:`result`."""

    _FIELDS = (
        "phase",
        "reason",
        "residue_nm",
        "gamma1_filtered_nm",
        "gamma2_filtered_nm",
        "theta_u_filtered_rad",
        "contact_point_m",
        "force_n",
        "contact_point_std_m",
        "force_std_n",
    )

    def __init__(self) -> None:
        self._blocks: list[tuple[Recording, PipelineResult]] = []
        self._rows: list[tuple] = []
        self.events: list[ContactEvent] = []
        self.threshold_nm = math.nan

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        self._rows.append((*sample[:5], *(getattr(out, f) for f in self._FIELDS)))
        self.threshold_nm = out.threshold_nm

    def on_block(self, block: Recording, result: PipelineResult) -> None:
        self._flush_rows()
        self._blocks.append((block, result))
        self.threshold_nm = result.threshold_nm

    def on_event(self, event: ContactEvent) -> None:
        self.events.append(event)

    def _flush_rows(self) -> None:
        if not self._rows:
            return
        data = list(zip(*self._rows, strict=True))
        self._rows = []
        t, g1, g2, th_m, th_l = data[:5]
        rec = Recording.from_arrays(t, g1, g2, th_m, th_l)
        floats: dict[str, Any] = {
            f: np.array(data[7 + i], dtype=float) for i, f in enumerate(self._FIELDS[2:])
        }
        res = PipelineResult(
            t=rec.t.copy(),
            phase=np.array(data[5], dtype=np.int8),
            reason=np.array(data[6], dtype=np.int8),
            **floats,
        )
        self._blocks.append((rec, res))

    def recording(self) -> Recording:
        """All samples received, as one recording (extras kept when every block has them)."""
        self._flush_rows()
        blocks = [b for b, _ in self._blocks]
        names = set.intersection(*(set(b.extras) for b in blocks)) if blocks else set()
        cat = {
            c: np.concatenate([getattr(b, c) for b in blocks]) if blocks else np.zeros(0)
            for c in ("t", "gamma1", "gamma2", "theta_m", "theta_l")
        }
        extras = {k: np.concatenate([b.extras[k] for b in blocks]) for k in sorted(names)}
        source = blocks[0].source if blocks else "<memory>"
        return Recording.from_arrays(**cat, extras=extras, source=source)

    def result(self) -> PipelineResult:
        """All per-sample outputs and the events, as one :class:`PipelineResult`."""
        self._flush_rows()
        parts = [r for _, r in self._blocks]
        cols: dict[str, Any] = {
            f: np.concatenate([getattr(r, f) for r in parts]) if parts else np.zeros(0)
            for f in ("t", *self._FIELDS)
        }
        return PipelineResult(**cols, events=list(self.events), threshold_nm=self.threshold_nm)


#: Columns of the per-sample outputs file (``estimate --samples``; docs/log-format.md).
SAMPLE_COLUMNS: tuple[str, ...] = (
    "t",
    "phase",
    "reason",
    "contact_point_m",
    "force_n",
    "contact_point_std_m",
    "force_std_n",
    "gamma1_filtered_nm",
    "gamma2_filtered_nm",
    "theta_u_filtered_rad",
    "residue_nm",
    "threshold_nm",
)
_SAMPLE_FLUSH = 8192


class SamplesSink(BaseSink):
    """One row per sample (:data:`SAMPLE_COLUMNS`) to a CSV or Parquet file, by extension.

    Phases and reasons are written as their labels (``estimating``, ``at_or_before_x2``).
    Rows are written in blocks as they come, so memory stays bounded.

    Parameters
    ----------
    path : path
        ``.csv`` or ``.parquet``.
    cfg : SensorConfig, optional
        The configuration of the run, recorded with the outputs (a CSV's sidecar
        ``NAME.csv.toml``, Parquet metadata) with the software version.

    Raises
    ------
    UsageError
        Another extension.
    """

    def __init__(self, path: str | Path, cfg: SensorConfig | None = None) -> None:
        self.path = Path(path)
        self.cfg = cfg
        suffix = self.path.suffix.lower()
        if suffix not in (".csv", ".parquet", ".pq"):
            raise UsageError(
                f"{self.path}: the samples file must end in .csv or .parquet, not {suffix!r}"
            )

        self.kind = "parquet" if suffix == ".parquet" else "csv"
        self._pending = PendingFile(self.path)
        self._rows: list[tuple[Any, ...]] = []
        self._writer: Any = None
        self._csv: Any = None

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        self._rows.append(
            (
                sample[0],
                int(out.phase),
                int(out.reason),
                out.contact_point_m,
                out.force_n,
                out.contact_point_std_m,
                out.force_std_n,
                out.gamma1_filtered_nm,
                out.gamma2_filtered_nm,
                out.theta_u_filtered_rad,
                out.residue_nm,
                out.detection_threshold_nm,
            )
        )
        if len(self._rows) >= _SAMPLE_FLUSH:
            self._flush_rows()

    def on_block(self, block: Recording, result: PipelineResult) -> None:
        self._flush_rows()
        thr = result.detection_threshold_nm
        self._write(
            [
                block.t,
                result.phase,
                result.reason,
                result.contact_point_m,
                result.force_n,
                result.contact_point_std_m,
                result.force_std_n,
                result.gamma1_filtered_nm,
                result.gamma2_filtered_nm,
                result.theta_u_filtered_rad,
                result.residue_nm,
                thr,
            ]
        )

    def _flush_rows(self) -> None:
        if self._rows:
            cols = [np.array(c) for c in zip(*self._rows, strict=True)]
            self._rows = []
            self._write(cols)

    def _write(self, cols: list[Any]) -> None:

        phases = np.array(PHASES, dtype=object)[np.asarray(cols[1], dtype=np.intp)]
        reasons = np.array(REASONS, dtype=object)[np.asarray(cols[2], dtype=np.intp)]
        numbers = [np.asarray(c, dtype=float) for c in (cols[0], *cols[3:])]
        if self.kind == "parquet":
            pa = require("pyarrow", "a Parquet samples file")
            pq = require("pyarrow.parquet", "a Parquet samples file")

            arrays = [pa.array(numbers[0]), pa.array(phases.tolist()), pa.array(reasons.tolist())]
            arrays += [pa.array(c) for c in numbers[1:]]

            schema = pa.schema(
                [
                    pa.field(n, a.type, metadata={"unit": SAMPLE_UNITS.get(n, "")})
                    for n, a in zip(SAMPLE_COLUMNS, arrays, strict=True)
                ]
            )
            table = pa.Table.from_arrays(arrays, schema=schema)
            if self._writer is None:
                meta = provenance_metadata(self.cfg) if self.cfg is not None else {}
                meta["beaksense.version"] = __version__
                self._schema = schema.with_metadata(meta)
                self._writer = pq.ParquetWriter(
                    self._pending.tmp, self._schema, write_page_checksum=True
                )
            self._writer.write_table(table.cast(self._schema))
            return
        if self._csv is None:
            self._csv = self._pending.tmp.open("w", encoding="utf-8", newline="")
            self._csv.write(",".join(SAMPLE_COLUMNS) + "\n")
        text = [np.char.mod("%.17g", c) for c in numbers]
        lines = [
            ",".join((t, ph, r, *rest))
            for t, ph, r, *rest in zip(text[0], phases, reasons, *text[1:], strict=True)
        ]
        self._csv.write("\n".join(lines) + "\n")

    def close(self) -> None:
        self._flush_rows()
        if self._writer is None and self._csv is None:  # no sample: the header alone
            self._write([np.zeros(0)] * 3 + [np.zeros(0)] * (len(SAMPLE_COLUMNS) - 3))
        if self._writer is not None:
            self._writer.close()
        if self._csv is not None:
            self._csv.close()
        self._pending.commit()
        if self._csv is not None:
            units = {n: SAMPLE_UNITS.get(n, "") for n in SAMPLE_COLUMNS}
            write_sidecar(self.path, self.cfg, units, ["per-sample outputs of estimate"])

    def abort(self) -> None:
        """The run failed: remove the temporary file (an existing output is kept)."""
        for handle in (self._writer, self._csv):
            if handle is not None:
                with contextlib.suppress(Exception):
                    handle.close()
        self._pending.abort()


class McapSink(BaseSink):
    """An MCAP with the samples, the phase on change, the valid estimates and the events.

    The file is opened on the first sample or block; a block's extra columns (e.g. a
    simulation's ground truth) are recorded with each sample.

    Parameters
    ----------
    path : path
    source : str
        Where the samples came from (MCAP metadata).
    cfg : SensorConfig, optional
        The configuration of the run, to record with the samples.
    stamp_start_ns : int
        A UNIX time [ns] the stamps and log/publish times start at (a message at sample
        time ``t`` is stamped ``stamp_start_ns + t``); 0: the sample times themselves.
    """

    def __init__(
        self,
        path: str | Path,
        source: str = "",
        cfg: SensorConfig | None = None,
        stamp_start_ns: int = 0,
    ) -> None:

        self.path, self.source, self.cfg = path, source, cfg
        self.stamp_start_ns = stamp_start_ns
        self.writer: Any = None
        self._t = 0.0
        self._pending = PendingFile(path)

    def _open(self, extras: Sequence[str]) -> Any:
        from beaksense.io.mcap_io import McapRecordingWriter  # start-up: only an MCAP output

        require("mcap_ros2.writer", "an MCAP output")

        self.writer = McapRecordingWriter(
            self._pending.tmp, extras, self.source, self.cfg, stamp_start_ns=self.stamp_start_ns
        )
        return self.writer

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        w = self.writer or self._open(())
        t = sample[0]
        w.write_sample(t, sample[1], sample[2], sample[3], sample[4])
        w.write_phase(t, int(out.phase))
        if out.reason == _VALID:
            w.write_estimate(
                t, out.contact_point_m, out.force_n, out.contact_point_std_m, out.force_std_n
            )
        else:
            w.write_no_estimate(t)
        self._t = t

    def on_block(self, block: Recording, result: PipelineResult) -> None:
        w = self.writer or self._open(list(block.extras))
        names = w.extras
        cols = [
            c.tolist()
            for c in (
                block.t,
                block.gamma1,
                block.gamma2,
                block.theta_m,
                block.theta_l,
                *(block.extras[k] for k in names),
            )
        ]
        valid = (result.reason == _VALID).tolist()
        phase = result.phase.tolist()
        xc, fc = result.contact_point_m.tolist(), result.force_n.tolist()
        # never None after PipelineResult.__post_init__
        xs = cast("NDArray[np.float64]", result.contact_point_std_m).tolist()
        fs = cast("NDArray[np.float64]", result.force_std_n).tolist()
        for i, row in enumerate(zip(*cols, strict=True)):
            t = row[0]
            w.write_sample(*row[:5], extras=row[5:])
            w.write_phase(t, phase[i])
            if valid[i]:
                w.write_estimate(t, xc[i], fc[i], xs[i], fs[i])
            else:
                w.write_no_estimate(t)
        if cols[0]:
            self._t = cols[0][-1]

    def on_event(self, event: ContactEvent) -> None:
        t = event.release_time_s if event.release_time_s is not None else self._t
        (self.writer or self._open(())).write_event(t, event.to_json())

    def close(self) -> None:
        (self.writer or self._open(())).close()
        self._pending.commit()

    def abort(self) -> None:
        """The run failed: remove the temporary file (an existing output is kept)."""
        if self.writer is not None and not self.writer.closed:
            with contextlib.suppress(Exception):
                self.writer.close()
        self._pending.abort()
