"""pandas: recordings and results as DataFrames, logs that ``pd.read_csv`` reads without
options, and ``estimate`` over many files (globs, ``--jobs``)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from beaksense.cli import cli
from beaksense.config import SensorConfig
from beaksense.errors import ConfigError, LogFormatError
from beaksense.estimation.pipeline import run_batch
from beaksense.io.formats import read_recording, write_recording
from beaksense.recording import Recording
from beaksense.runner import SAMPLE_COLUMNS
from beaksense.synthetic import synthetic_grasp

CFG = SensorConfig().with_values(estimator__method="paper")
#: pandas 3 parses a CSV's floats exactly by default; pandas 2 (the last for Python 3.10)
#: takes a faster parser, off in the last bits, unless told to round-trip.
EXACT = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


@pytest.fixture(scope="module")
def grasp():
    return synthetic_grasp(CFG, 0.22, noise_nm=2e-4, seed=3).recording


@pytest.mark.parametrize("fmt", [None, "raw-csv"])
def test_pd_read_csv_reads_the_logs_without_options(tmp_path, grasp, fmt):
    path = tmp_path / "log.csv"
    write_recording(grasp, path, CFG, fmt=fmt, comments=["a comment"])
    df = pd.read_csv(path)  # no options: no comment lines, no metadata in the way
    assert all(dtype == np.float64 for dtype in df.dtypes)
    back = read_recording(path)
    column = "gamma1" if fmt is None else "gauge1_raw"
    expected = back.gamma1 if fmt is None else back.extras["gauge1_raw"]
    df = pd.read_csv(path, **EXACT)  # the values to the last bit
    np.testing.assert_array_equal(df[column].to_numpy(), expected)
    np.testing.assert_array_equal(df["t"].to_numpy(), grasp.t)


def test_recording_round_trips_through_a_dataframe(grasp):
    rec = Recording.from_arrays(
        grasp.t, grasp.gamma1, grasp.gamma2, grasp.theta_m, grasp.theta_l, grasp.extras
    )
    rec.config = CFG
    df = rec.to_dataframe()
    assert list(df.columns) == list(rec.columns())
    assert df.attrs["units"]["gamma2"] == "N·m" and df.attrs["units"]["theta_m"] == "rad"
    back = Recording.from_dataframe(df)
    assert list(back.columns()) == list(rec.columns())  # every column, extras included
    for a, b in zip(back.columns().values(), rec.columns().values(), strict=True):
        np.testing.assert_array_equal(a, b)
    assert back.config.estimator == CFG.estimator and back.config.beam == CFG.beam


def test_from_dataframe_of_a_plain_frame(grasp):
    df = pd.DataFrame(
        {
            "t": grasp.t,
            "gamma1": grasp.gamma1,
            "gamma2": grasp.gamma2,
            "theta_m": grasp.theta_m,
            "force_gauge": np.ones(len(grasp)),
        }
    )
    rec = Recording.from_dataframe(df, source="lab")
    assert np.all(rec.theta_l == 0) and list(rec.extras) == ["force_gauge"]
    assert rec.config is None and rec.source == "lab"


@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        (lambda d: d.drop(columns="gamma2"), r"lacks column\(s\) gamma2"),
        (lambda d: d.assign(gamma1=["x"] * len(d)), r"column 'gamma1' has dtype object"),
        (lambda d: d.assign(t=d["t"][::-1].to_numpy()), r"column 't' must be .*increasing"),
        (
            lambda d: d.assign(t=np.arange(len(d)) * 5),  # milliseconds as integers
            r"column 't' has dtype int64: time must be seconds",
        ),
        (
            lambda d: d.set_axis(["t", "gamma1", "gamma1", "theta_m"], axis=1),
            r"duplicated column\(s\) gamma1",
        ),
    ],
)
def test_from_dataframe_errors_name_the_column(grasp, change, pattern):
    df = pd.DataFrame(
        {"t": grasp.t, "gamma1": grasp.gamma1, "gamma2": grasp.gamma2, "theta_m": grasp.theta_m}
    )
    with pytest.raises(LogFormatError, match=pattern):
        Recording.from_dataframe(change(df))


def test_result_dataframe_equals_the_samples_file(tmp_path, grasp):
    """The DataFrame of a run and the ``--samples`` CSV (another writer) hold the same."""
    log = tmp_path / "g.csv"
    write_recording(grasp, log, CFG)
    samples = tmp_path / "s.csv"
    r = CliRunner().invoke(cli, ["estimate", str(log), "--samples", str(samples)])
    assert r.exit_code == 0, r.output
    df = run_batch(CFG, grasp).to_dataframe()
    assert tuple(df.columns) == SAMPLE_COLUMNS
    assert df.attrs["units"]["contact_point_m"] == "m" and len(df.attrs["events"]) == 1
    file = pd.read_csv(samples, **EXACT)
    assert (df["phase"].astype(str) == file["phase"]).all()
    assert (df["reason"].astype(str) == file["reason"]).all()
    for name in SAMPLE_COLUMNS[3:]:
        np.testing.assert_allclose(df[name], file[name], rtol=1e-15, equal_nan=True)
    estimating = df[df["phase"] == "estimating"]
    assert estimating["contact_point_m"].between(0.215, 0.225).all()


def test_events_dataframe(grasp):
    events = run_batch(CFG, grasp).events_dataframe()
    assert len(events) == 1 and bool(events.loc[0, "valid"])
    assert abs(events.loc[0, "contact_point_m"] - 0.22) < 1e-3


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    truth = {}
    for i, xc in enumerate((0.15, 0.2, 0.26)):
        rec = synthetic_grasp(CFG, xc, noise_nm=1e-4, seed=i).recording
        write_recording(rec, d / f"g{i}.csv", CFG)
        truth[f"g{i}.csv"] = xc
    write_recording(synthetic_grasp(CFG, 0.24).recording, d / "g3.parquet", CFG)
    truth["g3.parquet"] = 0.24
    return d, truth


def test_estimate_many_files_one_table_and_json(batch):
    d, truth = batch
    r = CliRunner().invoke(cli, ["estimate", str(d / "g*.csv"), str(d / "g3.parquet"), "--json"])
    assert r.exit_code == 0, r.output
    files = json.loads(r.stdout)["files"]
    assert [f["path"].split("/")[-1] for f in files] == list(truth)
    for f in files:
        (event,) = f["events"]
        assert abs(event["contact_point_m"] - truth[f["path"].split("/")[-1]]) < 1e-3
    r = CliRunner().invoke(cli, ["estimate", str(d / "g*.csv"), str(d / "g3.parquet")])
    assert r.exit_code == 0 and r.output.startswith("# 4 recordings, 4 contact event(s)")
    assert len(r.output.splitlines()) == 2 + 4


def test_jobs_give_the_same_results_and_a_bad_file_fails_the_batch(batch):
    d, _ = batch
    args = ["estimate", str(d / "g*.csv"), "--json"]
    one = CliRunner().invoke(cli, args)
    two = CliRunner().invoke(cli, [*args, "--jobs", "2"])
    assert one.exit_code == two.exit_code == 0
    assert json.loads(one.stdout) == json.loads(two.stdout)
    r = CliRunner().invoke(cli, ["estimate", str(d / "g0.csv"), str(d / "missing.csv")])
    assert r.exit_code == 1 and "missing.csv: no such recording" in r.output
    assert "Traceback" not in r.output
    r = CliRunner().invoke(cli, ["estimate", str(d / "nothing*.csv")])
    assert r.exit_code == 2 and "matches no file" in r.output
    r = CliRunner().invoke(cli, ["estimate", str(d / "g*.csv"), "--out", str(d / "o.mcap")])
    assert r.exit_code == 2 and "--out takes one LOG" in r.output


def test_the_python_batch_api_with_dask_equals_the_sequential_run(batch):
    from beaksense.batch import BatchOptions, estimate_files

    d, truth = batch
    paths = [d / name for name in truth]
    sequential = estimate_files(paths, BatchOptions())
    pytest.importorskip("dask")
    assert estimate_files(paths, scheduler="dask", dask_scheduler="threads") == sequential
    assert [f["events"][0]["valid"] for f in sequential] == [True] * len(truth)


def test_samples_parquet_has_units_and_the_configuration(tmp_path, grasp):
    import pyarrow.parquet as pq

    from beaksense.io.provenance import config_from_metadata

    log, out = tmp_path / "g.csv", tmp_path / "s.parquet"
    write_recording(grasp, log, CFG)
    r = CliRunner().invoke(cli, ["estimate", str(log), "--samples", str(out)])
    assert r.exit_code == 0, r.output
    schema = pq.read_schema(out)
    assert schema.field("force_n").metadata[b"unit"] == b"N"
    assert schema.field("residue_nm").metadata[b"unit"] == "N·m".encode()
    text = schema.metadata[b"beaksense.config"].decode()
    assert config_from_metadata(text, "s").estimator.method == "paper"
    assert len(pq.read_table(out)) == len(grasp)


def test_running_a_recording_with_another_sensors_configuration_warns(tmp_path, grasp):
    from beaksense import SensorConfig, run_batch, run_streaming
    from beaksense.errors import ConfigWarning

    rod = SensorConfig().with_values(beam__length_m=0.25, beam__linear_density_kg_m=0.02)
    rec = Recording.from_dataframe(grasp.to_dataframe())
    rec.config = rod
    for run in (run_batch, run_streaming):
        with pytest.warns(ConfigWarning, match=r"\[beam\] length_m: 0\.3 vs 0\.25"):
            run(SensorConfig(), rec)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            run(rod.with_values(estimator__settle_s=0.2), rec)  # estimator settings may differ


def test_from_dataframe_refuses_an_unknown_section_in_its_configuration(grasp):
    df = grasp.to_dataframe()
    df.attrs["beaksense.config"] = "[beem]\nlength_m = 0.25\n"
    with pytest.raises(ConfigError, match=r"unknown section \[beem\]"):
        Recording.from_dataframe(df)
