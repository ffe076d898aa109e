"""``beaksense estimate LOG --samples FILE``: one row per sample, CSV or Parquet, the same
from every reading mode, with the 1σ columns of the beaksense method."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from beaksense.cli import cli
from beaksense.io.logs import read_log_csv, write_log_csv
from beaksense.runner import SAMPLE_COLUMNS
from beaksense.synthetic import synthetic_grasp

TOML = '[beam]\n[gauges]\n[estimator]\nmethod = "beaksense"\n'


@pytest.fixture
def grasp(cfg, tmp_path):
    log = tmp_path / "grasp.csv"
    write_log_csv(synthetic_grasp(cfg, 0.22, noise_nm=2e-4, seed=4).recording, log)
    toml = tmp_path / "beaksense.toml"
    toml.write_text(TOML)
    return log, toml


def test_samples_csv_equal_in_every_mode(grasp, tmp_path):
    log, toml = grasp
    texts = []
    for mode in ("--blocks", "--streaming", "--batch"):
        out = tmp_path / f"s{mode}.csv"
        r = CliRunner().invoke(
            cli, ["estimate", str(log), "--config", str(toml), mode, "--samples", str(out)]
        )
        assert r.exit_code == 0, r.output
        texts.append(out.read_text())
    assert texts[0] == texts[1] == texts[2]
    header, *rows = texts[0].splitlines()
    assert tuple(header.split(",")) == SAMPLE_COLUMNS
    assert len(rows) == len(read_log_csv(log).t)
    estimating = [r.split(",") for r in rows if ",estimating,ok," in r]
    assert estimating and all(float(r[5]) > 0 and float(r[6]) > 0 for r in estimating)


def test_samples_parquet_and_json_std(grasp, tmp_path):
    log, toml = grasp
    out = tmp_path / "s.parquet"
    r = CliRunner().invoke(
        cli, ["estimate", str(log), "--config", str(toml), "--json", "--samples", str(out)]
    )
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    event = doc["events"][0]
    assert event["valid"] and event["contact_point_std_m"] > 0 and event["force_std_n"] > 0
    assert abs(event["contact_point_m"] - 0.22) < 3 * event["contact_point_std_m"] + 1e-3
    table = pq.read_table(out)
    assert tuple(table.column_names) == SAMPLE_COLUMNS
    reasons = set(table.column("reason").to_pylist())
    assert "ok" in reasons and reasons <= {
        "ok",
        "not_estimating",
        "non_finite_input",
        "force_not_positive",
        "outside_grasp_zone",
        "deflection_over_limit",
        "not_steady",
        "at_or_before_x2",
        "uncertain",
    }
    assert np.isfinite(table.column("force_std_n").to_numpy()).any()


def test_samples_bad_extension_is_a_clear_error(grasp, tmp_path):
    log, toml = grasp
    r = CliRunner().invoke(cli, ["estimate", str(log), "--samples", str(tmp_path / "s.xlsx")])
    assert r.exit_code != 0 and ".csv or .parquet" in r.output
