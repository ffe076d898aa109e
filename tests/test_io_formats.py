"""Recording formats: lossless round trips, raw-CSV calibration, MCAP topics, clear errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from beaksense.cli import cli
from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError
from beaksense.estimation.pipeline import run_streaming
from beaksense.io.formats import detect_format, iter_samples, read_recording, write_recording
from beaksense.recording import Recording


@pytest.fixture(scope="module")
def sim_rec() -> Recording:
    from beaksense.sim import simulate_grasp

    return simulate_grasp(SensorConfig(), 0.2, math.radians(3.0)).recording


def _same(a: Recording, b: Recording) -> None:
    ca, cb = a.columns(), b.columns()
    assert list(ca) == list(cb)
    for k in ca:
        assert np.array_equal(ca[k], cb[k], equal_nan=True), k


def test_simulated_grasp_csv_mcap_parquet_csv_identical(tmp_path: Path, sim_rec: Recording) -> None:
    write_recording(sim_rec, tmp_path / "a.csv")
    a = read_recording(tmp_path / "a.csv")
    write_recording(a, tmp_path / "b.mcap")
    b = read_recording(tmp_path / "b.mcap")
    write_recording(b, tmp_path / "c.parquet")
    c = read_recording(tmp_path / "c.parquet")
    write_recording(c, tmp_path / "d.csv")
    d = read_recording(tmp_path / "d.csv")
    for r in (a, b, c, d):
        _same(sim_rec, r)
    assert len(d) == len(sim_rec) > 500


def test_convert_cli_chain(tmp_path: Path, sim_rec: Recording) -> None:
    write_recording(sim_rec, tmp_path / "a.csv")
    runner = CliRunner()
    for src, dst in (("a.csv", "b.mcap"), ("b.mcap", "c.parquet"), ("c.parquet", "d.csv")):
        res = runner.invoke(cli, ["convert", str(tmp_path / src), str(tmp_path / dst)])
        assert res.exit_code == 0, res.output
    _same(sim_rec, read_recording(tmp_path / "d.csv"))


@pytest.mark.parametrize("ext", [".csv", ".parquet", ".mcap"])
def test_iter_samples_matches_arrays(tmp_path: Path, sim_rec: Recording, ext: str) -> None:
    path = tmp_path / f"r{ext}"
    write_recording(sim_rec, path)
    rows = np.array(list(iter_samples(path)))
    expect = np.column_stack(
        [sim_rec.t, sim_rec.gamma1, sim_rec.gamma2, sim_rec.theta_m, sim_rec.theta_l]
    )
    assert np.array_equal(rows, expect)


def test_mcap_topics_and_types_via_mcap_reader(tmp_path: Path, sim_rec: Recording) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = tmp_path / "run.mcap"
    write_recording(sim_rec, tmp_path / "a.csv")
    res = CliRunner().invoke(cli, ["estimate", str(tmp_path / "a.csv"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    with out.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        types = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
        assert types["/beaksense/samples"] == "beaksense_msgs/msg/Sample"
        assert types["/beaksense/joint_states"] == "sensor_msgs/msg/JointState"
        assert types["/beaksense/contact_point"] == "geometry_msgs/msg/PointStamped"
        assert types["/beaksense/contact_force"] == "geometry_msgs/msg/WrenchStamped"
        assert types["/beaksense/events"] == "beaksense_msgs/msg/ContactEvent"
        forces = [
            m.wrench.force.z
            for _, _, _, m in reader.iter_decoded_messages(["/beaksense/contact_force"])
        ]
        f.seek(0)
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        events = [
            {"contact_point_m": m.contact_point_m, "force_n": m.force_n}
            for _, _, _, m in reader.iter_decoded_messages(["/beaksense/events"])
        ]
    res = run_streaming(SensorConfig(), sim_rec)
    expect = res.events
    assert len(events) == len(expect) == 1
    assert events[0]["contact_point_m"] == expect[0].contact_point_m
    assert events[0]["force_n"] == expect[0].force_n
    # one force message per valid estimate, the last one the last valid sample's
    assert forces[-1] == res.force_n[res.valid][-1]
    assert len(forces) == expect[0].n_valid_estimates


def test_estimate_json_same_for_every_format(tmp_path: Path, sim_rec: Recording) -> None:
    runner = CliRunner()
    outs = []
    for ext in (".csv", ".parquet", ".mcap"):
        path = tmp_path / f"r{ext}"
        write_recording(sim_rec, path)
        res = runner.invoke(cli, ["estimate", str(path), "--json"])
        assert res.exit_code == 0, res.output
        outs.append(json.loads(res.output))
    expect = run_streaming(SensorConfig(), sim_rec).to_json()
    assert outs == [expect] * 3


def _raw_file(path: Path) -> None:
    path.write_text(
        "# raw board log\n"
        "t,gauge1_raw,gauge2_raw,encoder_counts,seq\n"
        "0.0,2048,1900,100,0\n"
        "0.005,2050,1901,-50,1\n"
        "0.010,2000,1800,0,2\n",
        encoding="utf-8",
    )


def test_raw_csv_calibrated_by_hand(tmp_path: Path) -> None:
    cfg = SensorConfig().with_values(
        calibration__gauge1_gain_nm_per_unit=1e-4,
        calibration__gauge1_offset_units=2000.0,
        calibration__gauge2_gain_nm_per_unit=-2e-4,
        calibration__gauge2_offset_units=1850.0,
        calibration__encoder_counts_per_rev=16.0,
        calibration__gear_ratio=100.0,
        calibration__theta_m_zero_rad=0.1,
    )
    path = tmp_path / "raw.csv"
    _raw_file(path)
    assert detect_format(path) == "raw-csv"
    rec = read_recording(path, cfg)
    rpc = 2 * math.pi / 1600
    assert rec.gamma1 == pytest.approx([48e-4, 50e-4, 0.0], abs=1e-15)
    assert rec.gamma2 == pytest.approx([-100e-4, -102e-4, 100e-4], abs=1e-15)
    assert rec.theta_m == pytest.approx([0.1 + 100 * rpc, 0.1 - 50 * rpc, 0.1], abs=1e-15)
    assert rec.theta_l.tolist() == [0.0, 0.0, 0.0]
    assert rec.extras["seq"].tolist() == [0.0, 1.0, 2.0]
    assert list(iter_samples(path, cfg))[1][1] == pytest.approx(50e-4, abs=1e-15)
    # raw -> log CSV -> raw CSV keeps the raw readings exactly
    write_recording(rec, tmp_path / "si.csv")
    write_recording(read_recording(tmp_path / "si.csv"), tmp_path / "raw2.csv", fmt="raw-csv")
    back = read_recording(tmp_path / "raw2.csv", cfg)
    assert back.extras["gauge1_raw"].tolist() == [2048.0, 2050.0, 2000.0]
    assert back.extras["encoder_counts"].tolist() == [100.0, -50.0, 0.0]


def test_raw_csv_errors_name_line_and_column(tmp_path: Path) -> None:
    p = tmp_path / "bad.csv"
    p.write_text("t,gauge1_raw,gauge2_raw,encoder_counts\n0,1,2,3\n0.1,1,x,3\n")
    with pytest.raises(LogFormatError, match=r"bad.csv:3: column 'gauge2_raw': 'x'"):
        read_recording(p)
    p.write_text("t,gauge1_raw,gauge2_raw\n0,1,2\n")
    with pytest.raises(LogFormatError, match="header lacks column"):
        read_recording(p)


def test_parquet_errors(tmp_path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = tmp_path / "x.parquet"
    pq.write_table(pa.table({"t": [0.0, 0.1], "gamma1": [0.0, 0.0]}), p)
    with pytest.raises(LogFormatError, match="lack gamma2, theta_m"):
        read_recording(p)
    cols = {k: [0.0, 0.1, 0.1] for k in ("gamma1", "gamma2", "theta_m")}
    pq.write_table(pa.table({"t": [0.0, 0.1, 0.1], **cols}), p)
    with pytest.raises(LogFormatError, match=r"row 2: column 't'"):
        read_recording(p)
    p.write_bytes(b"not parquet at all")
    with pytest.raises(LogFormatError, match="not a readable Parquet"):
        read_recording(p)


def test_mcap_errors(tmp_path: Path) -> None:
    p = tmp_path / "x.mcap"
    p.write_bytes(b"\x89MCAP0\r\n garbage")
    with pytest.raises(LogFormatError, match=r"x.mcap"):
        read_recording(p)
    with pytest.raises(LogFormatError, match="unknown recording extension"):
        read_recording(tmp_path / "x.txt")
