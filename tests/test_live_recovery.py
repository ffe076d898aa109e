"""The live reader recovers from each stall of a board line with the least possible loss:
one wild line costs one sample, counter and clock wraps and every line ending cost none."""

from __future__ import annotations

import itertools
import math
import os

import pytest

from beaksense.config import load_config
from beaksense.io import live
from beaksense.io import protocol as proto
from beaksense.io.live import LiveReader
from tests.live_stalls import PERIOD_US, STALLS, good, line, swapped_digits

CFG = load_config(None)
N = 400


def read_all(chunks: list[bytes]) -> tuple[LiveReader, list[live.LiveSample]]:
    reader = LiveReader(CFG)
    out = [s for c in chunks for s in reader.feed(c)]
    out += reader.finish()
    return reader, out


@pytest.mark.parametrize("name", list(STALLS))
def test_each_stall_loses_only_the_bad_line(name: str) -> None:
    build, lost, _ = STALLS[name]
    reader, out = read_all(build(N))
    real = [s for s in out if s.board is not None]
    assert len(real) == N - lost, name
    times = [s.t for s in out]
    assert all(b > a for a, b in itertools.pairwise(times)), "host time not increasing"
    st = reader.stats
    assert st.rejected_total == lost


def test_wraps_are_not_resets_or_gaps() -> None:
    for name in ("16-bit seq wrap", "32-bit seq wrap", "32-bit µs clock wrap"):
        reader, out = read_all(STALLS[name][0](N))
        st = reader.stats
        assert (st.resets, st.gaps, st.rejected_total) == (0, 0, 0), name
        dt = [b.t - a.t for a, b in itertools.pairwise(out)]
        assert max(abs(d - PERIOD_US * 1e-6) for d in dt) < 1e-9, name


def test_reset_and_dropout_are_told_apart() -> None:
    reader, _ = read_all(STALLS["reset without B line"][0](N))
    assert (reader.stats.resets, reader.stats.gaps) == (1, 0)
    reader, out = read_all(STALLS["long dropout"][0](N))
    assert (reader.stats.resets, reader.stats.gaps, reader.stats.missing_samples) == (0, 1, 1000)
    assert sum(1 for s in out if s.board is None) == 200  # marked for the pipeline, capped


def test_wild_line_kinds() -> None:
    r, _ = read_all(STALLS["wild seq on one line"][0](N))
    assert r.stats.rejected[proto.OUTLIER] == 1
    r, _ = read_all(STALLS["late line"][0](N))
    assert r.stats.rejected[proto.OUT_OF_ORDER] == 1
    r, _ = read_all(STALLS["swapped digits (v2)"][0](N))
    assert r.stats.rejected[proto.CHECKSUM] == 1
    # bad time: seq advances, t_us does not
    g = good(10)
    g[5] = line(5, 4 * PERIOD_US, 5)
    r, out = read_all(g)
    assert r.stats.rejected[proto.BAD_TIME] == 1 and len(out) == 10  # 9 + 1 gap marker


def test_crc16_catches_swapped_characters_xor_does_not() -> None:
    assert proto.crc16(b"123456789") == 0x29B1  # the CRC-16/CCITT-FALSE check value
    v1 = line(7, 35000, 1, version=1)
    swapped = v1.replace(b"0.001,", b"0.010,", 1)
    assert isinstance(proto.parse_line(swapped.rstrip()), proto.BoardSample)  # v1: blind
    v2 = next(b for a, b in zip(good(8), swapped_digits(8), strict=True) if a != b)
    assert proto.parse_line(v2.rstrip()) == proto.CHECKSUM


def test_protocol_v1_still_read_with_one_notice() -> None:
    notes: list[str] = []
    reader = LiveReader(CFG, notes.append)
    out = [s for c in good(20, version=1) for s in reader.feed(c)]
    assert len(out) == 20 and reader.stats.v1_lines == 20
    assert sum("protocol v1" in n for n in notes) == 1


def test_strict_numbers_on_the_line() -> None:
    for bad in ("1_000", "0x10", " 1", "nan", "inf", "1e5000"):
        assert proto.parse_line(proto.frame(f"S,1,5000,{bad},0,1,0").rstrip()) in (
            proto.NON_NUMERIC,
        ), bad
    assert proto.parse_line(proto.frame("S,1_0,5000,1,0,1,0").rstrip()) == proto.NON_NUMERIC
    ok = proto.parse_line(proto.frame("S,1,5000,-1.5e-3,.5,1,2.").rstrip())
    assert isinstance(ok, proto.BoardSample) and math.isclose(ok.gauge1, -1.5e-3)


class _FakePort:
    """A serial port that hands out the given chunks, then nothing."""

    def __init__(self, chunks: list[bytes]) -> None:
        self.chunks = list(chunks)

    @property
    def in_waiting(self) -> int:
        return len(self.chunks[0]) if self.chunks else 0

    def read(self, _n: int) -> bytes:
        return self.chunks.pop(0) if self.chunks else b""

    def close(self) -> None:
        pass


class _Session:
    def __init__(self) -> None:
        self.reader = LiveReader(CFG)
        self.stats = self.reader.stats
        self.lines: list[str] = []

    def echo(self, text: str) -> None:
        self.lines.append(text)

    def feed(self, data: bytes) -> None:
        self.reader.feed(data)

    def flush(self) -> None:
        pass

    def status_line(self) -> str:
        return self.reader.status_line()


def test_status_line_while_running_and_open_failures_reported(monkeypatch) -> None:
    import serial

    attempts = {"n": 0}
    g = good(60)
    g[30] = b"garbage\n"
    port = _FakePort(g)

    def fake_open(_port: str, _baud: int, _timeout: float) -> _FakePort:
        attempts["n"] += 1
        if attempts["n"] <= 3:
            raise serial.SerialException("[Errno 2] could not open port /dev/x: No such file")
        return port

    monkeypatch.setattr(live, "open_port", fake_open)
    session = _Session()
    live.run_serial(
        session, "/dev/x", exit_after_idle_s=0.6, reconnect_interval_s=0.01, status_interval_s=0.0
    )
    waits = [x for x in session.lines if "cannot open /dev/x" in x]
    assert waits and "retrying every 0.01 s" in waits[0] and "giving up in" in waits[0]
    assert session.stats.open_failures == 3
    status = [x for x in session.lines if x.startswith("# status:")]
    assert status and "garbage 1" in status[-1]


def test_a_second_reader_on_one_port_is_refused() -> None:
    master, slave = os.openpty()
    name = os.ttyname(slave)
    first = live.open_port(name, 115200, 0.05)
    try:
        with pytest.raises(Exception) as info:
            live.open_port(name, 115200, 0.05)
        assert "in use by another reader" in live._open_error(name, info.value)
    finally:
        first.close()
        os.close(master)
        os.close(slave)


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")
def test_board_whose_reader_stopped_reading_ends_with_a_clear_error(tmp_path) -> None:
    """A reader that opened the port and left: the pty's buffer fills and the emulated
    board must end with a message, not wait for ever."""
    from beaksense.errors import DeviceTimeoutError
    from beaksense.io.emulator import PtyDevice

    dev = PtyDevice(tmp_path / "beak")
    os.set_blocking(dev.master, False)
    os.close(os.open(tmp_path / "beak", os.O_RDONLY | os.O_NOCTTY))  # came and went
    try:
        with pytest.raises(DeviceTimeoutError, match="the reader stopped reading"):
            for _ in range(100_000):  # far more than any pty buffer holds
                dev.write(b"S,1,5000,0.1,0.2,3,0.4\n", stuck_s=0.2)
    finally:
        dev.close()
