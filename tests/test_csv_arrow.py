"""The CSV readers' chunk parsers: ``pyarrow.csv`` (when installed) and ``numpy.loadtxt``.

Both parse the plain numeric chunks of a CSV body; everything else (comments, the header,
quoted or odd cells, the chunk where an error is) goes to the row parser. They must give
bit-identical arrays, equal to CPython's ``float`` of every cell (an independent,
correctly rounded reference), and every malformed file must raise the row parser's own
error, naming the line, whichever parser read the chunks before it.
"""

from __future__ import annotations

import math
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError
from beaksense.io import logs
from beaksense.io.formats import read_recording, write_recording
from beaksense.io.provenance import sidecar_path
from beaksense.synthetic import synthetic_grasp

pa = pytest.importorskip("pyarrow")

PARSERS = ("pyarrow", "numpy")


def use_parser(mp: pytest.MonkeyPatch, parser: str) -> None:
    """Make the readers parse every plain chunk with ``parser``; ``"numpy"`` as in a core
    install (``import pyarrow.csv`` fails)."""
    mp.setattr(logs, "ARROW_FROM_BYTES", 0)
    if parser == "numpy":
        mp.setitem(sys.modules, "pyarrow", None)
        mp.setitem(sys.modules, "pyarrow.csv", None)


def read_with(path: Path, parser: str, chunk: int | None = None) -> dict[str, np.ndarray] | str:
    """The columns of a CSV read by ``iter_csv_blocks`` with ``parser``, or its error."""
    with pytest.MonkeyPatch.context() as mp:
        use_parser(mp, parser)
        if chunk is not None:
            mp.setattr(logs, "CHUNK_BYTES", chunk)
        try:
            blocks = list(logs.iter_csv_blocks(path))
        except LogFormatError as exc:
            return str(exc)
    return {k: np.concatenate([b[k] for b in blocks]) for k in blocks[0]}


def bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def assert_bit_identical(a: dict[str, np.ndarray] | str, b: dict[str, np.ndarray] | str) -> None:
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
        return
    assert list(a) == list(b)
    for name in a:
        assert bits(a[name]) == bits(b[name]), name


def reference_columns(text: str) -> dict[str, np.ndarray]:
    """CPython's ``float`` of every cell of a CSV without comments (the reference)."""
    lines = [ln for ln in text.splitlines() if ln]
    header = lines[0].split(",")
    rows = [[float(c) for c in ln.split(",")] for ln in lines[1:]]
    data = np.array(rows, dtype=np.float64).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


# --- logs written by the project's tools ------------------------------------------------


@pytest.fixture(scope="module")
def grasp_log(tmp_path_factory) -> Path:
    rec = synthetic_grasp(SensorConfig(), 0.22, noise_nm=2e-4, seed=4).recording
    path = tmp_path_factory.mktemp("logs") / "grasp.csv"
    write_recording(rec, path, SensorConfig())
    return path


@pytest.fixture(scope="module")
def soak_log(tmp_path_factory) -> Path:
    """The soak benchmark's log (a ``#`` comment line, then millisecond-rounded text),
    long enough for several chunks."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from soak import cycle_body, write_log

    cfg = SensorConfig()
    path = tmp_path_factory.mktemp("logs") / "soak.csv"
    write_log(path, 40_000, cycle_body(cfg), cfg.estimator.sample_period_s)
    return path


@pytest.mark.twin
@pytest.mark.parametrize("log", ["grasp_log", "soak_log"])
def test_both_parsers_read_the_tools_logs_identically(request, log):
    path = request.getfixturevalue(log)
    text = path.read_text(encoding="utf-8")
    body = "\n".join(ln for ln in text.splitlines() if not ln.startswith("#"))
    reference = reference_columns(body)
    for chunk in (None, 4096):  # one chunk per MiB, and many small chunks
        arrow, numpy = read_with(path, "pyarrow", chunk), read_with(path, "numpy", chunk)
        assert_bit_identical(arrow, numpy)
        assert_bit_identical(arrow, reference)
    assert len(reference["t"]) > 400


def test_pyarrow_parses_the_chunks_past_the_threshold(soak_log, monkeypatch):
    # not vacuous: the pyarrow path is taken (and NumPy's is not) when asked for
    calls = []
    real = logs._arrow_rows
    monkeypatch.setattr(logs, "_arrow_rows", lambda *a: calls.append(1) or real(*a))
    monkeypatch.setattr(logs, "ARROW_FROM_BYTES", 0)
    monkeypatch.setattr(logs.np, "loadtxt", None)  # would raise TypeError if called
    assert len(read_with(soak_log, "pyarrow", 1 << 16)["t"]) == 40_000
    assert len(calls) > 10
    # below the threshold, and pyarrow not imported yet: NumPy parses
    assert logs._arrow_csv(0) is None or "pyarrow.csv" in sys.modules
    assert logs._arrow_csv(logs.ARROW_FROM_BYTES) is not None


def test_a_core_install_without_pyarrow_reads_csv(grasp_log, soak_log, monkeypatch):
    use_parser(monkeypatch, "numpy")
    assert logs._arrow_csv(10**12) is None  # the import fails: NumPy parses every chunk
    rec = read_recording(grasp_log)
    assert len(rec) > 100 and rec.config is not None
    reference = reference_columns(grasp_log.read_text(encoding="utf-8"))
    assert bits(rec.gamma1) == bits(reference["gamma1"])
    assert len(read_recording(soak_log)) == 40_000


# --- generated CSVs: every number spelling the format accepts --------------------------

DIGITS = st.text("0123456789", min_size=1, max_size=40)
SPELLED = st.sampled_from(
    [
        *("nan", "NaN", "NAN", "-nan", "+nan", "inf", "-inf", "+inf", "Inf", "INF"),
        *("infinity", "Infinity", "-Infinity", "INFINITY", "iNfInItY"),
        *("-0.0", "-0", "0", "+0.0", "1e-400", "1e400", "-1e400", "1.", ".5", "-.5", "1.e5"),
        *("4.9406564584124654e-324", "2.4703282292062328e-324", "2.4703282292062327e-324"),
        *("1.7976931348623157e308", "1.7976931348623159e308"),
    ]
)


@st.composite
def decimal_texts(draw) -> str:
    """A decimal number: sign, many digits, a point anywhere, an exponent of either case."""
    sign = draw(st.sampled_from(["", "-", "+"]))
    whole = draw(DIGITS)
    frac = draw(st.one_of(st.just(""), DIGITS))
    point = "." if frac or draw(st.booleans()) else ""
    exp = draw(
        st.one_of(
            st.just(""),
            st.builds(
                lambda e, s, n: f"{e}{s}{n}",
                st.sampled_from("eE"),
                st.sampled_from(["", "+", "-"]),
                st.integers(0, 330),
            ),
        )
    )
    return f"{sign}{whole}{point}{frac}{exp}"


CELLS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    decimal_texts(),
    SPELLED,
)


@st.composite
def csv_logs(draw) -> str:
    extras = draw(st.sampled_from([[], ["theta_l"], ["theta_l", "seq_x"]]))
    header = ["t", "gamma1", "gamma2", "theta_m", *extras]
    t = draw(st.floats(-1e3, 1e3))
    lines = [",".join(header)]
    for _ in range(draw(st.integers(1, 60))):
        t = math.nextafter(t, math.inf) if draw(st.booleans()) else t + draw(st.floats(1e-6, 1))
        lines.append(",".join([repr(t), *(draw(CELLS) for _ in header[1:])]))
    end = draw(st.sampled_from(["\n", "\r\n"]))
    return end.join(lines) + draw(st.sampled_from(["", end]))


@pytest.mark.twin
@pytest.mark.filterwarnings("ignore:.*is an integer above 2\\^53")  # big integer cells
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=csv_logs(), chunk=st.sampled_from([256, 1 << 20]))
def test_both_parsers_give_bit_identical_floats_on_generated_csvs(tmp_path_factory, text, chunk):
    path = tmp_path_factory.mktemp("csv") / "log.csv"
    path.write_bytes(text.encode())
    arrow, numpy = read_with(path, "pyarrow", chunk), read_with(path, "numpy", chunk)
    assert_bit_identical(arrow, numpy)
    assert not isinstance(arrow, str), arrow  # every generated file is valid
    assert_bit_identical(arrow, reference_columns(text))


PLAIN_TEXT = st.text(
    alphabet=sorted(set(logs._PLAIN_BYTES.decode()) - set(",\r\n")), min_size=0, max_size=12
)


@pytest.mark.twin
@settings(max_examples=500, deadline=None)
@given(cell=st.one_of(PLAIN_TEXT, CELLS, decimal_texts().map(lambda s: s + "e")))
def test_pyarrow_accepts_a_plain_cell_exactly_when_the_format_does(cell):
    # the chunk parser may refuse more (the row parser then reads the chunk) but never
    # accept a cell the format refuses, nor read it to another float
    import pyarrow.csv as pacsv

    got = logs._arrow_rows((cell + "\n").encode(), 1, pacsv)
    try:
        expected = logs.parse_number(cell)
    except ValueError:
        assert got is None, (cell, got)
        return
    assert got is not None, cell
    assert struct.pack("<d", got[0, 0]) == struct.pack("<d", expected), cell


# --- malformed files: the row parser's errors, naming the line ----------------------------

GOOD = [f"{0.005 * k!r},{0.001 * k!r},-{0.002 * k!r},0.3" for k in range(1, 3000)]
BAD_ROWS = {
    "not a number": ("99.0,0.1,abc,0.3", r"column 'gamma2': 'abc' is not a number"),
    "empty cell": ("99.0,0.1,,0.3", r"column 'gamma2': '' is not a number"),
    "1e": ("99.0,0.1,1e,0.3", r"column 'gamma2': '1e' is not a number"),
    "two points": ("99.0,0.1,1.2.3,0.3", r"column 'gamma2': '1\.2\.3' is not a number"),
    "too many fields": ("99.0,0.1,0.2,0.3,0.4", r"5 fields, the header has 4"),
    "too few fields": ("99.0,0.1,0.2", r"3 fields, the header has 4"),
    "time back": ("0.001,0.1,0.2,0.3", r"column 't': time 0\.001 s is not greater"),
    "time nan": ("nan,0.1,0.2,0.3", r"column 't': time nan is not finite"),
    "time inf": ("inf,0.1,0.2,0.3", r"column 't': time inf is not finite"),
    "quoted": ('99.0,0.1,"x",0.3', r"column 'gamma2': 'x' is not a number"),
}


@pytest.mark.parametrize("case", sorted(BAD_ROWS))
@pytest.mark.parametrize("parser", PARSERS)
def test_malformed_rows_give_the_row_parsers_error_naming_the_line(tmp_path, case, parser):
    row, message = BAD_ROWS[case]
    lines = ["t,gamma1,gamma2,theta_m", *GOOD]
    lines[2500] = row  # line 2501, past several chunks
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.MonkeyPatch.context() as mp:
        use_parser(mp, parser)
        mp.setattr(logs, "CHUNK_BYTES", 4096)
        with pytest.raises(LogFormatError, match=rf"log\.csv:2501: {message}"):
            list(logs.iter_csv_blocks(path))
    # the same message as the row parser alone (iter_log_samples reads row by row)
    with pytest.raises(LogFormatError) as alone:
        list(logs.iter_log_samples(path))
    assert read_with(path, parser, 4096) == str(alone.value)


@pytest.mark.parametrize("parser", PARSERS)
def test_an_integer_above_2_53_still_warns_naming_the_line(tmp_path, parser):
    lines = ["t,gamma1,gamma2,theta_m,seq", *(f"{g},{k}" for k, g in enumerate(GOOD))]
    lines[2000] = lines[2000].rsplit(",", 1)[0] + ",9007199254740993"
    path = tmp_path / "seq.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.MonkeyPatch.context() as mp:
        use_parser(mp, parser)
        mp.setattr(logs, "CHUNK_BYTES", 4096)
        with pytest.warns(Warning, match=r"seq\.csv:2001: column 'seq': 9007199254740993"):
            blocks = list(logs.iter_csv_blocks(path))
    assert sum(len(b["t"]) for b in blocks) == len(GOOD)


@pytest.mark.parametrize("parser", PARSERS)
def test_the_sidecar_checksum_is_checked_as_before(tmp_path, parser):
    rec = synthetic_grasp(SensorConfig(), 0.2, noise_nm=2e-4, seed=5).recording
    path = tmp_path / "g.csv"
    write_recording(rec, path, SensorConfig())
    with pytest.MonkeyPatch.context() as mp:
        use_parser(mp, parser)
        back = read_recording(path)
        assert back.config is not None and bits(back.gamma1) == bits(rec.gamma1)
        data = path.read_bytes()
        assert data.endswith(b"\n") and data[-2:-1].isdigit()
        path.write_bytes(data[:-2] + (b"7" if data[-2:-1] != b"7" else b"8") + b"\n")
        with pytest.raises(LogFormatError, match="sidecar does not belong"):
            read_recording(path)
        sidecar_path(path).unlink()  # without the sidecar the changed CSV reads
        assert read_recording(path).config is None
