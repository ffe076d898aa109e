"""Recording a live session as MCAP: :class:`LiveMcapSink`, a runner sink stamped with host
time, acknowledged and synced like the CSV recorder, cut back to its last acknowledged
chunk on a write error."""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from beaksense.io.mcap_schema import LIVE_EXTRAS
from beaksense.io.mcap_writer import McapRecordingWriter
from beaksense.io.output import write_error_reason


class LiveMcapSink:
    """A runner sink recording a live session as MCAP, stamped with host time.

    Every sample the board sent (not the NaN samples that mark a gap) goes to
    ``/beaksense/samples`` with its raw readings, ``seq`` and board time as extras
    (:data:`LIVE_EXTRAS`); phases, valid estimates and events follow. ``header.stamp`` and
    the log time are the host's UNIX time when the sample reached the sink; ``Sample.t`` is
    the board's time axis. An event is stamped like the sample it belongs to (its release
    sample, or the last sample for a contact still open at the end).

    Durability follows the CSV :class:`~beaksense.io.live.Recorder`: at :meth:`flush` (the
    live loop calls it after every read from the port) the chunk in progress is closed and
    written, at most every ``ack_interval_s``, and its samples are *acknowledged*: a crash
    or kill of this process keeps them (the reader recovers the complete chunks of a file
    cut short). ``os.fsync`` runs every ``fsync_interval_s`` and at :meth:`close`; synced
    samples are *durable*. Chunks are also closed at 64 KiB.

    Parameters
    ----------
    path : path or binary file
        E.g. a file opened under a lock (:func:`beaksense.io.output.open_locked`).
    cfg : SensorConfig
        Recorded in the metadata.
    source : str
        E.g. the serial port.
    clock : callable
        Host time [s] (``time.time``).
    fsync_interval_s : float
        Seconds between fsyncs [s].
    ack_interval_s : float
        Shortest time between two acknowledgements [s]. Each one ends a chunk, and the
        MCAP writer keeps about 1.3 kB of index per chunk until :meth:`close` (under
        10 MB per hour at 0.5 s; a chunk per read of the port would cost ten times more).
    on_error : callable, optional
        Receives the one line said when a write error (a full disk) stops the recording;
        the file is then cut back to its last acknowledged chunk (default: stderr).
    """

    def __init__(
        self,
        path: str | Path | Any,
        cfg: Any,
        source: str = "",
        clock: Any = time.time,
        fsync_interval_s: float = 1.0,
        ack_interval_s: float = 0.5,
        on_error: Any = None,
    ) -> None:
        self.writer = McapRecordingWriter(
            path, LIVE_EXTRAS, source, cfg, time_base="host", chunk_size=64 * 1024
        )
        self.clock = clock
        self.fsync_interval_s = fsync_interval_s
        self.ack_interval_s = ack_interval_s
        self.on_error = on_error or (lambda line: print(line, file=sys.stderr, flush=True))
        #: Samples written, acknowledged (written to the file: they survive a kill of this
        #: process) and durable (synced: they survive a power loss).
        self.recorded = self.acknowledged = self.durable = 0
        #: Why the recording stopped (a write error: the disk is full), or None.
        self.failed: str | None = None
        self._stamp = math.nan
        # the header and the metadata are on disk at once: a kill before the first
        # acknowledgement leaves an MCAP with no samples, not a 0-byte file
        self.writer.flush(sync=True)
        self._good_bytes = self._position()
        self._last_ack = self._last_sync = time.monotonic()

    def _position(self) -> int | None:
        """Bytes in the file after the last flush (None for a stream that cannot tell)."""
        try:
            return int(self.writer._file.tell())
        except (AttributeError, OSError, ValueError):
            return None

    def _fail(self, exc: OSError) -> None:
        """A write error (a full disk): cut the file back to its last acknowledged chunk
        (a cut-short MCAP the reader recovers), say so once, stop recording; the session
        and its estimation go on."""

        reason = write_error_reason(exc)
        self.failed = reason
        f = self.writer._file
        self.writer.closed = True  # no summary: it cannot be written
        with contextlib.suppress(OSError, ValueError, AttributeError):
            if self._good_bytes is not None:
                os.ftruncate(f.fileno(), self._good_bytes)
                os.fsync(f.fileno())
        with contextlib.suppress(OSError, ValueError):
            f.close()
        self.recorded = self.acknowledged
        self.durable = min(self.durable, self.acknowledged)
        name = getattr(f, "name", "the MCAP recording")
        self.on_error(
            f"# recording stopped: {name}: {reason}; the file is cut back to its last "
            f"acknowledged chunk ({self.acknowledged} samples kept); estimation goes on"
        )

    def on_sample(self, sample: Any, out: Any) -> None:
        if self.failed is not None:
            return
        try:
            self._write_sample(sample, out)
        except OSError as exc:
            self._fail(exc)

    def _write_sample(self, sample: Any, out: Any) -> None:
        board = getattr(sample, "board", None)
        now = self.clock()
        self._stamp = now
        w = self.writer
        t = sample[0]
        if board is not None:
            ex = (
                float(board.gauge1),
                float(board.gauge2),
                float(board.encoder),
                float(board.seq),
                float(sample.t_board_s),
            )
            w.write_sample(t, sample[1], sample[2], sample[3], sample[4], ex, stamp_s=now)
            self.recorded += 1
        w.write_phase(t, int(out.phase), stamp_s=now)
        if int(out.reason) == 0:  # Reason.VALID
            w.write_estimate(
                t,
                out.contact_point_m,
                out.force_n,
                out.contact_point_std_m,
                out.force_std_n,
                stamp_s=now,
            )
        else:  # the force arrow goes
            w.write_no_estimate(t, stamp_s=now)

    def on_event(self, event: Any) -> None:
        """The runner hands a released event out right after its release sample, and the
        open one at the end after the last sample: both take that sample's stamp."""
        if self.failed is not None:
            return
        t = event.release_time_s if event.release_time_s is not None else event.impact_time_s
        stamp = self._stamp if math.isfinite(self._stamp) else self.clock()
        try:
            self.writer.write_event(t, event, stamp_s=stamp)
        except OSError as exc:
            self._fail(exc)

    def flush(self, sync: bool | None = None) -> None:
        """Write the samples so far (acknowledge them), at most every ``ack_interval_s``
        unless ``sync``; fsync on the ``fsync_interval_s`` cadence or if ``sync``."""
        now = time.monotonic()
        if self.writer.closed or self.failed is not None:
            return
        try:
            due = sync or now - self._last_ack >= self.ack_interval_s
            if due and self.recorded > self.acknowledged:
                self.writer.flush()
                self.acknowledged = self.recorded
                self._good_bytes = self._position()
                self._last_ack = now
            if self.durable < self.acknowledged and (
                sync or (sync is None and now - self._last_sync >= self.fsync_interval_s)
            ):
                self.writer.flush(sync=True)
                self.durable = self.acknowledged
                self._last_sync = now
        except OSError as exc:
            self._fail(exc)

    def close(self) -> None:
        if self.failed is not None or self.writer.closed:
            return
        try:
            self.writer.close(sync=True)
        except OSError as exc:
            self._fail(exc)
            return
        self.acknowledged = self.durable = self.recorded
