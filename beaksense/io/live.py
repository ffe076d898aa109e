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
* host time is rebuilt from ``seq`` and ``t_us`` together (:class:`Sequencer`, from
  :mod:`beaksense.io.sequencer`, re-exported here): counters unwrapped by their widths
  (declared in the board's header, else inferred at the wrap), a board clock that steps
  while ``seq`` counts on dated by ``seq`` and counted (``clock_steps``), so no later
  sample moves;
* after the checksum, a line with a value its board cannot send (``protocol.implausible``)
  or a weaker checksum than its board speaks (``downgrade``) is rejected;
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
from beaksense.io.logs import write_csv_sidecar
from beaksense.io.output import open_locked, write_error_reason
from beaksense.io.rawcsv import raw_to_si
from beaksense.io.sequencer import CLOCK_MODULUS_US as CLOCK_MODULUS_US
from beaksense.io.sequencer import DEFAULT_CLOCK_BITS as DEFAULT_CLOCK_BITS
from beaksense.io.sequencer import Accepted, Rejected, Sequencer

RAW_RECORD_COLUMNS = "t,gauge1_raw,gauge2_raw,encoder_counts,theta_l,seq,t_board_s,t_host_unix_s"
SI_RECORD_COLUMNS = "t,gamma1,gamma2,theta_m,theta_l,seq,t_board_s,t_host_unix_s"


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
    v1_lines: int = 0
    v2_lines: int = 0
    clock_steps: int = 0
    open_failures: int = 0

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
        force: bool = False,
        on_error: Callable[[str], None] | None = None,
    ) -> None:

        if fmt not in ("raw", "si"):
            raise UsageError(f"recorder format {fmt!r} is not 'raw' or 'si'")
        self.path = Path(path)
        self.fmt = fmt
        self.cal = cfg.calibration
        self.fsync_interval_s = fsync_interval_s
        self.on_error = on_error or (lambda line: print(line, file=sys.stderr, flush=True))
        #: The recorder stopped after a write error (the disk is full); see :meth:`_write_all`.
        self.failed: str | None = None
        self._written = 0  # bytes of whole lines in the file
        self._fd = open_locked(self.path, force)
        columns = RAW_RECORD_COLUMNS if fmt == "raw" else SI_RECORD_COLUMNS
        self._sidecar = (self.path, columns.split(","), cfg, comments)  # config, comments
        write_csv_sidecar(*self._sidecar, complete=False)
        head = columns + "\n"
        self._rows: list[str] = []
        self.recorded = self.acknowledged = self.durable = 0
        self._write_all(head.encode())
        if self.failed is None:
            os.fsync(self._fd)
        self._last_sync = time.monotonic()

    def _write_all(self, data: bytes) -> bool:
        """Append whole lines; on a write error (a full disk) cut the file back to its last
        whole line, say so once, and stop recording. Returns True if all was written."""
        if self.failed is not None:
            return False
        view = memoryview(data)
        try:
            while view:
                n = self._os_write(self._fd, view)
                view = view[n:]
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, self._written)
            reason = write_error_reason(exc)
            self.failed = reason
            self.on_error(
                f"# recording stopped: {self.path}: {reason}; the file is cut back to its "
                f"last whole line ({self.acknowledged} samples kept); estimation goes on"
            )
            return False
        self._written += len(data)
        return True

    #: ``os.write``, replaceable to simulate a full disk in tests.
    _os_write = staticmethod(os.write)

    def add(
        self, t: float, s: proto.BoardSample, t_board_s: float, t_host_s: float | None = None
    ) -> None:
        """Buffer one accepted sample (nothing once the recorder has stopped on an error).

        ``t_host_s`` is the host's clock (UNIX time [s]) when the sample arrived (default:
        now); it is recorded beside the board's time, so a recording can be aligned with
        other logs of the robot.
        """
        if self.failed is not None:
            return
        host = time.time() if t_host_s is None else t_host_s
        tl = s.theta_l_mrad * 1e-3
        if self.fmt == "raw":
            row = (t, s.gauge1, s.gauge2, float(s.encoder), tl, float(s.seq), t_board_s, host)
        else:
            g1, g2, tm = raw_to_si(self.cal, s.gauge1, s.gauge2, s.encoder)
            row = (t, g1, g2, tm, tl, float(s.seq), t_board_s, host)
        self._rows.append(",".join(map(repr, row)) + "\n")
        self.recorded += 1

    def flush(self, sync: bool | None = None) -> None:
        """Write buffered rows (acknowledge them); fsync on the cadence or if ``sync``."""
        if self._rows:
            ok = self._write_all("".join(self._rows).encode())
            self._rows.clear()
            if ok:
                self.acknowledged = self.recorded
            else:
                self.recorded = self.acknowledged
        if self.failed is not None:
            return
        now = time.monotonic()
        if sync or (sync is None and now - self._last_sync >= self.fsync_interval_s):
            try:
                os.fsync(self._fd)
            except OSError as exc:
                self.failed = exc.strerror or str(exc)
                self.on_error(f"# recording stopped: {self.path}: fsync failed ({self.failed})")
                return
            self.durable = self.acknowledged
            self._last_sync = now

    def close(self) -> None:
        """Flush, fsync, close (and release the lock)."""
        if self._fd >= 0:
            self.flush(sync=True)
            os.close(self._fd)
            self._fd = -1
            write_csv_sidecar(*self._sidecar)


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
        #: What the board's last header declared (counter widths, reading span).
        self.declarations = proto.NO_DECLARATIONS
        #: The strongest protocol version the board spoke since its last header.
        self.version = 1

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
                self.declarations = r.declarations
                self.seq.declare(r.declarations)
                self.version = r.version
            else:
                self._sample(r, out)
        return out

    def _sample(self, s: proto.BoardSample, out: list[LiveSample]) -> None:
        st = self.stats
        if s.version < self.version:  # a weaker checksum than this board's: not its line
            st.rejected[proto.DOWNGRADE] += 1
            return
        self.version = s.version
        if proto.implausible(s, self.declarations):
            st.rejected[proto.IMPLAUSIBLE] += 1
            return
        if s.version < 3:
            self._notice_old(s.version)
        for decision in self.seq.accept(s):
            self._decided(decision, out)

    def _notice_old(self, version: int) -> None:
        st = self.stats
        if version == 1:
            st.v1_lines += 1
            if st.v1_lines == 1:
                self.echo(
                    "notice: the board sends protocol v1 (XOR checksum, blind to swapped "
                    "characters); v3 ends lines with a CRC-32 (docs/live-protocol.md)"
                )
        else:
            st.v2_lines += 1
            if st.v2_lines == 1:
                self.echo(
                    "notice: the board sends protocol v2 (CRC-16: a line whose digits match "
                    "another's CRC-16 passes); v3 ends lines with a CRC-32 "
                    "(docs/live-protocol.md)"
                )

    def _decided(self, d: Accepted | Rejected, out: list[LiveSample]) -> None:
        st = self.stats
        if isinstance(d, Rejected):
            st.rejected[d.kind] += 1
            return
        s, t, missing = d.sample, d.t, d.missing
        if d.reset:
            st.resets += 1
            self.echo(f"board reset at t = {t:.3f} s (seq restarts at {s.seq})")
        if d.clock_step_s:
            st.clock_steps += 1
            self.echo(
                f"warning: the board clock stepped by {d.clock_step_s:+.4f} s at t = {t:.3f} s "
                f"while seq counted on; dated by seq (later samples keep their times)"
            )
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
        out.append(LiveSample(t, g1, g2, tm, s.theta_l_mrad * 1e-3, s, d.t_board_s))

    def finish(self) -> list[LiveSample]:
        """End of stream: judge a line still held (it can only be rejected); no samples."""
        out: list[LiveSample] = []
        for d in self.seq.finish():
            self._decided(d, out)
        return out

    def status_line(self) -> str:
        """One line of counters for a running session."""
        st = self.stats
        rej = ", ".join(f"{k} {v}" for k, v in st.rejected.items() if v)
        return (
            f"# status: {st.received} samples, {st.rejected_total} rejected"
            + (f" ({rej})" if rej else "")
            + f", {st.gaps} gap(s) / {st.missing_samples} missing, {st.resets} reset(s)"
            + (f", {st.clock_steps} clock step(s)" if st.clock_steps else "")
        )


def _f(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


class Session(Protocol):
    """What :func:`run_serial` drives (``beaksense.runner.LiveSession``)."""

    @property
    def stats(self) -> LiveStats:
        """The link's counters (read only)."""

    def echo(self, line: str) -> None:
        """Print a status line."""

    def feed(self, data: bytes) -> None:
        """Process received bytes."""

    def flush(self) -> None:
        """Acknowledge what was received."""


def open_port(port: str, baud: int, read_timeout_s: float) -> Any:
    """Open ``port`` for this process alone (``exclusive``: a second reader is refused
    instead of silently taking half of the lines)."""
    import serial

    return serial.Serial(port, baud, timeout=read_timeout_s, exclusive=True)


def _open_error(port: str, exc: BaseException) -> str:
    text = str(exc)
    if "exclusive" in text.lower() or "lock" in text.lower():
        return f"{port} is in use by another reader (this reader needs it alone)"
    return f"cannot open {port}: {text or type(exc).__name__}"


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
    status_interval_s: float = 1.0,
) -> None:
    """Read ``port`` until ``duration_s``, ``exit_after_idle_s`` without data, or a stop.

    Reopens the port when it fails or disappears (counted in ``stats.reconnects``). A port
    that cannot be opened is reported at once, then a countdown line at most every
    ``status_interval_s`` while retrying. While data flows, a status line (counters of
    rejects, gaps and resets) is echoed at most every ``status_interval_s`` when one of them
    changed. With ``ack_stream``, prints ``ack <n>`` after each flush that acknowledged new
    samples.
    A session with ``tick()`` and ``outgoing()`` methods (host → board commands,
    :class:`beaksense.control.live.ControlledSession`) is ticked after every read and its
    outgoing bytes are written to the port.
    """
    from beaksense.extras import require

    serial = require("serial", "reading a serial port")

    st = session.stats
    start = last_data = time.monotonic()
    ser = None
    acked = 0
    last_status = last_wait_note = -math.inf
    status_key: tuple[int, ...] = (0, 0, 0, 0)
    waiting_since: float | None = None
    while not should_stop():
        now = time.monotonic()
        if duration_s is not None and now - start >= duration_s:
            break
        if exit_after_idle_s is not None and now - last_data >= exit_after_idle_s:
            if waiting_since is not None:
                session.echo(f"# gave up on {port} after {now - waiting_since:.1f} s")
            break
        if ser is None:
            try:
                ser = open_port(port, baud, read_timeout_s)
            except (serial.SerialException, OSError, ValueError) as exc:
                st.open_failures += 1
                if waiting_since is None:
                    waiting_since = now
                if now - last_wait_note >= status_interval_s:
                    last_wait_note = now
                    left = (
                        f"; giving up in {exit_after_idle_s - (now - last_data):.0f} s"
                        if exit_after_idle_s is not None
                        else ""
                    )
                    session.echo(
                        f"# {_open_error(port, exc)}; retrying every "
                        f"{reconnect_interval_s:g} s (waiting {now - waiting_since:.0f} s{left})"
                    )
                time.sleep(reconnect_interval_s)
                continue
            waiting_since = None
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
        key = (st.rejected_total, st.gaps, st.resets, st.clock_steps)
        if key != status_key and time.monotonic() - last_status >= status_interval_s:
            status_key, last_status = key, time.monotonic()
            status = getattr(session, "status_line", None)
            if status is not None:
                session.echo(status())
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
