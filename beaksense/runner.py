"""Source → pipeline → sinks: the one loop every command and the live stream run.

A **source** gives samples, one at a time (a live board, ``iter_samples`` of a file) or in
blocks (``iter_blocks`` of a file, a whole :class:`~beaksense.recording.Recording`). The
**pipeline** turns them into phases, estimates and contact events:
:class:`~beaksense.estimation.pipeline.StreamingPipeline` for single samples,
:class:`~beaksense.estimation.pipeline.BatchPipeline` for blocks (same results). **Sinks**
consume the outcome through three calls (:class:`Sink`):

* ``on_sample(sample, out)`` after each sample: ``sample`` as the source gave it (its first
  five items are t, Γ1, Γ2, θm, θl), ``out`` the pipeline's view of it (``phase``,
  ``reason``, ``contact_point_m``, ``force_n``, ``residue_nm`` and the filtered signals);
* ``on_event(event)`` once per contact event, when it is released, or at the end for the
  open one;
* ``close()`` at the end.

A sink may also define ``on_block(block, result)`` to take a whole block at once; by
default the runner hands it the block's samples one by one.

Sinks here: :class:`ArraySink` (per-sample outputs in memory, for plots),
:class:`SamplesSink` (per-sample outputs to CSV or Parquet),
:class:`McapSink` (an MCAP with samples, phases, valid estimates and events),
:class:`EchoSink` (status lines for a terminal) and :class:`RecorderSink` (the live
recorder's CSV). :class:`LiveSession` runs the live board's byte stream through the same
loop, and :func:`estimate_file` runs a recording file.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np

from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError, OutputError, UsageError
from beaksense.estimation.conditioning import ANGLE_LIMIT_RAD, FLAT_TOP_SAMPLES, FlatTopDetector
from beaksense.estimation.contact import Reason
from beaksense.estimation.gain_check import GainCheckSink
from beaksense.estimation.pipeline import (
    BatchPipeline,
    ContactEvent,
    Phase,
    PipelineResult,
    StreamingPipeline,
)
from beaksense.recording import Recording

if TYPE_CHECKING:  # the live transport is imported by the live session only (start-up)
    from numpy.typing import NDArray

    from beaksense.io.live import LiveSample, LiveStats, Recorder

_VALID = Reason.VALID
_SETTLING, _ESTIMATING, _RELEASED = Phase.SETTLING, Phase.ESTIMATING, Phase.RELEASED

#: How a file is run: in blocks through the batch pipeline (constant memory, the default),
#: sample by sample through the streaming pipeline, or whole in memory.
FILE_MODES: tuple[str, ...] = ("blocks", "streaming", "whole")


class Sink(Protocol):
    """What the runner calls; see the module docstring."""

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        """After each sample."""

    def on_event(self, event: ContactEvent) -> None:
        """Once per contact event (released, or open at the end)."""

    def close(self) -> None:
        """At the end."""


class BaseSink:
    """A sink that does nothing; subclasses override what they need."""

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        """After each sample (nothing by default)."""

    def on_block(self, block: Recording, result: PipelineResult) -> None:
        """A block and its outputs; by default :meth:`on_sample` per sample."""
        view = _RowView(result)
        cols = (block.t, block.gamma1, block.gamma2, block.theta_m, block.theta_l)
        for i, sample in enumerate(zip(*(c.tolist() for c in cols), strict=True)):
            view.i = i
            self.on_sample(sample, view)

    def on_event(self, event: ContactEvent) -> None:
        """Once per contact event (nothing by default)."""

    def close(self) -> None:
        """At the end (nothing by default)."""


class _RowView:
    """One sample of a :class:`PipelineResult`, with the attributes of a pipeline."""

    current_event = None

    def __init__(self, result: PipelineResult) -> None:
        self._r, self.i = result, 0

    def __getattr__(self, name: str) -> Any:
        value = getattr(self._r, name)[self.i]
        return value.item() if hasattr(value, "item") else value


class Runner:
    """Feeds a pipeline from a source and hands its outcome to sinks.

    Parameters
    ----------
    pipeline : StreamingPipeline or BatchPipeline
        :meth:`push` needs the streaming one, :meth:`push_block` the batch one.
    sinks : sequence of sinks
    """

    def __init__(
        self, pipeline: StreamingPipeline | BatchPipeline, sinks: Sequence[Any] = ()
    ) -> None:
        self.pipeline = pipeline
        self.sinks = list(sinks)
        self._sample_sinks = [s.on_sample for s in self.sinks]
        self.n_samples = 0
        self.finished = False

    def push(self, sample: Sequence[Any]) -> Phase:
        """One sample (t, Γ1, Γ2, θm, θl, ...) through the streaming pipeline."""
        p = cast(StreamingPipeline, self.pipeline)  # push needs the streaming pipeline
        phase = p.update(sample[0], sample[1], sample[2], sample[3], sample[4])
        self.n_samples += 1
        for on_sample in self._sample_sinks:
            on_sample(sample, p)
        if phase == _RELEASED:  # a contact closes on the sample that turns RELEASED
            self._hand_out(p.take_closed_events())
        return phase

    def push_block(self, block: Recording) -> PipelineResult:
        """A block of samples through the batch pipeline; returns its outputs."""
        result = cast(BatchPipeline, self.pipeline).process(
            block.t, block.gamma1, block.gamma2, block.theta_m, block.theta_l
        )
        self.n_samples += len(block)
        for sink in self.sinks:
            if hasattr(sink, "on_block"):
                sink.on_block(block, result)
            else:
                BaseSink.on_block(sink, block, result)  # type: ignore[arg-type]
        self._hand_out(self.pipeline.take_closed_events())
        return result

    def _hand_out(self, events: Iterable[ContactEvent]) -> None:
        for event in events:
            for sink in self.sinks:
                sink.on_event(event)

    def run(self, source: Iterable[Any], blocks: bool) -> list[ContactEvent]:
        """Everything from ``source`` (blocks or samples), then :meth:`finish`."""
        push = self.push_block if blocks else self.push
        for item in source:
            push(item)
        return self.finish()

    def finish(self) -> list[ContactEvent]:
        """Close the open event (handed to the sinks), close the sinks; all events."""
        if self.finished:
            return self.pipeline.events
        self.finished = True
        events = self.pipeline.finish()
        self._hand_out(self.pipeline.take_closed_events())
        for sink in self.sinks:
            sink.close()
        return events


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
        from beaksense.io.output import PendingFile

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
        from beaksense.estimation.contact import REASONS
        from beaksense.estimation.pipeline import PHASES

        phases = np.array(PHASES, dtype=object)[np.asarray(cols[1], dtype=np.intp)]
        reasons = np.array(REASONS, dtype=object)[np.asarray(cols[2], dtype=np.intp)]
        numbers = [np.asarray(c, dtype=float) for c in (cols[0], *cols[3:])]
        if self.kind == "parquet":
            from beaksense.extras import require

            pa = require("pyarrow", "a Parquet samples file")
            pq = require("pyarrow.parquet", "a Parquet samples file")

            arrays = [pa.array(numbers[0]), pa.array(phases.tolist()), pa.array(reasons.tolist())]
            arrays += [pa.array(c) for c in numbers[1:]]
            from beaksense.estimation.pipeline import SAMPLE_UNITS

            schema = pa.schema(
                [
                    pa.field(n, a.type, metadata={"unit": SAMPLE_UNITS.get(n, "")})
                    for n, a in zip(SAMPLE_COLUMNS, arrays, strict=True)
                ]
            )
            table = pa.Table.from_arrays(arrays, schema=schema)
            if self._writer is None:
                from beaksense import __version__
                from beaksense.io.provenance import provenance_metadata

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
            from beaksense.estimation.pipeline import SAMPLE_UNITS
            from beaksense.io.provenance import write_sidecar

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
        from beaksense.io.output import PendingFile

        self.path, self.source, self.cfg = path, source, cfg
        self.stamp_start_ns = stamp_start_ns
        self.writer: Any = None
        self._t = 0.0
        self._pending = PendingFile(path)

    def _open(self, extras: Sequence[str]) -> Any:
        from beaksense.extras import require
        from beaksense.io.mcap_io import McapRecordingWriter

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


class EchoSink(BaseSink):
    """Status lines for a terminal: impacts, an estimate every ``print_every_s``, events.

    Parameters
    ----------
    echo : callable
        Receives each line.
    print_every_s : float
        Interval between printed estimates while estimating [s].
    """

    def __init__(self, echo: Callable[[str], None], print_every_s: float = 0.5) -> None:
        self.echo = echo
        self.print_every_s = print_every_s
        self._last_phase = Phase.NO_DATA
        self._next_print = -math.inf

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        phase = out.phase
        if phase != self._last_phase:
            if phase == _SETTLING:
                event = out.current_event
                t = event.impact_time_s if event is not None else sample[0]
                self.echo(f"impact at t = {t:.3f} s")
            self._last_phase = phase
        t = sample[0]
        if phase == _ESTIMATING and out.reason == _VALID and t >= self._next_print:
            self._next_print = t + self.print_every_s
            self.echo(
                f"t = {t:.3f} s: x_c = {out.contact_point_m * 1e3:.1f} mm, "
                f"F_c = {out.force_n:.4f} N"
            )

    def on_event(self, e: ContactEvent) -> None:
        if e.release_time_s is not None:
            what = f"released at t = {e.release_time_s:.3f} s"
        else:
            what = "open at the end"
        if e.valid:
            assert e.contact_point_m is not None and e.force_n is not None
            self.echo(
                f"contact {what}: impact {e.impact_time_s:.3f} s, "
                f"x_c = {e.contact_point_m * 1e3:.1f} mm, F_c = {e.force_n:.4f} N"
            )
        else:
            self.echo(f"contact {what}: impact {e.impact_time_s:.3f} s, no valid estimate")


class RecorderSink(BaseSink):
    """Every sample a live board sent (not the gap markers) into a :class:`Recorder`."""

    def __init__(self, recorder: Recorder) -> None:
        self.recorder = recorder

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        board = getattr(sample, "board", None)
        if board is not None:  # a LiveSample
            self.recorder.add(sample[0], board, cast("LiveSample", sample).t_board_s)

    def close(self) -> None:
        self.recorder.close()


class LiveSession:
    """Bytes from the board in; samples recorded and run through the pipeline; events out.

    Feed with :meth:`feed`, acknowledge with :meth:`flush`, end with :meth:`finish`.

    Parameters
    ----------
    cfg : SensorConfig
    recorder : Recorder, optional
    echo : callable, optional
        Receives one human-readable line per contact event / estimate / status.
    print_every_s : float
        Interval between printed estimates while estimating.
    max_fill_samples : int
        At most this many NaN samples mark a gap for the pipeline.
    pipeline : StreamingPipeline, optional
        A (fresh or reset) pipeline to use instead of a new one.
    sinks : sequence of sinks, optional
        More sinks (e.g. an MCAP recorder or a live view) after the echo and recorder.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        recorder: Recorder | None = None,
        echo: Callable[[str], None] | None = None,
        print_every_s: float = 0.5,
        max_fill_samples: int = 200,
        pipeline: StreamingPipeline | None = None,
        sinks: Sequence[Any] = (),
    ) -> None:
        from beaksense.io.live import LiveReader

        self.echo = echo or (lambda _s: None)
        self.reader = LiveReader(cfg, self.echo, max_fill_samples)
        self.recorder = recorder
        self.pipeline = pipeline if pipeline is not None else StreamingPipeline(cfg)
        # the gauges' gains against the beam's weight moment, as estimate checks a file:
        # a warning naming the gauge, once, as soon as the free motion tells
        self.gains = GainCheckSink(cfg, "live", self.echo)
        sink_list: list[Any] = [EchoSink(self.echo, print_every_s), self.gains]
        if recorder is not None:
            sink_list.append(RecorderSink(recorder))
        self.runner = Runner(self.pipeline, [*sink_list, *sinks])
        #: What the ``recorded``/``acknowledged``/``durable`` counters follow: the CSV
        #: recorder, else a recording sink (an MCAP recorder) among ``sinks``.
        self._counted: Any = recorder
        if recorder is None:
            self._counted = next((s for s in sinks if hasattr(s, "durable")), None)
        #: The recording sinks (an MCAP recorder) flushed with the recorder.
        self._flushed = [s for s in sinks if hasattr(s, "durable") and hasattr(s, "flush")]

    @property
    def stats(self) -> LiveStats:
        """The session's counters."""
        return self.reader.stats

    def status_line(self) -> str:
        """The reader's counters as one line (printed while running)."""
        return self.reader.status_line()

    def feed(self, data: bytes) -> None:
        """Process received bytes (any chunking); never raises on bad input."""
        push = self.runner.push
        for sample in self.reader.feed(data):
            push(sample)
        self.stats.events = len(self.pipeline.events)
        if self._counted is not None:
            self.stats.recorded = self._counted.recorded

    def flush(self) -> None:
        """Flush the recorder and the recording sinks (acknowledge what they hold, fsync on
        their cadence) and update the counters."""
        if self.recorder is not None:
            self.recorder.flush()
        for sink in self._flushed:
            sink.flush()
        if self._counted is not None:
            self._count_recorder()

    def _count_recorder(self) -> None:
        st, rec = self.stats, self._counted
        assert rec is not None
        st.recorded, st.acknowledged, st.durable = rec.recorded, rec.acknowledged, rec.durable

    def finish(self) -> list[ContactEvent]:
        """Close the open event and the recorder; return all events."""
        push = self.runner.push
        for sample in self.reader.finish():
            push(sample)
        events = self.runner.finish()
        self.stats.events = len(events)
        if self._counted is not None:
            self._count_recorder()
        return events

    def summary_json(self, events: list[ContactEvent]) -> str:
        """Counters, warnings (a gauge's gain) and events as one JSON document."""
        return json.dumps(
            {
                "stats": self.stats.to_json(),
                "warnings": list(self.gains.reported),
                "events": [e.to_json() for e in events],
            },
            allow_nan=False,
        )


#: Largest relative difference allowed between a log's time step (the median of its
#: first :data:`PERIOD_PROBE` intervals) and ``[estimator] sample_period_s``: 5 %.
PERIOD_TOLERANCE = 0.05
PERIOD_PROBE = 2000


class PlausibilitySink(BaseSink):
    """Checks a file's samples against the configuration, so that nothing is silent.

    * the log's time step (median of the first :data:`PERIOD_PROBE` intervals) must be
      within :data:`PERIOD_TOLERANCE` of ``[estimator] sample_period_s``, else
      :class:`LogFormatError` with both numbers (checked as soon as the intervals are in);
    * samples beyond ``[gauges] range_nm``, angles beyond ±π rad and gauge readings on a
      flat top (:class:`~beaksense.estimation.conditioning.FlatTopDetector`, a clip
      inside the range) are counted (the pipeline flags them invalid), for
      :attr:`warnings`;
    * at :meth:`close`, a run where no sample was usable is a :class:`LogFormatError`.

    Parameters
    ----------
    cfg : SensorConfig
    source : str
        The file, for messages.
    """

    def __init__(self, cfg: SensorConfig, source: str) -> None:
        self.period_s = cfg.estimator.sample_period_s
        self.range_nm = cfg.gauges.range_nm
        self.cfg_source = cfg.source
        self.source = source
        self.n = self.usable = 0
        self.over_range = 0
        self.over_range_t = math.nan
        self.max_moment_nm = 0.0
        self.bad_angles = 0
        self.bad_angles_t = math.nan
        self.max_angle_rad = 0.0
        self.flat_top = FlatTopDetector()
        self.flat_samples = 0  # otherwise usable samples on a flat top
        self.flat_t = math.nan
        self._times: list[float] = []
        self._period_checked = False

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        t, g1, g2, tm, tl = sample[0], sample[1], sample[2], sample[3], sample[4]
        self.n += 1
        r, lim = self.range_nm, ANGLE_LIMIT_RAD
        ok = True
        m = max(abs(g1), abs(g2))
        if m > r:  # False for NaN
            ok = False
            self.over_range += 1
            if self.over_range == 1:
                self.over_range_t = t
            self.max_moment_nm = max(self.max_moment_nm, m)
        a = max(abs(tm), abs(tl))
        if a > lim:
            ok = False
            self.bad_angles += 1
            if self.bad_angles == 1:
                self.bad_angles_t = t
            self.max_angle_rad = max(self.max_angle_rad, a)
        if self.flat_top.step(g1, g2) and ok and m == m and a == a:
            ok = False
            self.flat_samples += 1
            if self.flat_samples == 1:
                self.flat_t = t
        if ok and m == m and a == a:
            self.usable += 1
        if not self._period_checked:
            self._times.append(t)
            if len(self._times) > PERIOD_PROBE:
                self._check_period()

    def on_block(self, block: Recording, result: PipelineResult) -> None:
        g = np.maximum(np.abs(block.gamma1), np.abs(block.gamma2))
        a = np.maximum(np.abs(block.theta_m), np.abs(block.theta_l))
        with np.errstate(invalid="ignore"):
            over = g > self.range_nm
            bad = a > ANGLE_LIMIT_RAD
            usable = ~over & ~bad & np.isfinite(g) & np.isfinite(a)
        flat = self.flat_top.step_arrays(block.gamma1, block.gamma2) & usable
        if flat.any():
            if not self.flat_samples:
                self.flat_t = float(block.t[np.flatnonzero(flat)[0]])
            self.flat_samples += int(flat.sum())
            usable &= ~flat
        self.n += len(block)
        self.usable += int(usable.sum())
        if over.any():
            if not self.over_range:
                self.over_range_t = float(block.t[np.flatnonzero(over)[0]])
            self.over_range += int(over.sum())
            self.max_moment_nm = max(self.max_moment_nm, float(g[over].max()))
        if bad.any():
            if not self.bad_angles:
                self.bad_angles_t = float(block.t[np.flatnonzero(bad)[0]])
            self.bad_angles += int(bad.sum())
            self.max_angle_rad = max(self.max_angle_rad, float(a[bad].max()))
        if not self._period_checked:
            self._times.extend(block.t[: PERIOD_PROBE + 1 - len(self._times)].tolist())
            if len(self._times) > PERIOD_PROBE:
                self._check_period()

    def _check_period(self) -> None:
        self._period_checked = True
        t = np.asarray(self._times, dtype=float)
        self._times = []
        t = t[np.isfinite(t)]
        if t.size < 3:
            return
        # the median by a sort (np.median would import numpy.ma: ≈ 50 ms of start-up)
        d = np.sort(np.diff(t))
        m = d.size // 2
        step = float(d[m]) if d.size % 2 else float((d[m - 1] + d[m]) / 2.0)
        rel = step / self.period_s - 1.0
        if abs(rel) > PERIOD_TOLERANCE:
            raise LogFormatError(
                f"{self.source}: the log's time step is {step:.6g} s (median of its first "
                f"{t.size - 1} intervals) but [estimator] sample_period_s = {self.period_s:g} s "
                f"in {self.cfg_source}: {rel:+.1%}, beyond the {PERIOD_TOLERANCE:.0%} "
                "tolerance; use the sensor's config or set sample_period_s to the log's step"
            )

    def close(self) -> None:
        if not self._period_checked:
            self._check_period()
        if self.n and not self.usable:
            raise LogFormatError(f"{self.source}: no usable sample among {self.n}: {self.why()}")

    def why(self) -> str:
        """Why samples were not usable, in words."""
        parts = []
        nan = self.n - self.usable - self.over_range - self.bad_angles - self.flat_samples
        if nan > 0:
            parts.append("readings NaN or missing")
        if self.over_range:
            parts.append(f"moments beyond [gauges] range_nm = {self.range_nm:g} N·m")
        if self.bad_angles:
            parts.append("angles beyond ±π rad (in degrees? the log wants radians)")
        if self.flat_samples:
            parts.append("gauges on a flat top (saturated inside the range)")
        return "; ".join(parts) or "none"

    @property
    def warnings(self) -> list[str]:
        """One line per kind of flagged sample."""
        out = []
        if self.over_range:
            out.append(
                f"{self.source}: {self.over_range} sample(s) beyond [gauges] range_nm = "
                f"{self.range_nm:g} N·m (first at t = {self.over_range_t:.6g} s, largest "
                f"|Γ| = {self.max_moment_nm:.3g} N·m): flagged invalid, never impacts"
            )
        if self.bad_angles:
            out.append(
                f"{self.source}: {self.bad_angles} sample(s) with |θm| or |θl| beyond π rad "
                f"(first at t = {self.bad_angles_t:.6g} s, largest {self.max_angle_rad:.4g}): "
                "flagged invalid; are the angles in degrees? The log wants radians"
            )
        if self.flat_samples:
            ft = self.flat_top
            gauges = " and ".join(f"gauge {i}" for i, c in ((1, ft.count1), (2, ft.count2)) if c)
            out.append(
                f"{self.source}: {self.flat_samples} sample(s) with {gauges} on a flat top "
                f"inside [gauges] range_nm = {self.range_nm:g} N·m (a reading repeated bit "
                f"for bit for {FLAT_TOP_SAMPLES}+ samples at its extreme while the other "
                f"gauge moved; first at t = {self.flat_t:.6g} s): an amplifier saturating? "
                "Flagged invalid; an event during one keeps no estimate"
            )
        return out


def contact_warnings(pipeline: StreamingPipeline | BatchPipeline, source: str) -> list[str]:
    """A line when samples of held contacts were dropped as wild, and one when motor
    angles jumped farther than the servo moves (both methods)."""
    p = getattr(pipeline, "_stepper", pipeline)  # (the batch driver steps a streaming one)
    out: list[str] = []
    n = getattr(p, "contact_wild_samples", 0)
    if n:
        out.append(
            f"{source}: {n} sample(s) of a held contact dropped as wild "
            f"({p.inconsistent_samples} of them with moments no load on the beam gives): a "
            "one-sample jump beyond what the beam's modes allow, back at the next sample; "
            "flagged non_finite_input, never an event or part of one"
        )
    c = p.conditioner
    if c.motor_jumps:
        lasting = (
            f" ({c.motor_faults} jump(s) lasted: invalid until the angle is back within the "
            "servo's reach; an angle in degrees, an encoder re-zeroed?)"
            if c.motor_faults
            else ""
        )
        out.append(
            f"{source}: {c.motor_jumps} sample(s) with the motor angle farther from the last "
            f"valid one than the servo moves ([control] max_rate_rad_s = {c.max_rate_rad_s:g} "
            f"rad/s): a wild encoder reading{lasting}; flagged non_finite_input, never an "
            "event or part of one"
        )
    return out


@dataclass
class FileRun:
    """What :func:`estimate_file` found: the sample count and the events (and, with
    ``keep``, the whole recording and its per-sample outputs), and the plausibility
    warnings (samples beyond the gauges' range, angles beyond ±π, gauges on a flat top, a
    gauge's gain against the beam's weight moment)."""

    n_samples: int
    events: list[ContactEvent]
    recording: Recording | None = None
    result: PipelineResult | None = None
    warnings: list[str] = field(default_factory=list)


def estimate_file(
    path: str | Path,
    cfg: SensorConfig | None = None,
    mode: str = "blocks",
    gravity_compensation: bool = True,
    threshold_nm: float | None = None,
    out_mcap: str | Path | None = None,
    keep: bool = False,
    samples_path: str | Path | None = None,
    sinks: Sequence[Any] = (),
    config_recorded: bool = True,
    topic: str | None = None,
    stamp_start_ns: int = 0,
) -> FileRun:
    """Run a recording file (any format) through the pipeline.

    Parameters
    ----------
    path : path
    cfg : SensorConfig, optional
        Default: the configuration the recording carries, else the prototype (to check
        a user's configuration against the recording's, see
        :func:`beaksense.io.provenance.check_config_agrees`).
    mode : str
        ``"blocks"`` (default): blocks through :class:`BatchPipeline`, constant memory;
        ``"streaming"``: sample by sample through :class:`StreamingPipeline`;
        ``"whole"``: the whole file in memory through the batch pipeline. Same results.
    gravity_compensation, threshold_nm
        As for the pipelines.
    out_mcap : path, optional
        Also write an MCAP with the samples, phases, valid estimates and events.
    keep : bool
        Keep the whole recording and the per-sample outputs in memory (for plots).
    samples_path : path, optional
        Also write the per-sample outputs (:class:`SamplesSink`, CSV or Parquet).
    sinks : sequence of sinks, optional
        More sinks (e.g. a live view of a replay).
    config_recorded : bool
        Record ``cfg`` in the outputs' metadata; False for a recording that carries no
        configuration and was given none (the outputs then carry none either, rather than
        the prototype's as if it had been recorded).
    topic : str, optional
        An MCAP or rosbag2 recording's samples topic or its namespace
        (:func:`beaksense.io.formats.read_recording`).
    stamp_start_ns : int
        The UNIX time [ns] ``out_mcap``'s stamps start at (:class:`McapSink`); 0: the
        sample times. The estimates do not depend on it.
    """
    from beaksense.io.formats import iter_blocks, iter_samples, read_recording

    if mode not in FILE_MODES:
        raise UsageError(f"mode {mode!r} is not one of {', '.join(FILE_MODES)}")
    if cfg is None:
        from beaksense.io.formats import recorded_config

        cfg = recorded_config(path) or SensorConfig()
    check = PlausibilitySink(cfg, str(path))
    gains = GainCheckSink(cfg, str(path))
    array_sink = ArraySink() if keep else None
    own: list[Any] = [check, gains]  # first: its close() fails a run before outputs are kept
    if array_sink is not None:
        own.append(array_sink)
    if mode == "streaming":
        pipeline: StreamingPipeline | BatchPipeline = StreamingPipeline(
            cfg, gravity_compensation, threshold_nm
        )
        source: Iterable[Any] = iter_samples(path, cfg, topic=topic)
    else:
        pipeline = BatchPipeline(cfg, gravity_compensation, threshold_nm)
        if mode == "whole":
            source = [read_recording(path, cfg, topic=topic)]
        else:
            source = iter_blocks(path, cfg, topic=topic)
    try:
        recorded = cfg if config_recorded else None
        if out_mcap is not None:
            own.append(McapSink(out_mcap, str(path), recorded, stamp_start_ns))
        if samples_path is not None:
            own.append(SamplesSink(samples_path, recorded))
        runner = Runner(pipeline, [*own, *sinks])  # the caller's sinks last
        events = runner.run(source, blocks=mode != "streaming")
    except BaseException as exc:
        for sink in own:
            if hasattr(sink, "abort"):
                sink.abort()
        if isinstance(exc, OSError) and exc.filename is None:  # a write of an output failed
            from beaksense.io.output import write_error_reason

            reason = write_error_reason(exc)
            outs = ", ".join(str(s.path) for s in own if hasattr(s, "abort"))
            raise OutputError(
                f"{outs}: {reason}; nothing written, the files are as they were"
            ) from exc
        raise
    run = FileRun(
        runner.n_samples,
        events,
        warnings=check.warnings + contact_warnings(pipeline, str(path)) + gains.warnings,
    )
    if array_sink is not None:
        run.recording, run.result = array_sink.recording(), array_sink.result()
        run.result.events = events
    return run
