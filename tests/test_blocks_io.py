"""Reading recordings in blocks gives the row parser's values and errors, and every
reading mode of ``beaksense estimate`` finds the same events."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from beaksense.cli import cli
from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError
from beaksense.io import logs
from beaksense.io.formats import iter_blocks, read_recording, write_recording
from beaksense.recording import Recording
from beaksense.synthetic import synthetic_grasp

GOOD_CELLS = st.one_of(
    st.floats(-1e3, 1e3).map(repr),
    st.sampled_from(["nan", "inf", "-inf", "Infinity", "1e5", "1.", ".5", "-0"]),
)
ODD_CELLS = st.sampled_from([" 1", "1_0", "", "abc", "nan(1)", '"2"', "1e"])


@st.composite
def csv_texts(draw) -> str:
    lines = draw(st.lists(st.sampled_from(["# note", ""]), max_size=2))
    lines.append("t,gamma1,gamma2,theta_m")
    t = 0.0
    for _ in range(draw(st.integers(0, 40))):
        kind = draw(st.sampled_from(["row"] * 40 + ["odd", "bad_t", "short", "comment", "blank"]))
        if kind == "comment":
            lines.append("# mid-file comment")
        elif kind == "blank":
            lines.append("")
        else:
            t += draw(
                st.sampled_from([0.005, 0.005, 0.005, -0.01]) if kind == "bad_t" else st.just(0.005)
            )
            cells = [repr(round(t, 6)), *(draw(GOOD_CELLS) for _ in range(3))]
            if kind == "odd":
                cells[draw(st.integers(1, 3))] = draw(ODD_CELLS)
            if kind == "short":
                cells = cells[:3]
            lines.append(",".join(cells))
    end = draw(st.sampled_from(["\n", "\r\n"]))
    return end.join(lines) + draw(st.sampled_from(["", end]))


def _rows(path: Path) -> np.ndarray | str:
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            reader = logs.CsvSampleReader(handle, str(path))
            rows = list(reader)
        return np.array(rows, dtype=float).reshape(-1, 4) if rows else "empty"
    except LogFormatError as exc:
        return str(exc)


def _blocks(path: Path) -> np.ndarray | str:
    try:
        parts = [np.column_stack(list(b.values())) for b in logs.iter_csv_blocks(path)]
        return np.vstack(parts)
    except LogFormatError as exc:
        return "empty" if str(exc).endswith("header only, no samples") else str(exc)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=csv_texts(), chunk=st.sampled_from([16, 64, 1 << 20]))
def test_block_reader_equals_row_parser(tmp_path_factory, text, chunk, monkeypatch_module):
    monkeypatch_module.setattr(logs, "CHUNK_BYTES", chunk)
    path = tmp_path_factory.mktemp("csv") / "log.csv"
    path.write_bytes(text.encode())
    rows, blocks = _rows(path), _blocks(path)
    if isinstance(rows, str) or isinstance(blocks, str):
        assert rows == blocks
    else:
        np.testing.assert_array_equal(blocks, rows)


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_error_names_the_line_in_a_later_chunk(tmp_path, monkeypatch):
    monkeypatch.setattr(logs, "CHUNK_BYTES", 256)
    lines = ["t,gamma1,gamma2,theta_m"] + [f"{0.005 * k!r},0.1,0.2,0.3" for k in range(200)]
    lines[150] = "0.5,0.1,abc,0.3"
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        LogFormatError, match=r"log.csv:151: column 'gamma2': 'abc' is not a number"
    ):
        list(logs.iter_csv_blocks(path))


@pytest.fixture(scope="module")
def grasp() -> Recording:
    return synthetic_grasp(SensorConfig(), 0.22, noise_nm=2e-4, seed=4).recording


@pytest.mark.parametrize("ext", [".csv", ".parquet", ".mcap"])
def test_blocks_concatenate_to_the_whole_recording(tmp_path, grasp, ext):
    path = tmp_path / f"g{ext}"
    write_recording(grasp, path)
    whole = read_recording(path)
    blocks = list(iter_blocks(path))
    for name in ("t", "gamma1", "gamma2", "theta_m", "theta_l"):
        got = np.concatenate([getattr(b, name) for b in blocks])
        np.testing.assert_array_equal(got, getattr(whole, name), err_msg=name)


@pytest.mark.parametrize("ext", [".csv", ".parquet", ".mcap", "raw.csv"])
def test_every_reading_mode_finds_the_same_events(tmp_path, grasp, ext):
    path = tmp_path / f"g{ext}"
    cfg = SensorConfig()
    write_recording(grasp, path, cfg, fmt="raw-csv" if ext == "raw.csv" else None)
    runner = CliRunner()
    docs = []
    for mode in ("--blocks", "--streaming", "--batch"):
        res = runner.invoke(cli, ["estimate", str(path), "--json", mode])
        assert res.exit_code == 0, res.output
        docs.append(json.loads(res.output))
    assert docs[0] == docs[1] == docs[2]
    (event,) = docs[0]["events"]
    assert event["valid"] and event["contact_point_m"] == pytest.approx(0.22, abs=2e-3)


def test_mcap_out_carries_samples_estimates_and_events(tmp_path, grasp):
    from beaksense.io.mcap_io import mcap_summary

    log = tmp_path / "g.csv"
    write_recording(grasp, log)
    counts = {}
    for mode in ("--blocks", "--streaming"):
        out = tmp_path / f"est{mode}.mcap"
        res = CliRunner().invoke(cli, ["estimate", str(log), "--out", str(out), mode])
        assert res.exit_code == 0, res.output
        counts[mode] = {topic: n for topic, _, n in mcap_summary(out)}
        back = read_recording(out)
        np.testing.assert_array_equal(back.gamma1, grasp.gamma1)
    assert counts["--blocks"]["/beaksense/events"] == 1
    for topic in ("/beaksense/contact_point", "/beaksense/phase", "/beaksense/events"):
        assert counts["--blocks"][topic] == counts["--streaming"][topic] > 0, topic


def test_bad_row_in_blocks_is_a_clear_error(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,gamma1,gamma2,theta_m\n0,0,0,0\n0.005,0,0\n")
    res = CliRunner().invoke(cli, ["estimate", str(path)])
    assert res.exit_code != 0
    assert "bad.csv:3: 3 fields, the header has 4" in res.output


def test_whole_reads_are_equal_to_row_reads(tmp_path, grasp):
    path = tmp_path / "g.csv"
    write_recording(grasp, path)
    with path.open(newline="") as handle:
        rows = np.array(list(logs.CsvSampleReader(handle, str(path))), dtype=float)
    rec = logs.read_log_csv(path)
    np.testing.assert_array_equal(rec.gamma2, rows[:, 2])
    assert math.isclose(rec.t[-1], rows[-1, 0])
