"""The sensor board's line protocol (``docs/live-protocol.md``): framing, parsing, checksums.

One ASCII line per sample::

    S,<seq>,<t_us>,<gauge1>,<gauge2>,<encoder>,<theta_l_mrad>*<CC>\\n

``seq`` counts samples from 0 after each boot, ``t_us`` is the board clock [µs], ``gauge1``
and ``gauge2`` are raw readings (ADC counts or volts), ``encoder`` the motor encoder count,
``theta_l_mrad`` the lower-mandible angle [mrad] (0 without an IMU), ``CC`` two hex digits:
the XOR of every byte between the leading ``S`` and the ``*`` inclusive of the ``S``. At boot
the board sends ``B,<boot_id>*<CC>`` and restarts ``seq`` and ``t_us`` at 0. Lines starting
with ``#`` are board comments (ignored, not rejects). ``\\r\\n`` is accepted.

Host → board, one command line per sample while the host controls the motor::

    C,<seq>,<target_urad>*<CC>\n

``seq`` counts the host's commands from 0 (a jump = lost command lines), ``target_urad``
is the motor-angle target [µrad] as an integer, ``CC`` the same XOR checksum. The board
takes a command only if its checksum is right and its ``seq`` is higher than the last one
it took (:func:`parse_command`, :class:`CommandLine`).

Nothing here raises on bad input: :class:`LineFramer` cuts the byte stream into lines
(an over-long line is dropped and counted) and :func:`parse_line` returns either a
:class:`BoardSample`, a :class:`BootLine`, ``None`` for a comment, or a reject kind (str).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_LINE_BYTES = 160
N_FIELDS = 7

# reject kinds, in the order the parser checks them
GARBAGE = "garbage"  # not ASCII or not a known line type
OVERLONG = "overlong"  # no newline within MAX_LINE_BYTES
TRUNCATED = "truncated"  # no *CC checksum suffix (a partial line)
CHECKSUM = "checksum"  # checksum mismatch
FIELD_COUNT = "field_count"  # wrong number of fields
NON_NUMERIC = "non_numeric"  # a field that is not a (finite) number / seq, t_us not integers
DUPLICATE = "duplicate"  # same seq as the previous accepted sample
OUT_OF_ORDER = "out_of_order"  # seq lower than the previous accepted one, no reset
BAD_TIME = "bad_time"  # seq advanced but t_us did not
REJECT_KINDS: tuple[str, ...] = (
    GARBAGE,
    OVERLONG,
    TRUNCATED,
    CHECKSUM,
    FIELD_COUNT,
    NON_NUMERIC,
    DUPLICATE,
    OUT_OF_ORDER,
    BAD_TIME,
)


@dataclass(frozen=True)
class BoardSample:
    """One parsed sample line (board units)."""

    seq: int
    t_us: int
    gauge1: float
    gauge2: float
    encoder: int
    theta_l_mrad: float


@dataclass(frozen=True)
class BootLine:
    """``B,<boot_id>``: the board (re)started; seq and t_us restart at 0."""

    boot_id: str


def checksum(payload: bytes) -> int:
    """XOR of the payload bytes (everything before ``*``)."""
    c = 0
    for b in payload:
        c ^= b
    return c


def frame(payload: str) -> bytes:
    """A complete protocol line for ``payload`` (adds ``*CC\\n``)."""
    data = payload.encode("ascii")
    return data + b"*%02X\n" % checksum(data)


def encode_sample(
    seq: int, t_us: int, gauge1: str, gauge2: str, encoder: int, theta_l_mrad: str
) -> bytes:
    """The line of one sample; gauge and θl fields are given as text (exactly as sent)."""
    return frame(f"S,{seq},{t_us},{gauge1},{gauge2},{encoder},{theta_l_mrad}")


def encode_boot(boot_id: str) -> bytes:
    """The boot announcement line."""
    return frame(f"B,{boot_id}")


class LineFramer:
    """Cut a byte stream into lines; drop and count lines longer than ``max_bytes``."""

    def __init__(self, max_bytes: int = MAX_LINE_BYTES) -> None:
        self.max_bytes = max_bytes
        self._buf = bytearray()
        self._skipping = False
        self.overlong = 0

    def feed(self, data: bytes) -> list[bytes]:
        """Return the complete lines in ``data`` (without the newline)."""
        out: list[bytes] = []
        buf = self._buf
        start = 0
        while True:
            nl = data.find(b"\n", start)
            if nl < 0:
                if not self._skipping:
                    buf += data[start:]
                    if len(buf) > self.max_bytes:
                        buf.clear()
                        self._skipping = True
                        self.overlong += 1
                return out
            if self._skipping:
                self._skipping = False
            else:
                buf += data[start:nl]
                if len(buf) > self.max_bytes:
                    self.overlong += 1
                else:
                    out.append(bytes(buf))
            buf.clear()
            start = nl + 1


def _int(text: str) -> int | None:
    try:
        v = int(text)
    except ValueError:
        return None
    return v


def parse_line(line: bytes) -> BoardSample | BootLine | str | None:
    """Parse one line; a reject kind (``REJECT_KINDS``) on bad input, ``None`` for a comment."""
    if line.endswith(b"\r"):
        line = line[:-1]
    if not line:
        return GARBAGE
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError:
        return GARBAGE
    if text.startswith("#"):
        return None
    if not (text.startswith("S,") or text.startswith("B,")):
        return GARBAGE
    star = text.rfind("*")
    if star < 0 or len(text) - star != 3:
        return TRUNCATED
    cc = _int_hex(text[star + 1 :])
    if cc is None or cc != checksum(line[:star]):
        return CHECKSUM
    fields = text[:star].split(",")
    if fields[0] == "B":
        return BootLine(",".join(fields[1:])) if len(fields) >= 2 else FIELD_COUNT
    if len(fields) != N_FIELDS:
        return FIELD_COUNT
    seq, t_us, enc = _int(fields[1]), _int(fields[2]), _int(fields[5])
    if seq is None or t_us is None or enc is None or seq < 0 or t_us < 0:
        return NON_NUMERIC
    try:
        g1, g2, tl = float(fields[3]), float(fields[4]), float(fields[6])
    except ValueError:
        return NON_NUMERIC
    if not (math.isfinite(g1) and math.isfinite(g2) and math.isfinite(tl)):
        return NON_NUMERIC
    return BoardSample(seq, t_us, g1, g2, enc, tl)


@dataclass(frozen=True)
class CommandLine:
    """One parsed host → board command: the motor-angle target."""

    seq: int
    target_urad: int

    @property
    def target_rad(self) -> float:
        """The target [rad]."""
        return self.target_urad * 1e-6


def encode_command(seq: int, target_rad: float) -> bytes:
    """The command line for motor-angle target ``target_rad`` (rounded to 1 µrad)."""
    return frame(f"C,{seq},{round(target_rad * 1e6)}")


def parse_command(line: bytes) -> CommandLine | str:
    """Parse one host → board line: a :class:`CommandLine` or a reject kind."""
    if line.endswith(b"\r"):
        line = line[:-1]
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError:
        return GARBAGE
    if not text.startswith("C,"):
        return GARBAGE
    star = text.rfind("*")
    if star < 0 or len(text) - star != 3:
        return TRUNCATED
    cc = _int_hex(text[star + 1 :])
    if cc is None or cc != checksum(line[:star]):
        return CHECKSUM
    fields = text[:star].split(",")
    if len(fields) != 3:
        return FIELD_COUNT
    seq, target = _int(fields[1]), _int(fields[2])
    if seq is None or target is None or seq < 0:
        return NON_NUMERIC
    return CommandLine(seq, target)


def _int_hex(text: str) -> int | None:
    if len(text) != 2 or any(c not in "0123456789abcdefABCDEF" for c in text):
        return None
    return int(text, 16)
