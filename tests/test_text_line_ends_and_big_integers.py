"""Text recordings with old-Mac line ends (a lone ``\\r``) are read like any other, and
integers that float64 cannot hold exactly (above 2^53, e.g. a 64-bit ``seq``) are read with
a warning naming the file, the line or row and the column, never silently rounded."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from beaksense.errors import BeaksenseWarning, LogFormatError
from beaksense.io.formats import iter_blocks, iter_samples, read_recording
from beaksense.recording import Recording

HEADER = "t,gamma1,gamma2,theta_m,theta_l"
ROWS = [HEADER] + [f"{i * 0.005!r},{i * 1e-4!r},-0.004,0.35,0.0" for i in range(3000)]
BIG = 2**53 + 1  # the first integer float64 cannot hold: it reads as 2^53


def _write(path: Path, rows: list[str], end: str) -> Path:
    path.write_bytes((end.join(rows) + end).encode())
    return path


@pytest.mark.parametrize("end", ["\r", "\r\n"])
def test_lone_cr_and_crlf_read_like_lf(tmp_path: Path, end: str) -> None:
    want = read_recording(_write(tmp_path / "lf.csv", ROWS, "\n"))
    path = _write(tmp_path / "other.csv", ROWS, end)
    got = read_recording(path)
    assert len(got) == 3000
    for a, b in zip(got.columns().values(), want.columns().values(), strict=True):
        np.testing.assert_array_equal(a, b)
    assert len(list(iter_samples(path))) == 3000
    assert sum(len(b) for b in iter_blocks(path)) == 3000


def test_lone_cr_raw_csv_and_comments(tmp_path: Path) -> None:
    rows = ["# a comment", "t,gauge1_raw,gauge2_raw,encoder_counts", "0.0,1,2,3", "0.005,1,2,4"]
    rec = read_recording(_write(tmp_path / "raw.csv", rows, "\r"))
    np.testing.assert_array_equal(rec.extras["encoder_counts"], [3.0, 4.0])


def test_lone_cr_errors_name_the_line(tmp_path: Path) -> None:
    rows = ROWS[:10]
    rows[4] = "0.02,abc,0,0,0"
    with pytest.raises(LogFormatError, match=r"bad\.csv:5: column 'gamma1': 'abc' is not"):
        read_recording(_write(tmp_path / "bad.csv", rows, "\r"))


def test_lone_cr_from_standard_input(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from beaksense.cli.main import cli

    data = ("\r".join(ROWS[:50]) + "\r").encode()
    out = tmp_path / "out.csv"
    result = CliRunner().invoke(cli, ["convert", "-", str(out)], input=data)
    assert result.exit_code == 0, result.output
    assert out.read_text() == "\n".join(ROWS[:50]) + "\n"


def _seq_rows(values: list[int]) -> list[str]:
    return ["t,gamma1,gamma2,theta_m,seq"] + [
        f"{i * 0.005!r},0.0,0.0,0.0,{v}" for i, v in enumerate(values)
    ]


def test_csv_integer_above_2_53_warns_with_line_and_column(tmp_path: Path) -> None:
    path = _write(tmp_path / "seq.csv", _seq_rows([2**53, BIG, BIG + 2]), "\n")
    with pytest.warns(BeaksenseWarning) as record:
        rec = read_recording(path)
    messages = [str(w.message) for w in record]
    assert len(messages) == 1  # once per column
    assert messages[0].startswith(f"{path}:3: column 'seq': {BIG} is an integer above 2^53")
    assert f"read as {2**53}" in messages[0]
    assert rec.extras["seq"][1] == float(BIG)  # rounded, as said


def test_csv_exact_integers_and_floats_do_not_warn(tmp_path: Path) -> None:
    rows = [*_seq_rows([2**53, 2**53 + 2, 2**60]), "0.015,0,0,0,1e300", "0.02,0,0,0,inf"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = read_recording(_write(tmp_path / "ok.csv", rows, "\n"))
    assert rec.extras["seq"][2] == 2.0**60


def test_parquet_and_dataframe_int64_above_2_53_warn(tmp_path: Path) -> None:
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    seq = np.array([1, BIG, 7], dtype=np.int64)
    cols = {"t": [0.0, 0.005, 0.01], "gamma1": [0.0] * 3, "gamma2": [0.0] * 3}
    cols["theta_m"] = [0.0] * 3
    pq.write_table(pa.table({**cols, "seq": seq}), tmp_path / "s.parquet")
    with pytest.warns(BeaksenseWarning, match=rf"s\.parquet: row 1: column 'seq': {BIG} is"):
        read_recording(tmp_path / "s.parquet")
    pq.write_table(
        pa.table({**cols, "seq": pa.array([2**64 - 1, 0, 1], pa.uint64())}), tmp_path / "u.parquet"
    )
    with pytest.warns(BeaksenseWarning, match=rf"row 0: column 'seq': {2**64 - 1} is"):
        read_recording(tmp_path / "u.parquet")
    pd = pytest.importorskip("pandas")
    with pytest.warns(BeaksenseWarning, match=rf"<DataFrame>: row 1: column 'seq': {BIG}"):
        Recording.from_dataframe(pd.DataFrame({**cols, "seq": seq}))
