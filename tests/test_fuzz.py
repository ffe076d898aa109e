"""Hypothesis fuzzing: the live reader, the streaming pipeline and every recording reader.

Invariants: no exception other than ``LogFormatError`` escapes a reader; nothing escapes the
live reader or the pipeline; every output is finite or flagged. ``make test`` runs
``BEAKSENSE_FUZZ_EXAMPLES`` (default 300, derandomised: the same examples on every machine)
per target; ``make fuzz`` runs 200 000 with fresh random draws.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError
from beaksense.estimation.contact import Reason
from beaksense.estimation.pipeline import StreamingPipeline
from beaksense.io import protocol as proto
from beaksense.io.formats import iter_samples, read_recording, write_recording
from beaksense.recording import Recording
from beaksense.runner import LiveSession

N = int(os.environ.get("BEAKSENSE_FUZZ_EXAMPLES", "300"))
FUZZ = settings(
    max_examples=N,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
)
CFG = SensorConfig()
_DIR = Path(tempfile.mkdtemp(prefix="beaksense-fuzz-"))

_GOOD = [
    proto.encode_sample(k, 5000 * k, repr(-0.008 + 1e-4 * k), "-0.004", 100 - k, "0.0")
    for k in range(6)
]
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
pieces = st.one_of(
    st.sampled_from(_GOOD),
    st.binary(max_size=24),
    st.sampled_from([b"\n", b"\r\n", b"*", b",", b"S,", b"B,1*", b"#c\n", b"S," * 90]),
    st.builds(
        lambda s, t, a, e: proto.frame(f"S,{s},{t},{a},{a},{e},0"),
        st.integers(-2, 2**40),
        st.integers(-2, 2**40),
        st.sampled_from(["1", "nan", "inf", "1e400", "x", ""]),
        st.integers(-(2**31), 2**31),
    ),
)


_PIPE = StreamingPipeline(CFG)
_PIPE_ONE_SAMPLE_SETTLE = StreamingPipeline(
    CFG.with_values(estimator__settle_s=CFG.estimator.sample_period_s)
)


@FUZZ
@given(st.lists(pieces, max_size=12))
def test_live_reader_never_raises_and_counts_every_line(chunks: list[bytes]) -> None:
    _PIPE.reset()
    session = LiveSession(CFG, pipeline=_PIPE)
    for c in chunks:
        session.feed(c)
    session.finish()  # a line the reader still holds (judged by its successor) is judged
    s = session.stats
    # every complete line is exactly one of: sample, comment, boot line, counted reject
    framed = s.rejected_total - s.rejected["overlong"]
    assert s.lines == s.received + s.comments + s.boots + framed
    assert s.received <= sum(c.count(b"S,") for c in chunks)
    p = session.pipeline
    if p.reason == Reason.VALID:
        assert math.isfinite(p.contact_point_m) and math.isfinite(p.force_n)
    json.dumps(s.to_json(), allow_nan=False)


sample = st.tuples(floats, floats, floats, floats, floats)
near = st.tuples(
    st.floats(-1, 100),
    st.floats(-0.1, 0.1),
    st.floats(-0.1, 0.1),
    st.floats(-1, 1),
    st.floats(-1, 1),
)


@FUZZ
@given(st.lists(st.one_of(sample, near), max_size=20), st.floats(0.0, 0.05))
def test_pipeline_never_raises_outputs_finite_or_flagged(rows: list, threshold: float) -> None:
    p = _PIPE_ONE_SAMPLE_SETTLE
    p.reset()
    p.threshold_nm = threshold  # low thresholds reach the estimating phase quickly
    for r in rows:
        phase = p.update(*r)
        assert 0 <= phase <= 4
        if p.reason == Reason.VALID:
            assert math.isfinite(p.contact_point_m) and math.isfinite(p.force_n)
            assert p.force_n > 0
    for e in p.finish():
        json.dumps(e.to_json(), allow_nan=False)  # finite times (see the test below)
        if e.valid:
            assert math.isfinite(e.contact_point_m) and math.isfinite(e.force_n)


def test_pipeline_first_time_not_finite() -> None:
    """Found by the fuzzer: ``update(inf, ...)`` as the first sample used to date the sample
    at ``-inf + T``, so an impact there broke the events JSON; before any valid time the pipeline
    now dates samples k·T."""
    p = StreamingPipeline(CFG, threshold_nm=0.0)
    p.update(math.inf, 0.0, 0.0, 0.0, 0.0)
    for e in p.finish():
        json.dumps(e.to_json(), allow_nan=False)


def _check_reader(path: Path) -> None:
    try:
        rec = read_recording(path, CFG)
    except LogFormatError:
        rec = None
    if rec is not None:
        assert np.all(np.isfinite(rec.t)) and np.all(np.diff(rec.t) > 0)
        rows = list(iter_samples(path, CFG))  # the streaming reader agrees
        assert [r[0] for r in rows] == rec.t.tolist()


csv_alphabet = "0123456789.,-+e\n# nafit"
headers = st.sampled_from(
    [
        "",
        "t,gamma1,gamma2,theta_m\n",
        "t,gamma1,gamma2,theta_m,theta_l,x\n",
        "t,gauge1_raw,gauge2_raw,encoder_counts\n",
        "t,gamma1\n",
    ]
)


@FUZZ
@given(headers, st.text(alphabet=csv_alphabet, max_size=80), st.binary(max_size=4))
def test_csv_readers_raise_only_log_format_error(head: str, body: str, tail: bytes) -> None:
    path = _DIR / "fuzz.csv"
    path.write_bytes((head + body).encode() + tail)
    _check_reader(path)


def _valid_bytes(ext: str) -> bytes:
    rec = Recording.from_arrays(
        [0.0, 0.005, 0.01],
        [-0.008, -0.007, 0.1],
        [-0.004, -0.004, 0.0],
        [0.3, 0.2, 0.1],
        extras={"true_force_n": [0.0, 0.0, 1.0]},
    )
    path = _DIR / f"valid{ext}"
    write_recording(rec, path)
    return path.read_bytes()


_PARQUET = _valid_bytes(".parquet")
_MCAP = _valid_bytes(".mcap")


def _mutate(data: bytes, edits: list[tuple[int, int]], cut: int) -> bytes:
    b = bytearray(data)
    for pos, val in edits:
        b[pos % len(b)] = val
    return bytes(b[: max(0, len(b) - cut)])


edits = st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=6)


@FUZZ
@given(edits, st.integers(0, 64), st.booleans())
def test_parquet_reader_raises_only_log_format_error(ed: list, cut: int, raw: bool) -> None:
    path = _DIR / "fuzz.parquet"
    path.write_bytes(_mutate(_PARQUET, ed, cut) if not raw else bytes(v for _, v in ed))
    _check_reader(path)


@FUZZ
@given(edits, st.integers(0, 64), st.booleans())
def test_mcap_reader_raises_only_log_format_error(ed: list, cut: int, raw: bool) -> None:
    path = _DIR / "fuzz.mcap"
    path.write_bytes(_mutate(_MCAP, ed, cut) if not raw else bytes(v for _, v in ed))
    _check_reader(path)


def test_fuzz_inputs_are_not_trivially_rejected() -> None:
    """The seeds the mutators start from are valid, so mutations explore real parsing."""
    for ext, data in ((".parquet", _PARQUET), (".mcap", _MCAP)):
        path = _DIR / f"seed{ext}"
        path.write_bytes(data)
        assert len(read_recording(path)) == 3
    s = LiveSession(CFG)
    s.feed(b"".join(_GOOD))
    assert s.stats.received == len(_GOOD)
