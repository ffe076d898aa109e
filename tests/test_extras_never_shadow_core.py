"""Extras never shadow core columns: every writer refuses, before writing anything, an
extra named like a core column (``t``, ``gamma1``, ``gamma2``, ``theta_m``, ``theta_l``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from beaksense.errors import BeaksenseError, LogFormatError
from beaksense.io.formats import convert_recording, write_blocks, write_recording
from beaksense.io.logs import write_log_csv
from beaksense.io.mcap_io import McapRecordingWriter, write_mcap
from beaksense.io.parquet import ParquetBlockWriter, write_parquet
from beaksense.io.rawcsv import write_raw_csv
from beaksense.recording import CORE_COLUMNS, Recording, check_extra_names

N = 6


def _recording(extras: dict[str, np.ndarray]) -> Recording:
    t = np.arange(N) * 0.005
    return Recording.from_arrays(
        t, np.full(N, 0.01), np.full(N, 0.02), np.full(N, 0.3), extras=extras, source="rec"
    )


def _files(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


#: (test id, what the message says cannot be written, writer)
WRITERS = [
    ("write_recording-csv", "a CSV", lambda rec, d: write_recording(rec, d / "out.csv")),
    (
        "write_recording-raw-csv",
        "a raw CSV",
        lambda rec, d: write_recording(rec, d / "out.csv", fmt="raw-csv"),
    ),
    ("write_recording-parquet", "Parquet", lambda rec, d: write_recording(rec, d / "o.parquet")),
    ("write_recording-mcap", "MCAP", lambda rec, d: write_recording(rec, d / "out.mcap")),
    ("write_log_csv", "a CSV", lambda rec, d: write_log_csv(rec, d / "out.csv")),
    ("write_raw_csv", "a raw CSV", lambda rec, d: write_raw_csv(rec, d / "out.csv")),
    ("write_parquet", "Parquet", lambda rec, d: write_parquet(rec, d / "out.parquet")),
    ("write_mcap", "MCAP", lambda rec, d: write_mcap(rec, d / "out.mcap")),
]


@pytest.mark.parametrize("name", CORE_COLUMNS)
@pytest.mark.parametrize(("fmt", "writer"), [w[1:] for w in WRITERS], ids=[w[0] for w in WRITERS])
def test_every_writer_refuses_a_core_name_and_writes_nothing(
    tmp_path: Path, fmt: str, writer, name: str
) -> None:
    rec = _recording({name: np.full(N, 7.0), "other": np.zeros(N)})
    with pytest.raises(LogFormatError) as info:
        writer(rec, tmp_path)
    message = str(info.value)
    assert f"cannot write {fmt}: extra column {name!r} of rec" in message
    assert "core column" in message
    assert _files(tmp_path) == []  # no file, no temporary file, no sidecar


def test_existing_output_is_left_as_it_was(tmp_path: Path) -> None:
    for ext in ("csv", "parquet", "mcap"):
        out = tmp_path / f"old.{ext}"
        out.write_bytes(b"precious")
        with pytest.raises(LogFormatError, match="cannot write"):
            write_recording(_recording({"gamma1": np.zeros(N)}), out)
        assert out.read_bytes() == b"precious"
    assert _files(tmp_path) == ["old.csv", "old.mcap", "old.parquet"]


def test_block_writers_refuse_before_creating_the_file(tmp_path: Path) -> None:
    rec = _recording({"theta_l": np.zeros(N)})
    with (
        pytest.raises(LogFormatError, match="cannot write Parquet"),
        ParquetBlockWriter(tmp_path / "b.parquet") as writer,
    ):
        writer.write(rec)
    with pytest.raises(LogFormatError, match="cannot write MCAP"):
        McapRecordingWriter(tmp_path / "b.mcap", ["seq", "t"])
    with pytest.raises(LogFormatError, match="duplicated extra column"):
        McapRecordingWriter(tmp_path / "b.mcap", ["seq", "seq"])
    with pytest.raises(LogFormatError, match="cannot write a CSV"):
        write_blocks([_recording({}), rec], tmp_path / "b.csv")
    assert _files(tmp_path) == []


def test_a_later_block_with_a_core_name_leaves_no_file(tmp_path: Path) -> None:
    good = _recording({"x_m": np.zeros(N)})
    bad = _recording({"t": np.zeros(N)})
    for ext in ("csv", "parquet"):
        with pytest.raises(LogFormatError, match="extra column 't'"):
            write_blocks([good, bad], tmp_path / f"two.{ext}")
    assert _files(tmp_path) == []


def test_raw_csv_refuses_some_raw_columns_without_the_others(tmp_path: Path) -> None:
    rec = _recording({"gauge1_raw": np.zeros(N)})
    with pytest.raises(LogFormatError, match="gauge1_raw but not gauge2_raw, encoder_counts"):
        write_raw_csv(rec, tmp_path / "raw.csv")
    assert _files(tmp_path) == []


def test_dataframe_and_columns_refuse_a_core_name() -> None:
    pytest.importorskip("pandas")
    rec = _recording({"gamma2": np.zeros(N)})
    with pytest.raises(LogFormatError, match="cannot make a DataFrame: extra column 'gamma2'"):
        rec.to_dataframe()
    with pytest.raises(LogFormatError, match="cannot list the columns"):
        rec.columns()


def test_non_str_extra_name_is_refused() -> None:
    with pytest.raises(LogFormatError, match="has a int name"):
        check_extra_names([3], "write Parquet")


def test_mcap_from_another_writer_with_a_core_extra_converts_with_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An MCAP whose metadata names an extra ``gamma1`` (another writer) is still read for
    estimation; converting it is refused, naming the extra and the format."""
    from beaksense.io import mcap_io, mcap_writer

    monkeypatch.setattr(mcap_writer, "check_extra_names", lambda *args: None)
    write_mcap(_recording({"gamma1": np.full(N, 7.0)}), tmp_path / "other.mcap")
    monkeypatch.undo()
    rec = mcap_io.read_mcap(tmp_path / "other.mcap")
    np.testing.assert_array_equal(rec.gamma1, np.full(N, 0.01))  # the core column
    with pytest.raises(BeaksenseError, match="cannot write a CSV: extra column 'gamma1'"):
        convert_recording(tmp_path / "other.mcap", tmp_path / "out.csv")
    assert _files(tmp_path) == ["other.mcap"]


def test_other_extras_still_round_trip(tmp_path: Path) -> None:
    from beaksense.io.formats import read_recording

    rec = _recording({"seq": np.arange(N, dtype=float), "true_force_n": np.ones(N)})
    for ext in ("csv", "parquet", "mcap"):
        path = tmp_path / f"ok.{ext}"
        write_recording(rec, path)
        back = read_recording(path)
        assert list(back.extras) == ["seq", "true_force_n"]
        np.testing.assert_array_equal(back.gamma1, rec.gamma1)
