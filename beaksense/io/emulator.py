"""Sensor-board emulator: plays a recording through a pseudo-terminal at real speed.

The emulator opens a pty (``os.openpty``), points a symlink ``link`` at its slave so a
reader can open a stable path, waits until a reader has opened it (the master stops
reporting ``POLLHUP``), then writes one protocol line per sample at ``sample_period /
speed``. It can inject every fault the live reader must survive (``FAULT_KINDS``); for a
``disconnect`` it closes the pty, removes the link, and after ``down_s`` opens a new pty
under the same link (the device "disappears and comes back").

Its :class:`EmulatorReport` says what was sent: good samples (with their fields, to compare
with the recorder's file), injected bad lines by the reject kind the reader must count,
and the ``seq`` numbers that never arrive as good samples (``expected_missing``).
"""

from __future__ import annotations

import contextlib
import os
import random
import select
import tempfile
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from beaksense.config import SensorConfig
from beaksense.errors import DeviceTimeoutError, UsageError
from beaksense.io import protocol as proto
from beaksense.io.rawcsv import raw_to_si, si_to_raw
from beaksense.recording import Recording

FAULT_KINDS: tuple[str, ...] = (
    "garbage",
    "partial",
    "overlong",
    "field_count",
    "non_numeric",
    "checksum",
    "duplicate",
    "out_of_order",
    "bad_time",
    "gap",
    "reset",
    "disconnect",
)
# the reject kind the reader must count for each injected bad line
REJECT_OF_FAULT: dict[str, str] = {
    "garbage": proto.GARBAGE,
    "partial": proto.TRUNCATED,
    "overlong": proto.OVERLONG,
    "field_count": proto.FIELD_COUNT,
    "non_numeric": proto.NON_NUMERIC,
    "checksum": proto.CHECKSUM,
    "duplicate": proto.DUPLICATE,
    "out_of_order": proto.OUT_OF_ORDER,
    "bad_time": proto.BAD_TIME,
}


@dataclass
class EmulatorReport:
    """What the emulator sent."""

    sent_good: int = 0
    good: list[tuple[int, int, float, float, int, float]] = field(default_factory=list)
    injected: dict[str, int] = field(default_factory=dict)
    expected_rejects: dict[str, int] = field(default_factory=dict)
    expected_missing: int = 0
    resets: int = 0
    disconnects: int = 0
    bytes_sent: int = 0

    def to_json(self) -> dict:
        return {
            "sent_good": self.sent_good,
            "injected": self.injected,
            "expected_rejects": self.expected_rejects,
            "expected_missing": self.expected_missing,
            "resets": self.resets,
            "disconnects": self.disconnects,
            "bytes_sent": self.bytes_sent,
        }


def board_fields(
    cfg: SensorConfig, rec: Recording, adc: bool = False
) -> list[tuple[str, str, int, str]]:
    """(gauge1, gauge2, encoder, theta_l_mrad) text fields per sample of a recording.

    Gauges are the inverse calibration (rounded to integer counts with ``adc``), the encoder
    is rounded to whole counts, θl is in mrad.
    """
    cal = cfg.calibration
    out = []
    for g1, g2, tm, tl in zip(
        rec.gamma1.tolist(),
        rec.gamma2.tolist(),
        rec.theta_m.tolist(),
        rec.theta_l.tolist(),
        strict=True,
    ):
        r1, r2, counts = si_to_raw(cal, g1, g2, tm)
        f1 = str(round(r1)) if adc else repr(r1)
        f2 = str(round(r2)) if adc else repr(r2)
        out.append((f1, f2, round(counts), repr(tl * 1e3)))
    return out


def board_samples(cfg: SensorConfig, rec: Recording, adc: bool = False) -> list[list[float]]:
    """The columns ``t, gamma1, gamma2, theta_m, theta_l`` of what the board sends.

    Each sample is encoded as :func:`board_fields` does (encoder whole counts, gauges as
    counts with ``adc``, θl as text in mrad), then decoded as a reader of the line does
    (``raw_to_si`` with the same calibration): the values ``live`` sees, which differ from
    ``rec`` by the board's quantisation. ``t`` is the recording's time.
    """
    cal = cfg.calibration
    cols: list[list[float]] = [rec.t.tolist(), [], [], [], []]
    for f1, f2, enc, tl in board_fields(cfg, rec, adc):
        g1, g2, tm = raw_to_si(cal, float(f1), float(f2), enc)
        cols[1].append(g1)
        cols[2].append(g2)
        cols[3].append(tm)
        cols[4].append(float(tl) * 1e-3)
    return cols


def _is_pty_link(path: Path) -> bool:
    """True if ``path`` is a symbolic link to a pseudo-terminal (live or gone)."""
    if not path.is_symlink():
        return False
    target = os.readlink(path)
    return target.startswith("/dev/pts/") or target.startswith("/dev/ttys")


def check_pty_link(link: str | Path) -> None:
    """Refuse a ``--pty`` path that exists and is not a link to a pseudo-terminal.

    Raises
    ------
    UsageError
        The path is a file, a directory or a link to something else (it is never
        replaced), or its directory does not exist.
    """
    p = Path(link)
    if (p.exists() or p.is_symlink()) and not _is_pty_link(p):
        raise UsageError(
            f"--pty {p}: exists and is not a pseudo-terminal link; give a new path "
            "(it is never replaced)"
        )
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"--pty {p}: directory {parent} does not exist")


#: Width of the emulated board's microsecond clock [bits] (it wraps after 71.6 min).
CLOCK_BITS = 32

#: After the host opens the pty, wait this long before the first line [s]: the host's serial
#: library flushes its input once the port is open and configured.
READER_SETTLE_S = 0.25
#: A write to the pty that makes no progress for this long [s] means the reader is gone.
WRITE_STUCK_S = 5.0


class PtyDevice:
    """A pty whose slave is reachable at a stable symlink.

    The link is made under a unique temporary name and renamed into place; it replaces
    only an earlier pty link (:func:`check_pty_link`), and :meth:`close` removes it only if
    it still points to this device's pty.
    """

    def __init__(self, link: str | Path) -> None:
        self.link = Path(link)
        self.master = -1
        self.open()

    def open(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        name = os.ttyname(slave)
        os.close(slave)
        self.master = master
        check_pty_link(self.link)
        directory = self.link.parent if str(self.link.parent) else Path(".")
        tmp = Path(tempfile.mktemp(prefix=f".{self.link.name}.", suffix=".lnk", dir=directory))
        os.symlink(name, tmp)  # fails if the (random) name was taken meanwhile
        os.replace(tmp, self.link)
        self.target = name

    def wait_for_reader(self, timeout_s: float) -> bool:
        """Block until the slave is opened (no POLLHUP on the master) or the timeout, then
        :data:`READER_SETTLE_S` more: a serial library flushes its input buffer just after
        it opens the port (pyserial does), which would drop the first lines on a loaded
        machine."""
        poller = select.poll()
        poller.register(self.master, select.POLLOUT)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            events = poller.poll(0)
            if events and not events[0][1] & select.POLLHUP:
                time.sleep(READER_SETTLE_S)
                return True
            time.sleep(0.01)
        return False

    def write(self, data: bytes, stuck_s: float = WRITE_STUCK_S) -> None:
        """Write all of ``data``, waiting while the pty's buffer is full.

        Raises
        ------
        DeviceTimeoutError
            Nothing could be written for ``stuck_s`` seconds: the reader has stopped
            reading (or went away), so the board ends instead of waiting for ever.
        """
        view = memoryview(data)
        since = None
        while view:
            try:
                n = os.write(self.master, view)
            except BlockingIOError:
                now = time.monotonic()
                if since is None:
                    since = now
                elif now - since > stuck_s:
                    raise DeviceTimeoutError(
                        f"{self.link}: the reader stopped reading ({len(view)} bytes unsent "
                        f"for {stuck_s:g} s)"
                    ) from None
                time.sleep(0.001)
                continue
            since = None
            view = view[n:]

    def close(self) -> None:
        if self.master >= 0:
            os.close(self.master)
            self.master = -1
        with contextlib.suppress(OSError):
            if os.readlink(self.link) == getattr(self, "target", None):
                self.link.unlink()


def _fault_schedule(n: int, faults: list[str], seed: int) -> dict[int, str]:
    """Sample index → fault, spread over the stream (one fault per slot, seeded)."""
    if not faults:
        return {}
    rng = random.Random(seed)
    lo, hi = min(20, n // 4), n - 5
    slots = sorted(rng.sample(range(lo, hi), len(faults)))
    return dict(zip(slots, rng.sample(faults, len(faults)), strict=True))


def emulate(
    cfg: SensorConfig,
    rec: Recording,
    link: str | Path,
    faults: list[str] | None = None,
    speed: float = 1.0,
    seed: int = 0,
    adc: bool = False,
    connect_timeout_s: float = 30.0,
    down_s: float = 0.5,
    drain_s: float = 0.5,
    ready_file: str | Path | None = None,
    version: int = proto.PROTOCOL_VERSION,
    on_sent: Callable[[int], None] | None = None,
    seq_bits: int = 32,
) -> EmulatorReport:
    """Play ``rec`` through a pty at ``link``; inject ``faults`` (each once); report.

    The board speaks protocol ``version`` (3: CRC-32, 2: CRC-16, 1: XOR). It starts with
    its header line (``B,emulator-<seed>,seq_bits=<seq_bits>,t_bits=32``, sent again at a
    ``reset`` fault); its ``seq`` counter is ``seq_bits`` wide (it wraps to 0 after
    2^seq_bits − 1), its clock 32 bits. ``on_sent(i)`` is called after sample ``i`` of
    ``rec`` went out as a good line (e.g. to show what is sent in a live view).
    """
    if not proto.SEQ_BITS_RANGE[0] <= seq_bits <= proto.SEQ_BITS_RANGE[1]:
        raise UsageError(f"seq_bits {seq_bits} is not in [8, 64]")
    faults = list(faults or [])
    unknown = [f for f in faults if f not in FAULT_KINDS]
    if unknown:
        raise UsageError(f"unknown fault(s) {unknown}; known: {', '.join(FAULT_KINDS)}")
    fields = board_fields(cfg, rec, adc)
    n = len(fields)
    T = cfg.estimator.sample_period_s / speed
    plan = _fault_schedule(n, faults, seed)
    rng = random.Random(seed + 1)
    rep = EmulatorReport(injected=dict.fromkeys(faults, 0))
    dev = PtyDevice(link)
    if ready_file is not None:
        Path(ready_file).write_text(str(os.readlink(link)) + "\n")
    if not dev.wait_for_reader(connect_timeout_s):
        dev.close()
        raise DeviceTimeoutError(f"no reader opened {link} within {connect_timeout_s} s")

    header = proto.encode_boot(
        f"emulator-{seed}", version, proto.Declarations(seq_bits, CLOCK_BITS)
    )
    seq_mask, clock_mask = (1 << seq_bits) - 1, (1 << CLOCK_BITS) - 1

    def encode(seq_n: int, t_us_n: int, f1: str, f2: str, enc: int, tl: str) -> bytes:
        """A sample line with the counters wrapped at their widths, as a board's are."""
        return proto.encode_sample(seq_n & seq_mask, t_us_n & clock_mask, f1, f2, enc, tl, version)

    seq = 0
    epoch_t0 = float(rec.t[0])
    held: bytes | None = None
    last_line = b""
    last_t_us = 0
    start = time.monotonic()

    def send(data: bytes) -> None:
        dev.write(data)
        rep.bytes_sent += len(data)

    def reject(kind: str) -> None:
        r = REJECT_OF_FAULT.get(kind)
        if r is not None:
            rep.expected_rejects[r] = rep.expected_rejects.get(r, 0) + 1

    send(header)
    i = 0
    while i < n:
        delay = start + i * T - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        fault = plan.get(i)
        if fault == "gap" and i + 4 < n:  # three samples dropped by the board
            rep.injected[fault] = rep.injected.get(fault, 0) + 1
            rep.expected_missing += 3
            seq += 3
            i += 3
            fault = None
        t_us = round((float(rec.t[i]) - epoch_t0) * 1e6)
        f1, f2, enc, tl = fields[i]
        line = encode(seq, t_us, f1, f2, enc, tl)
        skip_this = False
        if fault is not None:
            rep.injected[fault] = rep.injected.get(fault, 0) + 1
            if fault != "out_of_order":  # its bad line is the late one, sent later
                reject(fault)
        if fault == "garbage":
            junk = bytes(rng.randrange(0x80, 0x100) for _ in range(rng.randrange(3, 40)))
            send(junk + b"\n")
        elif fault == "partial":
            send(line[: len(line) // 2] + b"\n")  # the rest of the line is lost
            rep.expected_missing += 1
            skip_this = True
        elif fault == "overlong":
            send(b"S," + b"1234567890," * 30 + b"\n")
        elif fault == "field_count":
            send(proto.frame(f"S,{seq & seq_mask},{t_us},{f1},{f2}", version))
        elif fault == "non_numeric":
            send(proto.frame(f"S,{seq & seq_mask},{t_us},{f1},abc,{enc},{tl}", version))
        elif fault == "checksum":  # the last two checksum digits changed
            send(line[:-3] + (b"11" if line.endswith(b"00\n") else b"00") + b"\n")
        elif fault == "duplicate":
            send(last_line)
        elif fault == "bad_time":
            send(encode(seq, last_t_us, f1, f2, enc, tl))
            seq += 1  # this seq number never arrives as a good sample
            rep.expected_missing += 1
        elif fault == "out_of_order":
            held = line  # sent after the next sample; rejected, so never a good one
            rep.expected_missing += 1
            skip_this = True
        elif fault == "reset":
            send(header)
            seq = 0
            epoch_t0 = float(rec.t[i])
            t_us = 0
            rep.resets += 1
        elif fault == "disconnect":
            time.sleep(drain_s)
            dev.close()
            time.sleep(down_s)
            dev.open()
            if not dev.wait_for_reader(connect_timeout_s):
                dev.close()
                raise DeviceTimeoutError(f"the reader did not come back to {link}")
            rep.disconnects += 1
            start = time.monotonic() - i * T
        if not skip_this:
            line = encode(seq, t_us, f1, f2, enc, tl)
            send(line)
            rep.good.append((seq & seq_mask, t_us, float(f1), float(f2), enc, float(tl)))
            rep.sent_good += 1
            last_line, last_t_us = line, t_us
            if on_sent is not None:
                on_sent(i)
            if held is not None and fault != "out_of_order":
                send(held)
                reject("out_of_order")
                held = None
        seq += 1
        i += 1
    time.sleep(drain_s)
    dev.close()
    return rep
