"""The sensor travels with its data: configuration and version in every file beaksense
writes, used by default, checked against ``--config``; partial configuration files; the
template; Parquet integrity (page checksums, footer digest, duplicate columns)."""

from __future__ import annotations

import itertools
import json
import re
import warnings

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from beaksense import __version__
from beaksense.cli import cli
from beaksense.compat import tomllib
from beaksense.config import (
    SensorConfig,
    config_from_mapping,
    config_template,
    config_to_toml,
    load_config,
)
from beaksense.errors import BeaksenseError, ConfigError, ConfigWarning, LogFormatError
from beaksense.io.formats import read_provenance, read_recording, write_recording
from beaksense.io.parquet import read_parquet, write_parquet
from beaksense.io.provenance import (
    check_config_agrees,
    config_differences,
    config_from_metadata,
    config_to_metadata,
    sidecar_path,
)
from beaksense.recording import Recording

#: A 200 mm rod of 4 g (not the prototype), with the other alternative keys.
ROD = SensorConfig().with_values(
    beam__length_m=0.2,
    beam__linear_density_kg_m=0.02,
    beam__second_moment_m4=1.5e-11,
    estimator__method="paper",
    calibration__gauge1_gain_nm_per_unit=0.5,
)
ROD_TOML = "[beam]\nlength_m = 0.2\nmass_kg = 0.004\n"
PROTO_TOML = "[beam]\nlength_m = 0.3\nmass_kg = 0.0055\n"


def small_recording(n: int = 40, seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    cols = [rng.normal(size=n) for _ in range(4)]
    return Recording.from_arrays(np.arange(n) * 0.005, *cols, extras={"seq": np.arange(n)})


# --- the metadata document ---------------------------------------------------------------


def test_metadata_round_trip_is_exact_and_names_the_version():
    text = config_to_metadata(ROD)
    doc = tomllib.loads(text)  # an independent parser reads it
    assert doc["beaksense"]["version"] == __version__
    assert doc["beam"]["linear_density_kg_m"] == 0.02 and "mass_kg" not in doc["beam"]
    back = config_from_metadata(text, "run.parquet")
    for section in ("beam", "gauges", "estimator", "environment", "calibration"):
        assert getattr(back, section) == getattr(ROD, section)
    assert back.source == "run.parquet (recorded configuration)"


def test_every_key_survives_the_toml_text():
    cfg = SensorConfig().with_values(estimator__settle_s=0.1 + 0.2, environment__gravity_m_s2=9.8)
    back = config_from_mapping(tomllib.loads(config_to_toml(cfg)), "x")
    assert back == SensorConfig(
        **{
            s: getattr(cfg, s)
            for s in ("beam", "gauges", "estimator", "environment", "calibration")
        },
        source="x",
    )
    assert back.estimator.settle_s == 0.1 + 0.2  # repr precision, not 0.3


# --- the check against the user's configuration -----------------------------------------


def user(text: str, name: str = "user.toml") -> SensorConfig:
    return config_from_mapping(tomllib.loads(text), name)


def test_disagreeing_config_is_an_error_naming_every_key():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mine = user(PROTO_TOML + "[calibration]\ngear_ratio = 100.0\n")
    with pytest.raises(ConfigError) as info:
        check_config_agrees(ROD, mine)
    msg = str(info.value)
    for part in ("user.toml", "length_m = 0.3 (recording: 0.2)", "mass_kg", "gear_ratio"):
        assert part in msg
    assert "--force" in msg


def test_force_warns_and_uses_the_users_values():
    mine = user(PROTO_TOML)
    with pytest.warns(ConfigWarning, match="length_m"):
        cfg = check_config_agrees(ROD, mine, force=True)
    assert cfg.length_m == 0.3 and cfg.beam.mass == 0.0055
    assert cfg.beam.second_moment == ROD.beam.second_moment  # not stated: the recording's


def test_estimator_keys_are_the_users_choice_and_unstated_keys_the_recordings():
    cfg = check_config_agrees(ROD, user('[estimator]\nmethod = "beaksense"\nsettle_s = 0.2\n'))
    assert cfg.estimator.method == "beaksense" and cfg.estimator.settle_s == 0.2
    assert cfg.beam == ROD.beam and cfg.calibration == ROD.calibration


def test_alternative_keys_agree_through_the_quantity_they_give():
    # the recording states ρ = 0.02 kg/m on L = 0.2 m: a mass of 0.004 kg is the same beam
    assert config_differences(ROD, user("[beam]\nmass_kg = 0.004\n")) == []
    assert config_differences(ROD, user("[beam]\nmass_kg = 0.0041\n")) == [
        "[beam] mass_kg = 0.0041 (recording: 0.004)"
    ]


def test_sample_period_is_a_sensor_key():
    msg = config_differences(ROD, user("[estimator]\nsample_period_s = 0.001\n"))
    assert msg == ["[estimator] sample_period_s = 0.001 (recording: 0.005)"]


def test_no_recorded_config_gives_the_users_or_the_prototype():
    mine = user(PROTO_TOML)
    assert check_config_agrees(None, mine) is mine
    assert check_config_agrees(None, None) == SensorConfig()
    assert check_config_agrees(ROD, None) is ROD


# --- files carry it ----------------------------------------------------------------------


@pytest.mark.parametrize("ext", ["csv", "parquet"])
def test_files_carry_the_configuration(tmp_path, ext):
    path = tmp_path / f"run.{ext}"
    write_recording(small_recording(), path, ROD)
    prov = read_provenance(path)
    assert prov.version == __version__ and prov.config.beam == ROD.beam
    assert prov.config.estimator == ROD.estimator and prov.units["gamma1"] == "N·m"
    assert read_recording(path).config.calibration == ROD.calibration


def test_csv_sidecar_is_plain_toml_and_the_csv_plain_csv(tmp_path):
    path = tmp_path / "run.csv"
    write_recording(small_recording(), path, ROD, comments=["from the test"])
    assert sidecar_path(path).name == "run.csv.toml"
    doc = tomllib.loads(sidecar_path(path).read_text(encoding="utf-8"))
    assert doc["beaksense"]["version"] == __version__
    assert doc["beaksense"]["comments"] == ["from the test"]
    assert doc["beam"]["length_m"] == 0.2
    assert path.read_text().splitlines()[0] == "t,gamma1,gamma2,theta_m,theta_l,seq"


def test_raw_csv_is_calibrated_with_its_own_configuration(tmp_path):
    rec = small_recording()
    path = tmp_path / "raw.csv"
    write_recording(rec, path, ROD, fmt="raw-csv")
    back = read_recording(path)  # no cfg: the recorded gain 0.5, not the prototype's 1.0
    np.testing.assert_allclose(back.gamma1, rec.gamma1, rtol=1e-12, atol=1e-15)


def test_a_sidecar_left_beside_a_changed_csv_is_an_error(tmp_path):
    path = tmp_path / "run.csv"
    write_recording(small_recording(), path, ROD)
    with path.open("a") as handle:
        handle.write("1.0,0,0,0,0,0\n")
    with pytest.raises(LogFormatError, match=r"run.csv.toml.*does not belong to .*run.csv"):
        read_recording(path)


def test_old_logs_with_comment_lines_and_no_sidecar_still_read(tmp_path):
    path = tmp_path / "old.csv"
    path.write_text("# an old log\nt,gamma1,gamma2,theta_m\n0.0,1,2,3\n0.005,1,2,3\n")
    rec = read_recording(path)
    assert len(rec) == 2 and rec.config is None and read_provenance(path) is None


# --- the command line --------------------------------------------------------------------


@pytest.fixture(scope="module")
def rod_log(tmp_path_factory):
    """A grasp at 180 mm on a 200 mm rod, written by ``synthesize --config rod.toml``."""
    d = tmp_path_factory.mktemp("rod")
    (d / "rod.toml").write_text(ROD_TOML)
    (d / "proto.toml").write_text(PROTO_TOML)
    r = CliRunner().invoke(
        cli,
        [
            "synthesize",
            "--config",
            str(d / "rod.toml"),
            "--contact-mm",
            "180",
            "--out",
            str(d / "rod.csv"),
        ],
    )
    assert r.exit_code == 0, r.output
    return d


def test_estimate_uses_the_recorded_configuration(rod_log):
    r = CliRunner().invoke(cli, ["estimate", str(rod_log / "rod.csv"), "--json"])
    assert r.exit_code == 0, r.output
    (event,) = json.loads(r.stdout)["events"]
    assert event["valid"] and abs(event["contact_point_m"] - 0.180) < 1e-3


def test_estimate_with_a_disagreeing_config_fails_naming_the_keys(rod_log):
    args = ["estimate", str(rod_log / "rod.csv"), "--config", str(rod_log / "proto.toml")]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "length_m = 0.3 (recording: 0.2)" in r.output and "mass_kg" in r.output
    r = CliRunner().invoke(cli, [*args, "--force"])
    assert r.exit_code == 0 and "warning:" in r.stderr and "length_m" in r.stderr
    assert "# sensor configuration: " in r.stdout and "with " in r.stdout  # the user's keys


def test_convert_and_info_keep_and_show_the_configuration(rod_log, tmp_path):
    out = tmp_path / "rod.parquet"
    r = CliRunner().invoke(cli, ["convert", str(rod_log / "rod.csv"), str(out)])
    assert r.exit_code == 0, r.output
    assert read_provenance(out).config.length_m == 0.2
    r = CliRunner().invoke(cli, ["info", str(out)])
    assert "recorded by beaksense" in r.output and "L = 200 mm" in r.output


# --- partial files, the geometry warning, with_values --------------------------------------


@pytest.mark.parametrize(
    "text",
    ["", "[gauges]\n", "[estimator]\nsettle_s = 0.2\n", "[calibration]\ngear_ratio = 100.0\n"],
)
def test_any_subset_of_sections_loads(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cfg = load_config(p)
    assert cfg.beam == SensorConfig().beam


@pytest.mark.parametrize(
    "key", ["length_m = 0.2", "diameter_m = 0.005", "second_moment_m4 = 2e-11"]
)
def test_geometry_without_mass_warns_naming_both(tmp_path, key):
    p = tmp_path / "c.toml"
    p.write_text(f"[beam]\n{key}\n")
    with pytest.warns(ConfigWarning, match=r"without mass_kg or linear_density_kg_m"):
        cfg = load_config(p)
    assert cfg.beam.mass == 0.0055
    p.write_text(f"[beam]\n{key}\nmass_kg = 0.004\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_config(p).beam.mass == 0.004


def test_with_values_resolves_alternatives_like_the_loader():
    cfg = SensorConfig().with_values(beam__linear_density_kg_m=0.02)
    assert cfg.beam.mass_kg is None and cfg.linear_density_kg_m == 0.02
    back = cfg.with_values(beam__mass_kg=0.006)
    assert back.beam.linear_density_kg_m is None and back.beam.mass == 0.006
    with pytest.warns(ConfigWarning, match="second_moment_m4"):
        cfg = SensorConfig().with_values(beam__second_moment_m4=2e-11)
    assert cfg.beam.diameter_m is None and cfg.beam.second_moment == 2e-11
    with pytest.raises(ConfigError, match="only one of mass_kg and linear_density_kg_m"):
        SensorConfig().with_values(beam__mass_kg=0.004, beam__linear_density_kg_m=0.02)
    with pytest.warns(ConfigWarning, match="length_m"):
        SensorConfig().with_values(beam__length_m=0.2)


def test_geometry_warning_names_the_mass_that_is_kept_and_only_for_a_change(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[beam]\nlength_m = 0.3\ndiameter_m = 0.0043\n")  # the prototype's own
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_config(p).beam == SensorConfig().beam
        SensorConfig().with_values(beam__length_m=0.3)
    light = SensorConfig().with_values(beam__length_m=0.2, beam__mass_kg=0.004)
    with pytest.warns(ConfigWarning, match=r"the earlier mass \(0\.004 kg\) is kept"):
        assert light.with_values(beam__length_m=0.25).beam.mass == 0.004
    dense = SensorConfig().with_values(beam__linear_density_kg_m=0.02)
    with pytest.warns(ConfigWarning, match=r"linear density \(0\.02 kg/m\) is kept"):
        dense.with_values(beam__diameter_m=0.005)


# --- config init ---------------------------------------------------------------------------


def test_template_is_the_prototype_and_every_key_line_is_valid():
    text = config_template()
    assert load_from_text(text) == SensorConfig(source="t")
    # uncomment every key line but the twins of the alternatives: the prototype again
    lines = []
    for line in text.splitlines():
        match = re.fullmatch(r"# ([a-z0-9_]+) = .+", line)
        key = match.group(1) if match else None
        if key and key not in ("linear_density_kg_m", "second_moment_m4"):
            line = line[2:]
        lines.append(line)
    full = "\n".join(lines)
    assert full.count("\n[") == 6 and "\nlength_m = 0.3\n" in full  # six sections
    assert load_from_text(full) == SensorConfig(source="t")
    twins = text.replace("# linear_density_kg_m", "linear_density_kg_m").replace(
        "# second_moment_m4", "second_moment_m4"
    )
    cfg = load_from_text(twins)  # the twins' values give the same beam
    assert cfg.beam.mass == pytest.approx(0.0055, rel=1e-15)
    assert cfg.beam.second_moment == SensorConfig().beam.second_moment


def load_from_text(text: str) -> SensorConfig:
    return config_from_mapping(tomllib.loads(text), "t")


def test_config_init_writes_and_refuses_to_overwrite(tmp_path):
    p = tmp_path / "sensor.toml"
    r = CliRunner().invoke(cli, ["config", "init", str(p)])
    assert r.exit_code == 0 and p.read_text() == config_template()
    p.write_text("# mine\n")
    r = CliRunner().invoke(cli, ["config", "init", str(p)])
    assert r.exit_code == 1 and "--force" in r.output and p.read_text() == "# mine\n"
    r = CliRunner().invoke(cli, ["config", "init", str(p), "--force"])
    assert r.exit_code == 0 and p.read_text() == config_template()


# --- Parquet integrity -----------------------------------------------------------------------


def columns_equal(a: Recording, b: Recording) -> bool:
    return list(a.columns()) == list(b.columns()) and all(
        np.array_equal(x, y, equal_nan=True)
        for x, y in zip(a.columns().values(), b.columns().values(), strict=True)
    )


def flip_outcomes(path, tmp_path, positions):
    """For each position, flip the byte (XOR 0xFF) and read: 'error', 'same', 'wrong', or
    'lost' (the same samples, but the footer's whole key-value list is gone, so the file
    reads as one that carries no configuration)."""
    raw = path.read_bytes()
    ref = read_parquet(path)
    out = {}
    bad = tmp_path / "flipped.parquet"
    for i in positions:
        data = bytearray(raw)
        data[i] ^= 0xFF
        bad.write_bytes(bytes(data))
        try:
            rec = read_parquet(bad)
        except BeaksenseError:
            out[i] = "error"
            continue
        if not columns_equal(rec, ref):
            out[i] = "wrong"
        elif rec.config is None and ref.config is not None:
            out[i] = "lost" if pq.read_schema(bad).metadata is None else "wrong"
        else:
            same = rec.config is None or config_to_toml(rec.config) == config_to_toml(ref.config)
            out[i] = "same" if same else "wrong"
    return out


def data_page_span(path):
    md = pq.ParquetFile(path).metadata.row_group(0)
    cols = [md.column(c) for c in range(md.num_columns)]
    starts = [c.dictionary_page_offset or c.data_page_offset for c in cols]
    ends = [s + c.total_compressed_size for c, s in zip(cols, starts, strict=True)]
    return min(starts), max(ends)


def test_every_flipped_byte_is_an_error_or_the_same_numbers(tmp_path):
    path = tmp_path / "small.parquet"
    write_parquet(small_recording(8), path, ROD)
    lo, hi = data_page_span(path)
    size = path.stat().st_size
    positions = [*range(4, hi), *range(hi, size - 8, 9)]  # every page byte, 1 in 9 of the rest
    outcomes = flip_outcomes(path, tmp_path, positions)
    wrong = sorted(i for i, o in outcomes.items() if o == "wrong")
    assert wrong == [], wrong[:10]
    # Parquet does not protect the footer's key-value list; losing it whole (one length
    # byte) is the one way to lose the configuration, and then nothing claims to be there
    assert list(outcomes.values()).count("lost") <= 3
    page_flips = [outcomes[i] for i in range(lo, hi)]
    assert page_flips.count("error") > 0.5 * len(page_flips)


def test_without_page_checksums_a_flipped_page_byte_is_a_wrong_number(tmp_path):
    """The control: the same flips in a file written without checksums give other values,
    so the test above can fail."""
    path = tmp_path / "plain.parquet"
    rec = small_recording()
    table = pa.table({k: pa.array(v) for k, v in rec.columns().items()})
    pq.write_table(table, path, compression="none", write_page_checksum=False)
    lo, hi = data_page_span(path)
    outcomes = flip_outcomes(path, tmp_path, range(hi - 40, hi))
    assert "wrong" in outcomes.values()


def test_a_flipped_page_byte_names_the_file_and_the_row(tmp_path):
    path = tmp_path / "small.parquet"
    write_parquet(small_recording(), path, ROD)
    lo, hi = data_page_span(path)
    data = bytearray(path.read_bytes())
    data[hi - 20] ^= 0xFF  # inside the last column's values
    path.write_bytes(bytes(data))
    with pytest.raises(LogFormatError, match=r"small.parquet: row 0: corrupt"):
        read_parquet(path)


def test_duplicate_parquet_columns_are_an_error(tmp_path):
    path = tmp_path / "dup.parquet"
    t = pa.array(np.arange(5) * 0.005)
    g = pa.array(np.ones(5))
    table = pa.Table.from_arrays(
        [t, g, g, g, pa.array(np.zeros(5))], names=["t", "gamma1", "gamma2", "theta_m", "gamma1"]
    )
    pq.write_table(table, path)
    with pytest.raises(LogFormatError, match=r"dup.parquet: duplicated Parquet column\(s\) gamma1"):
        read_recording(path)


def test_parquet_units_are_field_metadata(tmp_path):
    path = tmp_path / "u.parquet"
    write_parquet(small_recording(), path)
    schema = pq.read_schema(path)
    assert schema.field("gamma2").metadata[b"unit"] == "N·m".encode()
    assert schema.field("t").metadata[b"unit"] == b"s"
    assert schema.field("seq").metadata[b"unit"] == b"1"


def test_the_live_recorder_writes_a_plain_csv_and_its_sidecar(tmp_path):
    import pandas as pd

    from beaksense.io.live import Recorder
    from beaksense.io.protocol import BoardSample

    path = tmp_path / "live.csv"
    rec = Recorder(path, ROD, "raw", comments=("live recording from /dev/ttyUSB0",))
    assert tomllib.loads(sidecar_path(path).read_text())["beaksense"]["complete"] is False
    for i in range(3):
        rec.add(i * 0.005, BoardSample(i, i * 5000, 0.1 * i, 0.2, 10 * i, 0.0), i * 0.005)
    rec.close()
    df = pd.read_csv(path)
    assert list(df["encoder_counts"]) == [0.0, 10.0, 20.0]
    back = read_recording(path)  # calibrated with the recorded gain 0.5
    np.testing.assert_allclose(back.gamma1, 0.5 * np.array([0.0, 0.1, 0.2]))
    assert "complete" not in tomllib.loads(sidecar_path(path).read_text())["beaksense"]


def test_a_sidecar_is_a_valid_config_file(tmp_path):
    path = tmp_path / "run.csv"
    write_recording(small_recording(), path, ROD)
    cfg = load_config(sidecar_path(path))
    assert cfg.beam == ROD.beam and cfg.calibration == ROD.calibration


def test_estimate_file_defaults_to_the_recorded_configuration(rod_log):
    from beaksense.runner import estimate_file

    (event,) = estimate_file(rod_log / "rod.csv").events
    assert abs(event.contact_point_m - 0.180) < 1e-3


@pytest.mark.parametrize(
    ("value", "pattern"),
    [
        (True, "must be a number in m, got bool"),
        ("0.2", "must be a number in m, got str"),
        (10**400, "is too large"),
        (1 + 2j, "must be a number in m, got complex"),
        ([0.2], "must be a number in m, got list"),
        (-0.2, "length_m"),
    ],
)
def test_with_values_checks_values_like_the_loader(value, pattern):
    with pytest.raises(ConfigError, match=pattern):
        SensorConfig().with_values(beam__length_m=value, beam__mass_kg=0.005)


def test_with_values_takes_numpy_numbers_as_floats():
    cfg = SensorConfig().with_values(
        estimator__settle_s=np.float32(0.25), beam__length_m=np.int64(1), beam__mass_kg=0.02
    )
    assert type(cfg.estimator.settle_s) is float and cfg.estimator.settle_s == 0.25
    assert type(cfg.beam.length_m) is float and cfg.length_m == 1.0
    with pytest.raises(ConfigError, match="method must be one of"):
        SensorConfig().with_values(estimator__method="kalman")


# --- sources without a configuration, typos in a recorded one -----------------------------


def test_convert_of_a_source_without_configuration_records_none(rod_log, tmp_path):
    bare = tmp_path / "bare.csv"
    bare.write_bytes((rod_log / "rod.csv").read_bytes())  # its sidecar left behind
    out = tmp_path / "bare.parquet"
    r = CliRunner().invoke(cli, ["convert", str(bare), str(out)])
    assert r.exit_code == 0, r.output
    prov = read_provenance(out)
    assert prov is None or prov.config is None
    r = CliRunner().invoke(cli, ["info", str(out)])
    assert "sensor configuration: none recorded" in r.output
    # later, the real configuration is accepted, not refused against the prototype's
    r = CliRunner().invoke(cli, ["estimate", str(out), "--config", str(rod_log / "rod.toml")])
    assert r.exit_code == 0, r.output
    # from standard input, too; with --config, that configuration is recorded
    stdin_out = tmp_path / "stdin.csv"
    text = (rod_log / "rod.csv").read_text()
    r = CliRunner().invoke(cli, ["convert", "-", str(stdin_out)], input=text)
    assert r.exit_code == 0, r.output
    assert read_provenance(stdin_out).config is None
    given = tmp_path / "given.mcap"
    args = ["convert", str(bare), str(given), "--config", str(rod_log / "rod.toml")]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    assert read_provenance(given).config.length_m == 0.2


def test_estimate_outputs_of_a_source_without_configuration_record_none(rod_log, tmp_path):
    bare = tmp_path / "bare.csv"
    bare.write_bytes((rod_log / "rod.csv").read_bytes())  # its sidecar left behind
    run = CliRunner().invoke
    out, samples = tmp_path / "e.mcap", tmp_path / "s.parquet"
    r = run(cli, ["estimate", str(bare), "--out", str(out), "--samples", str(samples)])
    assert r.exit_code == 0, r.output
    prov = read_provenance(out)
    assert prov is None or prov.config is None
    import pyarrow.parquet as pq

    meta = pq.read_schema(samples).metadata or {}
    assert b"beaksense.config" not in meta and b"beaksense.version" in meta
    assert "sensor configuration: none recorded" in run(cli, ["info", str(out)]).output
    rod = str(rod_log / "rod.toml")
    r = run(cli, ["estimate", str(out), "--config", rod])  # accepted, not refused
    assert r.exit_code == 0, r.output
    given = tmp_path / "given.mcap"
    r = run(cli, ["estimate", str(bare), "--config", rod, "--out", str(given)])
    assert r.exit_code == 0, r.output
    assert read_provenance(given).config.length_m == 0.2  # --config's is recorded


@pytest.mark.parametrize("where", ["sidecar", "metadata"])
def test_an_unknown_section_in_a_recorded_configuration_is_an_error(rod_log, tmp_path, where):
    from beaksense.io.provenance import config_from_metadata, config_to_metadata

    if where == "metadata":
        text = config_to_metadata(ROD).replace("[beam]", "[beem]")
        with pytest.raises(ConfigError, match=r"run\.mcap.*unknown section \[beem\]"):
            config_from_metadata(text, "run.mcap")
        return
    csv = tmp_path / "typo.csv"
    csv.write_bytes((rod_log / "rod.csv").read_bytes())
    side = (rod_log / "rod.csv.toml").read_text().replace("[beam]", "[beem]")
    sidecar_path(csv).write_text(side)
    for cmd in ("info", "estimate"):
        r = CliRunner().invoke(cli, [cmd, str(csv)])
        assert r.exit_code == 1, (cmd, r.output)
        assert "typo.csv.toml" in r.output and "unknown section [beem]" in r.output


def test_info_checks_config_against_the_recording(rod_log):
    args = ["info", str(rod_log / "rod.csv"), "--config", str(rod_log / "proto.toml")]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 1 and "length_m = 0.3 (recording: 0.2)" in r.output
    r = CliRunner().invoke(cli, [*args, "--force"])
    assert r.exit_code == 0 and "warning:" in r.stderr


def test_convert_force_warns_in_one_clean_line(rod_log, tmp_path):
    args = ["convert", str(rod_log / "rod.csv"), str(tmp_path / "o.parquet")]
    r = CliRunner().invoke(cli, [*args, "--config", str(rod_log / "proto.toml"), "--force"])
    assert r.exit_code == 0, r.output
    (line,) = [x for x in r.stderr.splitlines() if "disagrees" in x]
    assert line.startswith("warning: ") and "ConfigWarning" not in r.stderr
    assert ".py:" not in r.stderr


def test_geometry_warning_names_the_recordings_mass_that_is_kept(rod_log, tmp_path):
    dia = tmp_path / "dia.toml"
    dia.write_text("[beam]\ndiameter_m = 0.004\n")
    args = ["estimate", str(rod_log / "rod.csv"), "--config", str(dia), "--force"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    kept = [x for x in r.stderr.splitlines() if "is kept" in x]
    assert kept, r.stderr
    assert all("mass (0.004 kg)" in x and "prototype" not in x for x in kept), kept


def test_a_recording_that_was_not_closed_is_read_with_a_warning(tmp_path, cfg):
    from beaksense.errors import BeaksenseWarning
    from beaksense.io.logs import write_csv_sidecar

    p = tmp_path / "live.csv"
    p.write_text("t,gamma1,gamma2,theta_m,theta_l\n0,0,0,0.3,0\n0.005,0,0,0.3,0\n")  # whole lines
    write_csv_sidecar(p, ["t", "gamma1", "gamma2", "theta_m", "theta_l"], cfg, (), complete=False)
    with pytest.warns(BeaksenseWarning, match="was not closed"):
        prov = read_provenance(p)
    assert prov.config is not None
    r = CliRunner().invoke(cli, ["info", str(p)])
    assert "was not closed" in r.output


def test_comments_travel_through_every_format(tmp_path, cfg):
    """The writer's comments (the simulator's ground truth of the grasp) survive CSV →
    Parquet → MCAP → CSV, in the sidecar and in the binary formats' metadata."""
    from beaksense.io.formats import convert_recording, write_recording
    from beaksense.synthetic import synthetic_grasp

    notes = ["synthetic grasp", "contact_point_m = 0.2, push_rad = 0.05"]
    a = tmp_path / "a.csv"
    write_recording(synthetic_grasp(cfg, 0.2, seed=1).recording, a, cfg, comments=notes)
    chain = [a, tmp_path / "b.parquet", tmp_path / "c.mcap", tmp_path / "d.csv"]
    for src, dst in itertools.pairwise(chain):
        convert_recording(src, dst)
        assert read_provenance(dst).comments == tuple(notes), dst
    assert read_provenance(chain[-1]).config.beam == cfg.beam
