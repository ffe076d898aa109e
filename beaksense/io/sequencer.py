"""Host time from a live board's ``seq`` and ``t_us``: which samples to accept, which to
reject, and when each accepted one was taken (:class:`Sequencer`).

The counters are unwrapped by their widths (declared in the board's header, else
inferred at the wrap); a board clock that steps while ``seq`` counts on is dated by
``seq`` and reported (``Accepted.clock_step_s``), so no later sample moves; one wild line
costs one sample, never the stream. :class:`beaksense.io.live.LiveReader` feeds it the
parsed lines (``docs/live-protocol.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from beaksense.io import protocol as proto

DEFAULT_CLOCK_BITS = 32  # a 32-bit microsecond board clock wraps after 71.6 min
CLOCK_MODULUS_US = 1 << DEFAULT_CLOCK_BITS


@dataclass(frozen=True)
class Accepted:
    """A sample the :class:`Sequencer` accepted: host time, missing samples before it,
    whether it starts a new board epoch, the board time unwrapped in that epoch [s], and
    the board clock's step against ``seq`` when the two disagreed (0 when they agree)."""

    sample: proto.BoardSample
    t: float
    missing: int
    reset: bool
    t_board_s: float
    clock_step_s: float = 0.0


@dataclass(frozen=True)
class Rejected:
    """A sample the :class:`Sequencer` rejected, with its reject kind."""

    sample: proto.BoardSample
    kind: str


class Sequencer:
    """Accept or reject parsed samples by ``seq``/``t_us``; rebuild host time from both.

    ``seq`` is unwrapped by its width: the declared one (``seq_bits`` of the board's header,
    :meth:`declare`), else the width its own bit length gives at the wrap (a counter at
    2¹²−1 that goes on at 0 wrapped at 12 bits). ``t_us`` is unwrapped by its declared width
    (default 32 bits). A sample is accepted at once when it follows the last accepted one:
    ``seq`` advances by 1…``max_jump`` and ``t_us`` by about as many periods (within
    ``[½, 1½]·Δseq·T + ½T``); its host time is then the last one plus the board's step.

    Any other line is *held* and judged by the next line: if that one follows the last
    accepted sample, the held line was wild and is rejected (``bad_time``,
    ``out_of_order``, ``duplicate`` or ``outlier``); if it follows the held line, the held
    line is accepted, as

    * a gap, when ``seq`` and ``t_us`` moved forward together (a long dropout);
    * a **clock step**, when ``seq`` counted on by 1…``max_jump`` but the clock did not agree
      (it stepped back or forward): the step is Δseq·T, so later samples never move, and
      ``Accepted.clock_step_s`` says by how much the clock disagreed;
    * a reset, when ``seq`` and ``t_us`` both went back (a reset without its ``B,`` line):
      dated last t + T + t_us·1e-6;
    * else a new epoch (``seq`` restarted while the clock went on): dated by the clock's
      step if it is one of at most ``max_jump`` periods, else one period after the last.

    One wild line so costs one sample, never the stream; host time only ever advances by
    what ``seq`` and the clock agree on, or by ``seq`` alone. :meth:`finish` rejects a line
    still held at the end.
    """

    def __init__(self, sample_period_s: float, max_jump: int = 200) -> None:
        self.T = sample_period_s
        self.T_us = sample_period_s * 1e6
        self.max_jump = max_jump
        self.seq_bits: int | None = None
        self.t_bits = DEFAULT_CLOCK_BITS
        self.last: proto.BoardSample | None = None
        self.last_board_us = 0  # unwrapped board time of the last accepted sample [µs]
        self.last_t = -math.inf
        self.offset_s = 0.0  # host time = offset_s + unwrapped board time
        self._boot_pending = False
        self._held: proto.BoardSample | None = None

    def boot(self) -> None:
        """A ``B,`` line: the next sample starts a new board epoch."""
        self._boot_pending = True

    def declare(self, decl: proto.Declarations) -> None:
        """The counter widths of the board's header (``None``: not declared)."""
        self.seq_bits = decl.seq_bits
        self.t_bits = DEFAULT_CLOCK_BITS if decl.t_bits is None else decl.t_bits

    def _seq_step(self, prev: int, seq: int) -> int | None:
        """How far ``seq`` is ahead of ``prev`` [samples], unwrapped by the counter's width:
        the declared one, else (``seq`` went back) ``prev``'s bit length, at least 8.
        ``None`` if it is not ahead by 1…``max_jump`` (and at most half the counter's
        range: a narrow counter that went back far is not read as a wrap)."""
        bits = self.seq_bits
        if bits is None:
            if seq > prev:
                return seq - prev if seq - prev <= self.max_jump else None
            bits = min(64, max(8, prev.bit_length()))
        if seq >> bits or prev >> bits:
            return None
        d = (seq - prev) % (1 << bits)
        return d if 0 < d <= min(self.max_jump, 1 << (bits - 1)) else None

    def _clock_step(self, prev: int, t_us: int) -> int:
        """``t_us − prev`` [µs], unwrapped forward by the clock's width when it went back."""
        dt = t_us - prev
        if dt <= 0 and not (prev >> self.t_bits or t_us >> self.t_bits):
            dt %= 1 << self.t_bits
        return dt

    def _agrees(self, dseq: int, dt_us: int) -> bool:
        """True if a clock step of ``dt_us`` is about ``dseq`` sample periods."""
        return 0.5 * dseq * self.T_us <= dt_us <= (1.5 * dseq + 0.5) * self.T_us

    def _steps(self, prev: proto.BoardSample, s: proto.BoardSample) -> tuple[int, int] | None:
        """(Δseq, Δt_us) if ``s`` plausibly follows ``prev`` (wraps allowed), else None."""
        dseq = self._seq_step(prev.seq, s.seq)
        if dseq is None:
            return None
        dt = self._clock_step(prev.t_us, s.t_us)
        return (dseq, dt) if self._agrees(dseq, dt) else None

    def _kind(self, s: proto.BoardSample) -> str:
        """Why a held line that did not start anything was wrong."""
        last = self.last
        assert last is not None
        if s.seq == last.seq:
            return proto.DUPLICATE
        if s.seq < last.seq:
            return proto.OUT_OF_ORDER
        if 0 < s.seq - last.seq <= self.max_jump and s.t_us <= last.t_us:
            return proto.BAD_TIME
        return proto.OUTLIER

    def _take(self, s: proto.BoardSample, missing: int, dt_us: int) -> Accepted:
        """Accept ``s``, ``dt_us`` after the last sample on the board's clock."""
        board_us = self.last_board_us + dt_us
        t = self.offset_s + board_us * 1e-6
        self.last, self.last_board_us, self.last_t = s, board_us, t
        return Accepted(s, t, missing, False, board_us * 1e-6)

    def _epoch(self, s: proto.BoardSample, t: float, reset: bool) -> Accepted:
        """Accept ``s`` as the first sample of a board epoch, at host time ``t``."""
        self.offset_s = t - s.t_us * 1e-6
        self.last, self.last_board_us, self.last_t = s, s.t_us, t
        self._boot_pending = False
        return Accepted(s, t, 0, reset, s.t_us * 1e-6)

    def _by_seq(self, s: proto.BoardSample, dseq: int) -> Accepted:
        """Accept ``s`` ``dseq`` periods after the last sample: ``seq`` counted on, the
        clock stepped. The board time goes on from what it sent; host time by ``seq``."""
        last = self.last
        assert last is not None
        board_us = self.last_board_us + (s.t_us - last.t_us)
        t = self.last_t + dseq * self.T
        step_s = (s.t_us - last.t_us) * 1e-6 - dseq * self.T
        self.offset_s = t - board_us * 1e-6
        self.last, self.last_board_us, self.last_t = s, board_us, t
        return Accepted(s, t, dseq - 1, False, board_us * 1e-6, step_s)

    def _start(self, held: proto.BoardSample) -> Accepted:
        """Accept a held line the next line confirmed: what does it start?"""
        last = self.last
        assert last is not None
        if held.seq < last.seq and held.t_us < last.t_us:  # a reset without its B line
            return self._epoch(held, self.last_t + self.T + held.t_us * 1e-6, True)
        dt = self._clock_step(last.t_us, held.t_us)
        if held.seq > last.seq and self._agrees(held.seq - last.seq, dt):  # a long dropout
            return self._take(held, held.seq - last.seq - 1, dt)
        if self.seq_bits is None:  # an undeclared width is only inferred when t_us agrees
            ahead = held.seq - last.seq
            dseq = ahead if 0 < ahead <= self.max_jump else None
        else:
            dseq = self._seq_step(last.seq, held.seq)
        if dseq is not None:  # seq counted on, the clock did not: a clock step
            return self._by_seq(held, dseq)
        span = 0 < dt <= (1.5 * self.max_jump + 0.5) * self.T_us
        return self._epoch(held, self.last_t + (dt * 1e-6 if span else self.T), True)

    def accept(self, s: proto.BoardSample) -> list[Accepted | Rejected]:
        """Judge ``s`` (and a held line before it); the decisions, in stream order."""
        if self.last is None or self._boot_pending:
            held, self._held = self._held, None
            out: list[Accepted | Rejected] = []
            if held is not None:
                out.append(Rejected(held, self._kind(held)))
            if self.last is None:  # the first sample: host time is its board time
                out.append(self._epoch(s, s.t_us * 1e-6, False))
            else:  # after a B line: the new epoch starts a period after the last sample
                out.append(self._epoch(s, self.last_t + self.T + s.t_us * 1e-6, True))
            return out
        if s.seq == self.last.seq and s.t_us == self.last.t_us:
            return [Rejected(s, proto.DUPLICATE)]
        step = self._steps(self.last, s)
        held = self._held
        if held is None:
            if step is not None:
                return [self._take(s, step[0] - 1, step[1])]
            if s.seq == self.last.seq:
                return [Rejected(s, proto.DUPLICATE)]
            self._held = s
            return []
        self._held = None
        if step is not None:  # s follows the last accepted sample: the held line was wild
            return [Rejected(held, self._kind(held)), self._take(s, step[0] - 1, step[1])]
        after_held = self._steps(held, s)
        if after_held is None:  # neither: drop the held line, judge s by the next one
            self._held = s
            return [Rejected(held, self._kind(held))]
        first = self._start(held)
        return [first, self._take(s, after_held[0] - 1, after_held[1])]

    def finish(self) -> list[Rejected]:
        """End of stream: a line still held is rejected."""
        held, self._held = self._held, None
        return [] if held is None or self.last is None else [Rejected(held, self._kind(held))]
