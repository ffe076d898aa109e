"""The sensor board's line protocol (``docs/live-protocol.md``): framing, parsing, checksums.

One ASCII line per sample::

    S,<seq>,<t_us>,<gauge1>,<gauge2>,<encoder>,<theta_l_mrad>*<CCCC>

``seq`` counts samples from 0 after each boot, ``t_us`` is the board clock [µs], ``gauge1``
and ``gauge2`` are raw readings (ADC counts or volts), ``encoder`` the motor encoder count,
``theta_l_mrad`` the lower-mandible angle [mrad] (0 without an IMU). Protocol version 2 ends
the line with ``*CCCC``: four hex digits of the CRC-16/CCITT-FALSE (polynomial 0x1021,
initial value 0xFFFF) of every byte before the ``*``. Version 1 ended it with ``*CC``, the
XOR of those bytes; it is still read (the reader says so once), but its checksum cannot see
two swapped characters. At boot the board sends ``B,<boot_id>*<CCCC>`` and restarts ``seq``
and ``t_us`` at 0. Lines starting with ``#`` are board comments (ignored, not rejects).
Lines end with ``\n``, ``\r\n`` or ``\r``.

Host → board, one command line per sample while the host controls the motor::

    C,<seq>,<target_urad>*<CCCC>\n

``seq`` counts the host's commands from 0 (a jump = lost command lines), ``target_urad``
is the motor-angle target [µrad] as an integer, ``CCCC`` the version-2 CRC-16 of every byte
before the ``*`` (commands have no version 1). The board
takes a command only if its checksum is right and its ``seq`` is higher than the last one
it took (:func:`parse_command`, :class:`CommandLine`).

Nothing here raises on bad input: :class:`LineFramer` cuts the byte stream into lines
(an over-long line is dropped and counted) and :func:`parse_line` returns either a
:class:`BoardSample`, a :class:`BootLine`, ``None`` for a comment, or a reject kind (str).
"""

from __future__ import annotations

import binascii
import math
import re
from dataclasses import dataclass

MAX_LINE_BYTES = 160
N_FIELDS = 7
PROTOCOL_VERSION = 2  # what :func:`frame` writes by default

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
OUTLIER = "outlier"  # seq or t_us far from where its neighbours put it (one wild line)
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
    OUTLIER,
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
    version: int = PROTOCOL_VERSION


@dataclass(frozen=True)
class BootLine:
    """``B,<boot_id>``: the board (re)started; seq and t_us restart at 0."""

    boot_id: str
    version: int = PROTOCOL_VERSION


def checksum(payload: bytes) -> int:
    """Version-1 checksum: XOR of the payload bytes (everything before ``*``)."""
    c = 0
    for b in payload:
        c ^= b
    return c


def crc16(payload: bytes) -> int:
    """Version-2 checksum: CRC-16/CCITT-FALSE of the payload (``binascii.crc_hqx`` from
    0xFFFF; ``crc16(b"123456789") == 0x29B1``)."""
    return binascii.crc_hqx(payload, 0xFFFF)


def frame(payload: str, version: int = PROTOCOL_VERSION) -> bytes:
    """A complete protocol line for ``payload``: ``*CCCC\\n`` (version 2) or ``*CC\\n`` (1)."""
    data = payload.encode("ascii")
    if version == 1:
        return data + b"*%02X\n" % checksum(data)
    return data + b"*%04X\n" % crc16(data)


def encode_sample(
    seq: int,
    t_us: int,
    gauge1: str,
    gauge2: str,
    encoder: int,
    theta_l_mrad: str,
    version: int = PROTOCOL_VERSION,
) -> bytes:
    """The line of one sample; gauge and θl fields are given as text (exactly as sent)."""
    return frame(f"S,{seq},{t_us},{gauge1},{gauge2},{encoder},{theta_l_mrad}", version)


def encode_boot(boot_id: str, version: int = PROTOCOL_VERSION) -> bytes:
    """The boot announcement line."""
    return frame(f"B,{boot_id}", version)


class LineFramer:
    """Cut a byte stream into lines at ``\\n``, ``\\r\\n`` or ``\\r``; drop and count lines
    longer than ``max_bytes``. Empty lines (the ``\\n`` of ``\\r\\n``) are not returned."""

    def __init__(self, max_bytes: int = MAX_LINE_BYTES) -> None:
        self.max_bytes = max_bytes
        self._buf = bytearray()
        self._skipping = False
        self.overlong = 0

    def feed(self, data: bytes) -> list[bytes]:
        """Return the complete lines in ``data`` (without the line ending)."""
        if b"\r" in data:
            data = data.replace(b"\r", b"\n")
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
                elif buf:
                    out.append(bytes(buf))
            buf.clear()
            start = nl + 1


_INT = re.compile(r"-?[0-9]{1,19}")
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]{1,3})?")


def _int(text: str) -> int | None:
    """An ASCII decimal integer (no sign but ``-``, no ``_``, no blanks), else None."""
    return int(text) if _INT.fullmatch(text) else None


def _number(text: str) -> float | None:
    """An ASCII decimal number with optional exponent (no ``nan``/``inf``/``_``), else None."""
    return float(text) if _NUMBER.fullmatch(text) else None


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
    digits = len(text) - star - 1
    if star < 0 or digits not in (2, 4):
        return TRUNCATED
    cc = _int_hex(text[star + 1 :])
    if digits == 4:
        version = 2
        ok = cc is not None and cc == crc16(line[:star])
    else:
        version = 1
        ok = cc is not None and cc == checksum(line[:star])
    if not ok:
        return CHECKSUM
    fields = text[:star].split(",")
    if fields[0] == "B":
        return BootLine(",".join(fields[1:]), version) if len(fields) >= 2 else FIELD_COUNT
    if len(fields) != N_FIELDS:
        return FIELD_COUNT
    seq, t_us, enc = _int(fields[1]), _int(fields[2]), _int(fields[5])
    if seq is None or t_us is None or enc is None or seq < 0 or t_us < 0:
        return NON_NUMERIC
    g1, g2, tl = _number(fields[3]), _number(fields[4]), _number(fields[6])
    if g1 is None or g2 is None or tl is None:
        return NON_NUMERIC
    if not (math.isfinite(g1) and math.isfinite(g2) and math.isfinite(tl)):
        return NON_NUMERIC
    return BoardSample(seq, t_us, g1, g2, enc, tl, version)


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
    """The command line for motor-angle target ``target_rad`` (rounded to 1 µrad), CRC-16."""
    return frame(f"C,{seq},{round(target_rad * 1e6)}", 2)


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
    if star < 0 or len(text) - star != 5:
        return TRUNCATED
    cc = _int_hex(text[star + 1 :])
    if cc is None or cc != crc16(line[:star]):
        return CHECKSUM
    fields = text[:star].split(",")
    if len(fields) != 3:
        return FIELD_COUNT
    seq, target = _int(fields[1]), _int(fields[2])
    if seq is None or target is None or seq < 0:
        return NON_NUMERIC
    return CommandLine(seq, target)


def _int_hex(text: str) -> int | None:
    if len(text) not in (2, 4) or any(c not in "0123456789abcdefABCDEF" for c in text):
        return None
    return int(text, 16)
