"""The sensor board's line protocol (``docs/live-protocol.md``): framing, parsing, checksums.

One ASCII line per sample::

    S,<seq>,<t_us>,<gauge1>,<gauge2>,<encoder>,<theta_l_mrad>*<CCCCCCCC>

``seq`` counts samples from 0 after each boot, ``t_us`` is the board clock [µs], ``gauge1``
and ``gauge2`` are raw readings (ADC counts or volts), ``encoder`` the motor encoder count,
``theta_l_mrad`` the lower-mandible angle [mrad] (0 without an IMU). The checksum suffix
tells the version: protocol version 3 ends the line with ``*CCCCCCCC``, eight hex digits of
the CRC-32 (ISO-HDLC, as ``zlib.crc32``; ``crc32(b"123456789") == 0xCBF43926``) of every
byte before the ``*``. Version 2 ended it with ``*CCCC``, the CRC-16/CCITT-FALSE
(polynomial 0x1021, initial value 0xFFFF); version 1 with ``*CC``, the XOR of those bytes.
Both are still read (the reader says so once): the XOR cannot see two swapped characters,
and a line whose digits were chosen to match the CRC-16 of another passes version 2.

At boot the board sends its header, ``B,<boot_id>[,<key>=<value>...]*<CRC>``, and restarts
``seq`` and ``t_us`` at 0. The optional declarations (:class:`Declarations`) say how wide
its counters are (``seq_bits``, ``t_bits``) and the span of its raw gauge readings
(``gauge_min``, ``gauge_max``). Lines starting with ``#`` are board comments (ignored, not
rejects). Lines end with ``\n``, ``\r\n`` or ``\r``.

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
:func:`implausible` is the check after the checksum: a value no board that declared its
ranges can send.
"""

from __future__ import annotations

import binascii
import math
import re
import zlib
from dataclasses import dataclass, field

MAX_LINE_BYTES = 160
N_FIELDS = 7
PROTOCOL_VERSION = 3  # what :func:`frame` writes by default
CHECKSUM_DIGITS: dict[int, int] = {1: 2, 2: 4, 3: 8}  # version → hex digits after ``*``
SEQ_BITS_RANGE = (8, 64)  # the widths a board may declare for ``seq``
T_BITS_RANGE = (16, 64)  # the widths a board may declare for ``t_us``
THETA_L_LIMIT_MRAD = 1000.0 * math.pi  # an angle beyond ±π rad is no mandible angle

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
IMPLAUSIBLE = "implausible"  # a value outside what the board declared (or can send)
DOWNGRADE = "downgrade"  # a v1/v2 line from a board that speaks v3 since its boot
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
    IMPLAUSIBLE,
    DOWNGRADE,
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
class Declarations:
    """What a board declares in its header (``B,`` line): counter widths, reading span.

    ``None`` means not declared: ``seq`` then wraps where its own bit length says (a
    counter at 2¹²−1 that goes on at 0 is a 12-bit counter, if ``t_us`` agrees), ``t_us``
    at 2³², and the readings are not range-checked.

    Attributes
    ----------
    seq_bits : int or None
        Width of the ``seq`` counter, 8…64 bits: it wraps from 2^seq_bits − 1 to 0.
    t_bits : int or None
        Width of the ``t_us`` clock, 16…64 bits.
    gauge_min, gauge_max : float or None
        The span of the raw gauge readings (e.g. 0 and 4095 for a 12-bit ADC); a reading
        outside it is no reading of this board.
    """

    seq_bits: int | None = None
    t_bits: int | None = None
    gauge_min: float | None = None
    gauge_max: float | None = None

    def fields(self) -> list[str]:
        """The ``key=value`` fields of a header line (the declared ones only)."""
        out = []
        for key in ("seq_bits", "t_bits", "gauge_min", "gauge_max"):
            value = getattr(self, key)
            if value is not None:
                out.append(f"{key}={value!r}" if isinstance(value, float) else f"{key}={value}")
        return out


NO_DECLARATIONS = Declarations()


@dataclass(frozen=True)
class BootLine:
    """``B,<boot_id>[,key=value...]``: the board (re)started; seq and t_us restart at 0."""

    boot_id: str
    version: int = PROTOCOL_VERSION
    declarations: Declarations = field(default_factory=Declarations)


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


def crc32(payload: bytes) -> int:
    """Version-3 checksum: CRC-32 (ISO-HDLC, ``zlib.crc32``) of the payload
    (``crc32(b"123456789") == 0xCBF43926``)."""
    return zlib.crc32(payload) & 0xFFFFFFFF


def line_checksum(payload: bytes, version: int) -> int:
    """The checksum of ``payload`` under protocol ``version`` (1, 2 or 3)."""
    if version == 1:
        return checksum(payload)
    if version == 2:
        return crc16(payload)
    return crc32(payload)


def frame(payload: str, version: int = PROTOCOL_VERSION) -> bytes:
    """A complete protocol line for ``payload``: ``*CCCCCCCC\\n`` (version 3), ``*CCCC\\n``
    (2) or ``*CC\\n`` (1)."""
    if version not in CHECKSUM_DIGITS:
        raise ValueError(f"protocol version {version} is not 1, 2 or 3")
    data = payload.encode("ascii")
    digits = CHECKSUM_DIGITS[version]
    return data + b"*%0*X\n" % (digits, line_checksum(data, version))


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


def encode_boot(
    boot_id: str,
    version: int = PROTOCOL_VERSION,
    declarations: Declarations = NO_DECLARATIONS,
) -> bytes:
    """The boot announcement (header) line, with the board's declarations."""
    return frame(",".join(["B", boot_id, *declarations.fields()]), version)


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


_INT = re.compile(r"-?[0-9]{1,20}")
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
    version = _VERSION_OF_DIGITS.get(digits)
    if star < 0 or version is None:
        return TRUNCATED
    cc = _int_hex(text[star + 1 :])
    if cc is None or cc != line_checksum(line[:star], version):
        return CHECKSUM
    fields = text[:star].split(",")
    if fields[0] == "B":
        return _boot_line(fields[1:], version)
    if len(fields) != N_FIELDS:
        return FIELD_COUNT
    seq, t_us, enc = _int(fields[1]), _int(fields[2]), _int(fields[5])
    if seq is None or t_us is None or enc is None or seq < 0 or t_us < 0:
        return NON_NUMERIC
    if seq >= 1 << 64 or t_us >= 1 << 64:
        return IMPLAUSIBLE
    g1, g2, tl = _number(fields[3]), _number(fields[4]), _number(fields[6])
    if g1 is None or g2 is None or tl is None:
        return NON_NUMERIC
    if not (math.isfinite(g1) and math.isfinite(g2) and math.isfinite(tl)):
        return NON_NUMERIC
    return BoardSample(seq, t_us, g1, g2, enc, tl, version)


_VERSION_OF_DIGITS = {digits: version for version, digits in CHECKSUM_DIGITS.items()}
_DECLARATION = re.compile(r"([a-z_]+)=(.*)")


def _boot_line(fields: list[str], version: int) -> BootLine | str:
    """A header line from its fields after ``B``: the boot id, then ``key=value`` fields.

    A field that is not ``key=value`` belongs to the boot id (a v1/v2 boot id may hold
    commas); an unknown key is ignored (a later board may declare more); a known key with
    a value out of its range makes the line ``implausible``.
    """
    if not fields:
        return FIELD_COUNT
    ident: list[str] = []
    bits: dict[str, int] = {}
    span: dict[str, float] = {}
    for text in fields:
        m = _DECLARATION.fullmatch(text)
        if m is None:
            ident.append(text)
            continue
        key, value = m.groups()
        if key in ("seq_bits", "t_bits"):
            lo, hi = SEQ_BITS_RANGE if key == "seq_bits" else T_BITS_RANGE
            width = _int(value)
            if width is None or not lo <= width <= hi:
                return IMPLAUSIBLE
            bits[key] = width
        elif key in ("gauge_min", "gauge_max"):
            number = _number(value)
            if number is None or not math.isfinite(number):
                return IMPLAUSIBLE
            span[key] = number
    if len(span) == 1 or (span and span["gauge_min"] >= span["gauge_max"]):
        return IMPLAUSIBLE  # both or neither, and an interval
    decl = Declarations(
        bits.get("seq_bits"), bits.get("t_bits"), span.get("gauge_min"), span.get("gauge_max")
    )
    return BootLine(",".join(ident), version, decl)


def implausible(s: BoardSample, decl: Declarations) -> bool:
    """True if a sample whose checksum was right holds a value its board cannot send.

    The check after the checksum, on one line alone, with no judgement of its neighbours
    (that is the sequencer's, and a wild jump in the readings the pipeline's): ``seq`` or
    ``t_us`` at or beyond their declared widths, a gauge reading outside the declared
    span, a lower-mandible angle beyond ±π rad.
    """
    if decl.seq_bits is not None and s.seq >> decl.seq_bits:
        return True
    if decl.t_bits is not None and s.t_us >> decl.t_bits:
        return True
    if decl.gauge_min is not None and decl.gauge_max is not None:
        lo, hi = decl.gauge_min, decl.gauge_max
        if not (lo <= s.gauge1 <= hi and lo <= s.gauge2 <= hi):
            return True
    return abs(s.theta_l_mrad) > THETA_L_LIMIT_MRAD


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
    if len(text) not in _VERSION_OF_DIGITS or any(c not in "0123456789abcdefABCDEF" for c in text):
        return None
    return int(text, 16)
