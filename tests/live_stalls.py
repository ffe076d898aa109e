"""Byte streams of the live-line stalls a reader must recover from (shared by the tests and
``benchmarks/live_recovery.py``): each is ``n`` good samples with one kind of trouble."""

from __future__ import annotations

from collections.abc import Callable

from beaksense.io import protocol as proto

PERIOD_US = 5000  # the prototype's 5 ms


def line(seq: int, t_us: int, k: int, version: int = 2) -> bytes:
    """Sample line ``k`` of a stream (readings vary with ``k``)."""
    return proto.encode_sample(seq, t_us, repr(0.001 * (k % 7)), "0.0", 100, "0.0", version)


def good(n: int, seq0: int = 0, t0_us: int = 0, version: int = 2) -> list[bytes]:
    """``n`` consecutive samples from ``seq0``/``t0_us``, wrapped like a board's counters
    (seq modulo 2³², t_us modulo 2³²)."""
    return [
        line((seq0 + k) % (1 << 32), (t0_us + k * PERIOD_US) % (1 << 32), k, version)
        for k in range(n)
    ]


def _replace(lines: list[bytes], i: int, new: bytes) -> list[bytes]:
    return [*lines[:i], new, *lines[i + 1 :]]


def wild_seq(n: int) -> list[bytes]:
    """One line in the middle carries seq + 10⁶ (its time is right)."""
    i = n // 2
    return _replace(good(n), i, line(i + 1_000_000, i * PERIOD_US, i))


def wild_time(n: int) -> list[bytes]:
    """One line in the middle carries t_us + 10⁹ (its seq is right)."""
    i = n // 2
    return _replace(good(n), i, line(i, i * PERIOD_US + 1_000_000_000, i))


def seq_wrap_16(n: int) -> list[bytes]:
    """A 16-bit seq counter that wraps 65535 → 0 in the middle (the clock goes on)."""
    seq0 = (1 << 16) - n // 2
    return [line((seq0 + k) % (1 << 16), (seq0 + k) * PERIOD_US, k) for k in range(n)]


def seq_wrap_32(n: int) -> list[bytes]:
    """A 32-bit seq counter that wraps in the middle."""
    return good(n, seq0=(1 << 32) - n // 2, t0_us=1_000_000)


def clock_wrap_32(n: int) -> list[bytes]:
    """The 32-bit µs board clock wraps in the middle (after 71.6 min of running)."""
    return good(n, seq0=859_000, t0_us=(1 << 32) - (n // 2) * PERIOD_US)


def cr_endings(n: int) -> list[bytes]:
    """Lines ended by ``\\r`` alone."""
    return [x[:-1] + b"\r" for x in good(n)]


def crlf_endings(n: int) -> list[bytes]:
    """Lines ended by ``\\r\\n``."""
    return [x[:-1] + b"\r\n" for x in good(n)]


def late_line(n: int) -> list[bytes]:
    """The line of sample i arrives after sample i + 1 (it is lost: the pipeline cannot go
    back in time)."""
    g, i = good(n), n // 2
    return [*g[:i], g[i + 1], g[i], *g[i + 2 :]]


def reset_without_boot_line(n: int) -> list[bytes]:
    """The board restarts seq and t_us at 0 in the middle without sending ``B,``."""
    return good(n // 2, seq0=0, t0_us=0) + good(n - n // 2, seq0=0, t0_us=0)


def long_dropout(n: int) -> list[bytes]:
    """1000 samples (5 s) never arrive; seq and time jump together."""
    return good(n // 2) + good(n - n // 2, seq0=n // 2 + 1000, t0_us=(n // 2 + 1000) * PERIOD_US)


def swapped_digits(n: int) -> list[bytes]:
    """Two characters of one line's reading swapped in transit (``0.001`` → ``0.010``)."""
    g, i = good(n), n // 2 - (n // 2) % 7 + 1  # a line whose reading is 0.001
    bad = g[i].replace(b"0.001,", b"0.010,", 1)
    assert bad != g[i]
    return _replace(g, i, bad)


# name → (stream builder, samples a perfect reader loses, what the stall is)
STALLS: dict[str, tuple[Callable[[int], list[bytes]], int, str]] = {
    "wild seq on one line": (wild_seq, 1, "seq + 10⁶ on one line"),
    "wild t_us on one line": (wild_time, 1, "t_us + 10⁹ on one line"),
    "16-bit seq wrap": (seq_wrap_16, 0, "seq 65535 → 0, clock going on"),
    "32-bit seq wrap": (seq_wrap_32, 0, "seq 2³²−1 → 0"),
    "32-bit µs clock wrap": (clock_wrap_32, 0, "t_us 2³²−1 → 0 after 71.6 min"),
    "\\r line endings": (cr_endings, 0, "lines ended by CR only"),
    "\\r\\n line endings": (crlf_endings, 0, "lines ended by CR LF"),
    "late line": (late_line, 1, "sample i after sample i+1"),
    "reset without B line": (reset_without_boot_line, 0, "seq and t_us restart at 0"),
    "long dropout": (long_dropout, 0, "1000 samples never sent"),
    "swapped digits (v2)": (swapped_digits, 1, "two characters of a reading swapped"),
}
