"""The log CSV: bad input names the line and column; round trips are lossless."""

from __future__ import annotations

import numpy as np
import pytest

from beaksense.errors import LogFormatError
from beaksense.io.logs import iter_log_samples, read_log_csv, write_log_csv
from beaksense.synthetic import synthetic_grasp

GOOD = "t,gamma1,gamma2,theta_m,theta_l\n0.0,-0.008,-0.004,0.3,0.0\n0.005,-0.008,-0.004,0.3,0.0\n"


def write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_round_trip_is_lossless(cfg, tmp_path):
    rec = synthetic_grasp(cfg, 0.2, noise_nm=1e-4, seed=3).recording
    p = tmp_path / "g.csv"
    write_log_csv(rec, p, comments=["a comment"])
    back = read_log_csv(p)
    for name, col in rec.columns().items():
        np.testing.assert_array_equal(back.columns()[name], col)
    rows = list(iter_log_samples(p))
    assert len(rows) == len(rec) and rows[7][1] == rec.gamma1[7]


def test_theta_l_is_optional_and_extras_are_kept(tmp_path):
    p = write(tmp_path, "t,gamma1,gamma2,theta_m,note\n0,1,2,3,9\n1,1,2,3,8\n")
    rec = read_log_csv(p)
    np.testing.assert_array_equal(rec.theta_l, [0.0, 0.0])
    np.testing.assert_array_equal(rec.extras["note"], [9.0, 8.0])


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", r"log\.csv: file is empty"),
        ("# only a comment\n", "file is empty"),
        ("t,gamma1,gamma2,theta_m\n", "header only"),
        ("t,gamma1,theta_m\n0,1,2\n", r"log\.csv:1: header lacks column\(s\) gamma2"),
        (
            "t,gamma1,gamma2,theta_m\n0,1,2,3\n0.005,1,abc,3\n",
            r"log\.csv:3: column 'gamma2': 'abc' is not a number",
        ),
        (
            "t,gamma1,gamma2,theta_m\n0,1,2,3\n0.005,1,,3\n",
            r":3: column 'gamma2': '' is not a number",
        ),
        ("t,gamma1,gamma2,theta_m\n0,1,2,3\n0,1,2,3\n", r"log\.csv:3: column 't'.*not greater"),
        ("t,gamma1,gamma2,theta_m\n1,1,2,3\n0.5,1,2,3\n", r":3: column 't'.*not greater"),
        ("t,gamma1,gamma2,theta_m\nnan,1,2,3\n", r":2: column 't': time nan is not finite"),
        ("t,gamma1,gamma2,theta_m\n0,1,2\n", r":2: 3 fields, the header has 4"),
        ("t,gamma1,gamma1,gamma2,theta_m\n0,1,2,3,4\n", "duplicated column"),
    ],
)
def test_bad_logs_name_file_line_and_column(tmp_path, text, pattern):
    p = write(tmp_path, text)
    with pytest.raises(LogFormatError, match=pattern):
        read_log_csv(p)
    with pytest.raises(LogFormatError, match=pattern):
        list(iter_log_samples(p))


def test_missing_file(tmp_path):
    with pytest.raises(LogFormatError, match="no such log file"):
        read_log_csv(tmp_path / "nope.csv")


def test_nan_signal_cells_are_allowed(tmp_path):
    p = write(tmp_path, "t,gamma1,gamma2,theta_m\n0,nan,2,3\n1,1,inf,3\n")
    rec = read_log_csv(p)
    assert np.isnan(rec.gamma1[0]) and np.isinf(rec.gamma2[1])


def test_a_byte_order_mark_is_read_as_excel_writes_it(tmp_path):
    """Excel's "CSV UTF-8" starts the file with a byte-order mark: both readers skip it."""
    from beaksense.io.formats import read_recording
    from beaksense.io.rawcsv import read_raw_csv

    p = tmp_path / "bom.csv"
    p.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert read_log_csv(p).t.tolist() == [0.0, 0.005]
    assert [row[0] for row in iter_log_samples(p)] == [0.0, 0.005]
    assert len(read_recording(p)) == 2
    raw = tmp_path / "raw.csv"
    raw.write_bytes(b"\xef\xbb\xbft,gauge1_raw,gauge2_raw,encoder_counts\n0,1,2,3\n0.005,1,2,3\n")
    assert len(read_raw_csv(raw)) == 2


@pytest.mark.parametrize("name", ["a,b", "two\nlines", ' "q"', " padded ", "", "#note"])
def test_a_column_name_the_header_cannot_carry_is_refused_before_writing(cfg, tmp_path, name):
    rec = synthetic_grasp(cfg, 0.2, seed=1).recording
    bad = type(rec).from_arrays(
        rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l, extras={name: rec.t}
    )
    out = tmp_path / "out.csv"
    with pytest.raises(LogFormatError, match="CSV header cannot carry it"):
        write_log_csv(bad, out)
    assert list(tmp_path.iterdir()) == []  # nothing written, no temporary file left


def test_every_column_of_a_simulated_log_has_a_unit(tmp_path):
    """The units in the sidecar (and Parquet's field metadata) cover the ground truth."""
    import pyarrow.parquet as pq

    from beaksense.compat import tomllib
    from beaksense.config import SensorConfig
    from beaksense.io.formats import write_recording
    from beaksense.sim.scenarios import TRUTH_COLUMNS, simulate_grasp
    from beaksense.sim.simulator import SimulationParams

    sim = simulate_grasp(
        SensorConfig(), 0.2, 0.05, params=SimulationParams(n_elements=12), duration_s=0.8
    )
    write_log_csv(sim.recording, tmp_path / "s.csv")
    units = tomllib.loads((tmp_path / "s.csv.toml").read_text())["beaksense"]["units"]
    assert set(TRUTH_COLUMNS) <= set(units)
    assert all(units[name] for name in units), units
    assert units["true_force_n"] == "N" and units["true_theta_m"] == "rad"
    assert units["true_contact_point_m"] == "m" and units["true_contact"] == "1"
    write_recording(sim.recording, tmp_path / "s.parquet")
    schema = pq.read_schema(tmp_path / "s.parquet")
    assert schema.field("true_gamma1").metadata[b"unit"].decode() == "N·m"
