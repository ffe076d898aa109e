"""Live stream transport: serial port → line protocol → samples; the crash-safe recorder.

``docs/live-protocol.md`` describes the protocol, the reject kinds, gap handling, resets,
reconnection and the recorder's durability. This module only moves bytes and samples
(:class:`LiveReader`, :class:`Recorder`, :func:`run_serial`); ``beaksense.runner``
runs them through the pipeline (``LiveSession``). Summary:

* every accepted sample is given to the session, which records it and feeds it to the
  streaming pipeline;
* bad lines are counted by kind (``protocol.REJECT_KINDS``) and skipped, never raised;
* a gap of k missing ``seq`` numbers (dropped samples) is *marked*: the pipeline gets k
  samples of NaN readings at interpolated times (flagged ``non_finite_input``; it holds
  the last valid reading, so its sample-count timing stays right), at most
  ``max_fill_samples``; they are not recorded;
* a reset (``B,`` line, or ``seq`` back to 0) restarts the board clock: host time continues
  as t = last t + T + t_us·1e-6;
* when the device disappears the port is reopened every ``reconnect_interval_s``.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple, Protocol

from beaksense.config import SensorConfig
from beaksense.errors import UsageError
from beaksense.io import protocol as proto
from beaksense.io.rawcsv import raw_to_si

RAW_RECORD_COLUMNS = "t,gauge1_raw,gauge2_raw,encoder_counts,theta_l,seq,t_board_s"
SI_RECORD_COLUMNS = "t,gamma1,gamma2,theta_m,theta_l,seq,t_board_s"


@dataclass
class LiveStats:
    """Counters of a live session (``rejected`` by kind)."""

    bytes_received: int = 0
    lines: int = 0
    received: int = 0
    recorded: int = 0
    acknowledged: int = 0
    durable: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(proto.REJECT_KINDS, 0))
    comments: int = 0
    boots: int = 0
    gaps: int = 0
    missing_samples: int = 0
    filled_samples: int = 0
    resets: int = 0
    connects: int = 0
    reconnects: int = 0
    events: int = 0

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["rejected_total"] = self.rejected_total
        return d


class Recorder:
    """Append-only CSV recorder that never leaves a partial line.

    Rows are buffered in memory and written with one ``os.write`` of whole lines at each
    :meth:`flush` (the live loop flushes after every read from the port, i.e. at least every
    ``read_timeout_s``); a flushed sample is *acknowledged*: it survives a crash or kill of
    this process. ``os.fsync`` runs every ``fsync_interval_s`` and at :meth:`close`; a
    synced sample is *durable*: it survives a power loss.

    ``fmt="raw"`` writes the raw CSV (``RAW_RECORD_COLUMNS``, readings as received);
    ``fmt="si"`` the log CSV (docs/log-format.md) converted with the calibration
    (``SI_RECORD_COLUMNS``).
    """

    def __init__(
        self,
        path: str | Path,
        cfg: SensorConfig,
        fmt: str = "raw",
        fsync_interval_s: float = 1.0,
        comments: tuple[str, ...] = (),
    ) -> None:
        if fmt not in ("raw", "si"):
            raise UsageError(f"recorder format {fmt!r} is not 'raw' or 'si'")
        self.fmt = fmt
        self.cal = cfg.calibration
        self.fsync_interval_s = fsync_interval_s
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
        head = "".join(f"# {c}\n" for c in comments)
        head += (RAW_RECORD_COLUMNS if fmt == "raw" else SI_RECORD_COLUMNS) + "\n"
        self._write_all(head.encode())
        os.fsync(self._fd)
        self._rows: list[str] = []
        self.recorded = self.acknowledged = self.durable = 0
        self._last_sync = time.monotonic()

    def _write_all(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]

    def add(self, t: float, s: proto.BoardSample, t_board_s: float) -> None:
        """Buffer one accepted sample."""
        tl = s.theta_l_mrad * 1e-3
        if self.fmt == "raw":
            row = (t, s.gauge1, s.gauge2, float(s.encoder), tl, float(s.seq), t_board_s)
        else:
            g1, g2, tm = raw_to_si(self.cal, s.gauge1, s.gauge2, s.encoder)
            row = (t, g1, g2, tm, tl, float(s.seq), t_board_s)
        self._rows.append(",".join(map(repr, row)) + "\n")
        self.recorded += 1

    def flush(self, sync: bool | None = None) -> None:
        """Write buffered rows (acknowledge them); fsync on the cadence or if ``sync``."""
        if self._rows:
            self._write_all("".join(self._rows).encode())
            self._rows.clear()
            self.acknowledged = self.recorded
        now = time.monotonic()
        if sync or (sync is None and now - self._last_sync >= self.fsync_interval_s):
            os.fsync(self._fd)
            self.durable = self.acknowledged
            self._last_sync = now

    def close(self) -> None:
        """Flush, fsync, close."""
        if self._fd >= 0:
            self.flush(sync=True)
            os.close(self._fd)
            self._fd = -1


class Sequencer:
    """Accept or reject parsed samples by ``seq``/``t_us``; map board time to host time."""

    def __init__(self, sample_period_s: float) -> None:
        self.T = sample_period_s
        self.last_seq: int | None = None
        self.last_t_us = 0
        self.last_t = -math.inf
        self.offset_s = 0.0
        self._boot_pending = False

    def boot(self) -> None:
        """A ``B,`` line: the next sample starts a new board epoch."""
        self._boot_pending = True

    def accept(self, s: proto.BoardSample) -> tuple[str | None, float, int, bool]:
        """Return (reject kind or None, host time [s], missing seq numbers, reset?)."""
        last = self.last_seq
        reset = False
        missing = 0
        if last is None:
            self.offset_s = 0.0
        elif self._boot_pending or (s.seq == 0 and last > 0):
            reset = True
            self.offset_s = self.last_t + self.T
            missing = 0
        elif s.seq == last:
            return proto.DUPLICATE, math.nan, 0, False
        elif s.seq < last:
            return proto.OUT_OF_ORDER, math.nan, 0, False
        elif s.t_us <= self.last_t_us:
            return proto.BAD_TIME, math.nan, 0, False
        else:
            missing = s.seq - last - 1
        t = self.offset_s + s.t_us * 1e-6
        if t <= self.last_t:  # a reset with a clock that does not start at 0
            self.offset_s += self.last_t + self.T - t
            t = self.last_t + self.T
        self._boot_pending = False
        self.last_seq, self.last_t_us, self.last_t = s.seq, s.t_us, t
        return None, t, missing, reset


class LiveSample(NamedTuple):
    """One sample for the pipeline: t, Γ1, Γ2, θm, θl in SI, and what the board sent.

    ``board`` is ``None`` for the NaN samples that mark a gap (they are not recorded).
    """

    t: float
    gamma1: float
    gamma2: float
    theta_m: float
    theta_l: float
    board: proto.BoardSample | None = None
    t_board_s: float = math.nan


class LiveReader:
    """Bytes in, samples out: framing, parsing, sequencing and gap marking, with counters.

    Parameters
    ----------
    cfg : SensorConfig
        Its ``[calibration]`` converts the raw readings, its sample period times the gaps.
    echo : callable, optional
        Receives a line per board reset.
    max_fill_samples : int
        At most this many NaN samples mark a gap.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        echo: Callable[[str], None] | None = None,
        max_fill_samples: int = 200,
    ) -> None:
        self.cal = cfg.calibration
        self.echo = echo or (lambda _s: None)
        self.stats = LiveStats()
        self.framer = proto.LineFramer()
        self.seq = Sequencer(cfg.estimator.sample_period_s)
        self.max_fill = max_fill_samples
        self._last_t = -math.inf

    def feed(self, data: bytes) -> list[LiveSample]:
        """The samples in received bytes (any chunking), in order; never raises."""
        st = self.stats
        st.bytes_received += len(data)
        before = self.framer.overlong
        lines = self.framer.feed(data)
        st.rejected[proto.OVERLONG] += self.framer.overlong - before
        out: list[LiveSample] = []
        for line in lines:
            st.lines += 1
            r = proto.parse_line(line)
            if r is None:
                st.comments += 1
            elif isinstance(r, str):
                st.rejected[r] += 1
            elif isinstance(r, proto.BootLine):
                st.boots += 1
                self.seq.boot()
            else:
                self._sample(r, out)
        return out

    def _sample(self, s: proto.BoardSample, out: list[LiveSample]) -> None:
        st = self.stats
        kind, t, missing, reset = self.seq.accept(s)
        if kind is not None:
            st.rejected[kind] += 1
            return
        if reset:
            st.resets += 1
            self.echo(f"board reset at t = {t:.3f} s (seq restarts at {s.seq})")
        if missing:
            st.gaps += 1
            st.missing_samples += missing
            k = min(missing, self.max_fill)
            t0 = self._last_t
            nan = math.nan
            for i in range(1, k + 1):
                out.append(LiveSample(t0 + (t - t0) * i / (missing + 1), nan, nan, nan, nan))
            st.filled_samples += k
        st.received += 1
        g1, g2, tm = raw_to_si(self.cal, s.gauge1, s.gauge2, s.encoder)
        self._last_t = t
        out.append(LiveSample(t, g1, g2, tm, s.theta_l_mrad * 1e-3, s, s.t_us * 1e-6))


def _f(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


class Session(Protocol):
    """What :func:`run_serial` drives (``beaksense.runner.LiveSession``)."""

    stats: LiveStats

    def echo(self, line: str) -> None:
        """Print a status line."""

    def feed(self, data: bytes) -> None:
        """Process received bytes."""

    def flush(self) -> None:
        """Acknowledge what was received."""


def run_serial(
    session: Session,
    port: str,
    baud: int = 115200,
    duration_s: float | None = None,
    exit_after_idle_s: float | None = None,
    reconnect_interval_s: float = 0.1,
    read_timeout_s: float = 0.05,
    ack_stream: IO[str] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> None:
    """Read ``port`` until ``duration_s``, ``exit_after_idle_s`` without data, or a stop.

    Reopens the port when it fails or disappears (counted in ``stats.reconnects``). With
    ``ack_stream``, prints ``ack <n>`` after each flush that acknowledged new samples. A
    session with ``tick()`` and ``outgoing()`` methods (host → board commands,
    :class:`beaksense.control.live.ControlledSession`) is ticked after every read and its
    outgoing bytes are written to the port.
    """
    import serial

    st = session.stats
    start = last_data = time.monotonic()
    ser = None
    acked = 0
    while not should_stop():
        now = time.monotonic()
        if duration_s is not None and now - start >= duration_s:
            break
        if exit_after_idle_s is not None and now - last_data >= exit_after_idle_s:
            break
        if ser is None:
            try:
                ser = serial.Serial(port, baud, timeout=read_timeout_s)
            except (serial.SerialException, OSError, ValueError):
                time.sleep(reconnect_interval_s)
                continue
            st.connects += 1
            if st.connects > 1:
                st.reconnects += 1
                session.echo(f"reconnected to {port}")
        try:
            data = ser.read(max(1, ser.in_waiting))
            if ser.in_waiting:
                data += ser.read(ser.in_waiting)
        except (serial.SerialException, OSError, TypeError):
            with contextlib.suppress(Exception):
                ser.close()
            ser = None
            session.echo(f"lost {port}; reconnecting")
            continue
        if data:
            last_data = time.monotonic()
            session.feed(data)
        tick = getattr(session, "tick", None)  # a controlling session (beaksense.control)
        if tick is not None:
            tick()
        outgoing = getattr(session, "outgoing", None)
        if outgoing is not None:
            out = outgoing()
            if out:
                try:
                    ser.write(out)
                except (serial.SerialException, OSError, TypeError):
                    session.echo(f"could not write to {port}")
        session.flush()
        if ack_stream is not None and st.acknowledged != acked:
            acked = st.acknowledged
            ack_stream.write(f"ack {acked}\n")
            ack_stream.flush()
    if ser is not None:
        ser.close()


def echo_stdout(line: str) -> None:
    """Print a status line immediately."""
    sys.stdout.write(line + "\n")
    sys.stdout.flush()
