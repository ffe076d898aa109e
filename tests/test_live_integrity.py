"""Live integrity and time: protocol v3 (CRC-32), the plausibility check after the checksum,
and host time rebuilt from ``seq`` and ``t_us`` together (counter wraps of any declared
width, board clock steps, true gaps). Every stream is built in memory and fed to the reader
(or the whole live session) in-process: no pty, no wall clock."""

from __future__ import annotations

import binascii
import itertools
import math

import numpy as np
import pytest

from beaksense.config import load_config
from beaksense.io import protocol as proto
from beaksense.io.emulator import board_fields
from beaksense.io.live import LiveReader, LiveSample
from beaksense.runner import LiveSession
from beaksense.synthetic import synthetic_grasp

CFG = load_config(None)
T_S = CFG.estimator.sample_period_s
T_US = round(T_S * 1e6)
N = 400


def sample_line(seq: int, t_us: int, k: int, version: int = 3) -> bytes:
    """Sample line ``k`` of a test stream (its readings vary with ``k``)."""
    return proto.encode_sample(seq, t_us, repr(0.001 * (k % 7)), "0.0", 100, "0.0", version)


def header(version: int = 3, **declared: int | float) -> bytes:
    """The board's header line with ``declared`` (``seq_bits=12`` ...)."""
    return proto.encode_boot("test-board", version, proto.Declarations(**declared))


def read(lines: list[bytes]) -> tuple[LiveReader, list[LiveSample], list[str]]:
    """All samples of a stream (fed line by line), the reader and what it echoed."""
    notes: list[str] = []
    reader = LiveReader(CFG, notes.append)
    out = [s for x in lines for s in reader.feed(x)]
    out += reader.finish()
    return reader, out, notes


def real(out: list[LiveSample]) -> list[LiveSample]:
    return [s for s in out if s.board is not None]


def forge_crc16(genuine: str, forged_prefix: str) -> str:
    """A payload ``forged_prefix + digits`` whose CRC-16 equals that of ``genuine``: the
    last digits brute-forced, as a line that collides with the genuine one."""
    target = proto.crc16(genuine.encode())
    for k in range(10**6):
        payload = f"{forged_prefix}{k:06d}"
        if binascii.crc_hqx(payload.encode(), 0xFFFF) == target:
            return payload
    raise AssertionError("no collision found")  # pragma: no cover - 1e6 tries, 16 bits


# --- the line check ------------------------------------------------------------------------


def test_v3_lines_end_in_a_crc32_and_v2_v1_are_still_read() -> None:
    assert proto.crc32(b"123456789") == 0xCBF43926  # the CRC-32 check value
    v3 = proto.encode_sample(0, 0, "2048", "1990", 250, "0.0")
    assert v3 == b"S,0,0,2048,1990,250,0.0*06C72615\n"
    for version, digits in ((3, 8), (2, 4), (1, 2)):
        line = proto.encode_sample(7, 35000, "0.1", "0.2", 3, "0.0", version)
        assert len(line.rstrip().rsplit(b"*", 1)[1]) == digits
        s = proto.parse_line(line.rstrip())
        assert isinstance(s, proto.BoardSample) and s.version == version
    reader, out, notes = read([sample_line(k, k * T_US, k, version=2) for k in range(20)])
    assert len(out) == 20 and reader.stats.v2_lines == 20
    assert sum("protocol v2" in n for n in notes) == 1


def test_crc16_collision_passes_v2_and_is_rejected_under_v3() -> None:
    genuine = "S,40,200000,0.0123,-0.0045,100,0.0"
    forged = forge_crc16(genuine, "S,40,200000,0.3123,-0.0045,100,0.0")  # +0.3 on gauge 1
    assert proto.crc16(forged.encode()) == proto.crc16(genuine.encode())
    v2 = forged.encode() + b"*%04X" % proto.crc16(genuine.encode())
    passed = proto.parse_line(v2)
    assert isinstance(passed, proto.BoardSample) and passed.gauge1 == 0.3123  # v2: blind
    v3 = forged.encode() + b"*%08X" % proto.crc32(genuine.encode())
    assert proto.parse_line(v3) == proto.CHECKSUM  # the same content under v3


def test_a_v2_line_in_a_v3_stream_is_a_downgrade() -> None:
    genuine = sample_line(40, 40 * T_US, 40, version=2).rstrip().rsplit(b"*", 1)[0].decode()
    forged = forge_crc16(genuine, genuine.replace(",0.005,", ",0.305,", 1)[:-3] + "0.0")
    lines = [sample_line(k, k * T_US, k) for k in range(80)]
    lines[40] = forged.encode() + b"*%04X\n" % proto.crc16(genuine.encode())
    reader, out, _ = read(lines)
    st = reader.stats
    assert st.rejected[proto.DOWNGRADE] == 1 and st.rejected_total == 1
    assert len(real(out)) == 79 and st.missing_samples == 1
    assert all(s.gamma1 < 0.01 for s in real(out))  # the spike never reaches the pipeline
    # the board's header sets the version it speaks: a v2 board after a v2 header is read
    reader, out, _ = read([header(2), *[sample_line(k, k * T_US, k, 2) for k in range(10)]])
    assert reader.stats.rejected_total == 0 and len(out) == 10


# --- the plausibility check after the checksum --------------------------------------------


def test_header_declarations_are_parsed_and_checked() -> None:
    line = header(seq_bits=12, t_bits=32, gauge_min=0.0, gauge_max=4095.0).rstrip()
    assert line.startswith(b"B,test-board,seq_bits=12,t_bits=32,gauge_min=0.0,gauge_max=4095.0*")
    boot = proto.parse_line(line)
    assert isinstance(boot, proto.BootLine) and boot.boot_id == "test-board"
    assert boot.declarations == proto.Declarations(12, 32, 0.0, 4095.0)
    old = proto.parse_line(proto.frame("B,board,rev 2", 2).rstrip())  # a v2 boot id, commas
    assert isinstance(old, proto.BootLine) and old.boot_id == "board,rev 2"
    assert old.declarations == proto.NO_DECLARATIONS
    later = proto.parse_line(proto.frame("B,x,seq_bits=16,adc=ads1220").rstrip())
    assert isinstance(later, proto.BootLine) and later.declarations.seq_bits == 16  # unknown key
    for bad in ("seq_bits=7", "seq_bits=65", "t_bits=8", "seq_bits=x", "gauge_min=0"):
        assert proto.parse_line(proto.frame(f"B,x,{bad}").rstrip()) == proto.IMPLAUSIBLE, bad
    assert proto.parse_line(proto.frame("B,x,gauge_min=5,gauge_max=5").rstrip()) == (
        proto.IMPLAUSIBLE
    )


def test_values_outside_the_declared_ranges_are_implausible() -> None:
    decl = proto.Declarations(seq_bits=12, t_bits=32, gauge_min=0.0, gauge_max=4095.0)
    ok = proto.BoardSample(4095, (1 << 32) - 1, 0.0, 4095.0, -5, 3000.0)  # extremes: fine
    assert not proto.implausible(ok, decl)
    for bad in (
        proto.BoardSample(4096, 0, 1.0, 1.0, 0, 0.0),  # seq beyond 12 bits
        proto.BoardSample(1, 1 << 32, 1.0, 1.0, 0, 0.0),  # t_us beyond 32 bits
        proto.BoardSample(1, 0, 4096.0, 1.0, 0, 0.0),  # a gauge beyond the ADC
        proto.BoardSample(1, 0, 1.0, -0.5, 0, 0.0),
        proto.BoardSample(1, 0, 1.0, 1.0, 0, 3200.0),  # θl beyond π rad
    ):
        assert proto.implausible(bad, decl), bad
    free = proto.BoardSample(1 << 40, 1 << 40, 1e9, -1e9, 0, 0.0)  # nothing declared
    assert not proto.implausible(free, proto.NO_DECLARATIONS)


def test_implausible_lines_cost_one_sample_each() -> None:
    lines = [header(seq_bits=12, gauge_min=-1.0, gauge_max=1.0)]
    lines += [sample_line(k, k * T_US, k) for k in range(100)]
    lines[31] = proto.encode_sample(30, 30 * T_US, "7.5", "0.0", 100, "0.0")  # beyond the span
    lines[61] = proto.encode_sample(60 + 4096, 60 * T_US, "0.0", "0.0", 100, "0.0")  # 13 bits
    reader, out, _ = read(lines)
    st = reader.stats
    assert st.rejected[proto.IMPLAUSIBLE] == 2 and st.rejected_total == 2
    assert len(real(out)) == 98 and st.missing_samples == 2 and st.resets == 0


def test_non_monotone_seq_of_a_narrow_counter_is_no_wrap() -> None:
    """An 8-bit counter that goes back by 100 is a late line, not a wrap by 156; one that
    goes back to 0 with the clock is a reset."""
    lines = [header(seq_bits=8), *[sample_line(k, k * T_US, k) for k in range(200)]]
    lines[151] = sample_line(50, 150 * T_US, 150)  # seq 150 → 50, the clock on time
    reader, out, _ = read(lines)
    assert reader.stats.rejected_total == 1 and reader.stats.resets == 0
    first = [sample_line(k, k * T_US, k) for k in range(77)]
    reader, _, _ = read([header(seq_bits=8), *first, *first])  # restarts without its B line
    assert (reader.stats.resets, reader.stats.rejected_total, reader.stats.clock_steps) == (1, 0, 0)


# --- time rebuilt from seq and t_us ---------------------------------------------------------


def _times_match(out: list[LiveSample], t0_s: float) -> float:
    """The largest distance of each sample's time from t0 + k·T (k its place in the stream)."""
    return max(abs(s.t - (t0_s + k * T_S)) for k, s in enumerate(out))


@pytest.mark.parametrize("step_us", [-500_000, 500_000])
def test_a_clock_step_with_seq_counting_on_moves_no_later_sample(step_us: int) -> None:
    t0 = 1_000_000
    t_us = [t0 + k * T_US + (step_us if k >= N // 2 else 0) for k in range(N)]
    reader, out, notes = read([sample_line(k, t, k) for k, t in enumerate(t_us)])
    st = reader.stats
    assert (st.rejected_total, st.missing_samples, st.resets, st.gaps) == (0, 0, 0, 0)
    assert st.clock_steps == 1 and len(out) == N
    assert _times_match(out, 1.0) <= T_S  # within one sample period (here: exact)
    assert _times_match(out, 1.0) < 1e-9
    assert any("clock stepped by" in n and f"{step_us * 1e-6:+.4f}" in n for n in notes)
    # the board's own time is kept as sent (unwrapped): the step is in t_board_s
    assert math.isclose(out[-1].t_board_s - out[0].t_board_s, (N - 1) * T_S + step_us * 1e-6)


def test_one_wild_time_is_still_an_outlier_not_a_clock_step() -> None:
    lines = [sample_line(k, k * T_US, k) for k in range(N)]
    lines[N // 2] = sample_line(N // 2, N // 2 * T_US - 500_000, N // 2)
    reader, out, _ = read(lines)
    assert reader.stats.rejected_total == 1 and reader.stats.clock_steps == 0
    assert max(abs(s.t - s.board.seq * T_S) for s in real(out)) < 1e-9  # type: ignore[union-attr]


@pytest.mark.parametrize("bits", [8, 12, 16, 32, 64])
@pytest.mark.parametrize("declared", [True, False])
def test_seq_wraps_of_every_width_shift_no_time(bits: int, declared: bool) -> None:
    seq0, t0 = (1 << bits) - 100, 2_000_000
    lines = [header(seq_bits=bits)] if declared else []
    lines += [sample_line((seq0 + k) % (1 << bits), t0 + k * T_US, k) for k in range(N)]
    reader, out, _ = read(lines)
    st = reader.stats
    assert (st.rejected_total, st.missing_samples, st.gaps, st.resets) == (0, 0, 0, 0), bits
    assert st.clock_steps == 0 and len(out) == N
    assert _times_match(out, 2.0) < 1e-9, bits
    assert [s.board.seq for s in out[99:101]] == [(1 << bits) - 1, 0]  # type: ignore[union-attr]


@pytest.mark.parametrize("bits", [12, None])
def test_a_true_gap_of_three_samples_counts_three_missing(bits: int | None) -> None:
    seq0 = 4096 - 201 if bits else 0  # across the 12-bit wrap
    lines = [header(seq_bits=bits)] if bits else []
    lines += [
        sample_line((seq0 + k) % 4096 if bits else k, k * T_US, k)
        for k in range(N)
        if not 200 <= k < 203
    ]
    reader, out, _ = read(lines)
    st = reader.stats
    assert (st.gaps, st.missing_samples, st.rejected_total, st.resets) == (1, 3, 0, 0)
    assert len(out) == N and [s.board is None for s in out[199:204]] == [0, 1, 1, 1, 0]
    assert _times_match(out, 0.0) < 1e-9  # marked samples at their own times too


def test_a_32_bit_clock_wrap_with_a_64_bit_counter() -> None:
    t0 = (1 << 32) - N // 2 * T_US
    seq0 = (1 << 64) - N // 2
    lines = [header(seq_bits=64, t_bits=32)]
    lines += [sample_line((seq0 + k) % (1 << 64), (t0 + k * T_US) % (1 << 32), k) for k in range(N)]
    reader, out, _ = read(lines)
    assert reader.stats.rejected_total == 0 and len(out) == N
    dt = [b.t - a.t for a, b in itertools.pairwise(out)]
    assert max(abs(d - T_S) for d in dt) < 1e-9


# --- the measured cases, through the whole live session -------------------------------------


def _grasp_stream(seq_of, t_us_of, version: int = 3, bits: int | None = None) -> list[bytes]:
    rec = synthetic_grasp(CFG, 0.24, noise_nm=2e-4, seed=0).recording
    fields = board_fields(CFG, rec)
    lines = [header(version, seq_bits=bits)] if bits else []
    return lines + [
        proto.encode_sample(seq_of(k), t_us_of(k), *f, version) for k, f in enumerate(fields)
    ]


def _session(lines: list[bytes]) -> tuple[LiveSession, list]:
    session = LiveSession(CFG)
    for x in lines:
        session.feed(x)
    return session, session.finish()


def _clean_impact_s() -> float:
    _, events = _session(_grasp_stream(lambda k: k, lambda k: k * T_US))
    assert len(events) == 1 and events[0].valid
    return events[0].impact_time_s


@pytest.mark.parametrize("bits", [12, None])
def test_a_12_bit_wrap_and_a_clock_step_leave_the_impact_time(bits: int | None) -> None:
    clean = _clean_impact_s()
    wrap = _grasp_stream(lambda k: (k + 4096 - 60) % 4096, lambda k: k * T_US, bits=bits)
    session, events = _session(wrap)
    assert session.stats.missing_samples == 0 and len(events) == 1 and events[0].valid
    assert abs(events[0].impact_time_s - clean) <= T_S
    assert abs(events[0].contact_point_m - 0.24) < 0.01
    back = _grasp_stream(lambda k: k, lambda k: k * T_US - (500_000 if k >= 100 else 0))
    session, events = _session(back)
    assert session.stats.clock_steps == 1 and len(events) == 1
    assert abs(events[0].impact_time_s - clean) <= T_S


def test_the_crc16_collision_spike_never_reaches_the_pipeline_under_v3() -> None:
    lines = _grasp_stream(lambda k: k, lambda k: k * T_US)
    payload = lines[40].rstrip().rsplit(b"*", 1)[0].decode()
    cells = payload.split(",")
    cells[3] = repr(float(cells[3]) + 0.3)  # +0.3 N·m on gauge 1 (gain 1 N·m per unit)
    forged = forge_crc16(payload, ",".join(cells[:6]) + ",0.0")
    lines[40] = forged.encode() + b"*%04X\n" % proto.crc16(payload.encode())  # as a v2 line
    session, events = _session(lines)
    assert session.stats.rejected[proto.DOWNGRADE] == 1 and session.stats.rejected_total == 1
    assert len(events) == 1 and events[0].valid and abs(events[0].contact_point_m - 0.24) < 0.01
    same = forged.encode() + b"*%08X\n" % proto.crc32(payload.encode())  # its v3 form
    lines[40] = same
    session, events = _session(lines)
    assert session.stats.rejected[proto.CHECKSUM] == 1 and len(events) == 1
    assert np.isfinite(events[0].impact_time_s)


def test_a_declared_16_bit_clock_wraps_every_65_ms_and_shifts_no_time() -> None:
    lines = [header(seq_bits=16, t_bits=16)]
    lines += [sample_line(k, (k * T_US) % (1 << 16), k) for k in range(N)]
    reader, out, _ = read(lines)
    st = reader.stats
    assert (st.rejected_total, st.missing_samples, st.resets, st.clock_steps) == (0, 0, 0, 0)
    assert len(out) == N and _times_match(out, 0.0) < 1e-9
    assert math.isclose(out[-1].t_board_s, (N - 1) * T_S)  # the board time, unwrapped
