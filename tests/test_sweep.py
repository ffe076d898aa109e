"""Sweeps: seeded rows identical serial and on Dask, failing tasks retried and reported,
an interrupted sweep resumed from its part files, and bad specifications rejected."""

from __future__ import annotations

import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from beaksense.cli.main import cli
from beaksense.design.sweep import (
    GUIDED_SHARE,
    SweepTask,
    batches,
    load_spec,
    parts_dir,
    rows_equal,
    run_sweep,
    spec_from_mapping,
)
from beaksense.errors import ConfigError, UsageError

SPEC = {
    "sweep": {"contact_points_mm": [120, 240], "seeds": 1, "noise": "typical"},
    "design": [
        {"name": "prototype"},
        {"name": "short", "beam": {"length_m": 0.25, "mass_kg": 0.0046}},
    ],
}


def fake_task(task: SweepTask) -> dict:
    """A fast deterministic stand-in for the FE task."""
    return {"key": task.key, "design": task.design, "value": task.contact_point_m + task.seed}


def test_a_scheduler_that_times_out_is_a_usage_error(tmp_path, monkeypatch):
    """Dask reports a connection that times out with its own TimeoutError (asyncio's, which
    is not the built-in one on Python 3.10): the sweep names the scheduler, no traceback."""
    distributed = pytest.importorskip("distributed")

    def times_out(address, timeout):
        raise distributed.TimeoutError(f"timed out after {timeout}")

    monkeypatch.setattr(distributed, "Client", times_out)
    spec = spec_from_mapping({**SPEC, "design": SPEC["design"][:1]})
    with pytest.raises(UsageError, match=r"--scheduler tcp://127\.0\.0\.1:1: cannot connect"):
        run_sweep(spec, tmp_path / "s.parquet", scheduler="tcp://127.0.0.1:1", task_fn=fake_task)


def test_rows_are_identical_serial_and_on_a_local_dask_cluster(tmp_path):
    pytest.importorskip("distributed")
    spec = spec_from_mapping({**SPEC, "design": SPEC["design"][:1]})
    serial = run_sweep(spec, tmp_path / "serial.parquet", serial=True)
    dask = run_sweep(spec, tmp_path / "dask.parquet", workers=1)
    assert rows_equal(serial.rows, dask.rows) and serial.rows == dask.rows
    assert pq.read_table(tmp_path / "dask.parquet").to_pylist() == serial.rows
    assert all(r["status"] == "ok" and r["valid"] for r in serial.rows)
    for r in serial.rows:  # the FE grasp is estimated near the truth (2 mm)
        assert abs(r["estimate_point_m"] - r["contact_point_m"]) < 2e-3
    # noise seeds matter: another seed gives another estimate
    other = spec_from_mapping(
        {
            "sweep": {**SPEC["sweep"], "contact_points_mm": [120], "first_seed": 5},
            "design": SPEC["design"][:1],
        }
    )
    moved = run_sweep(other, tmp_path / "other.parquet", serial=True)
    assert moved.rows[0]["estimate_point_m"] != serial.rows[0]["estimate_point_m"]


@pytest.mark.parametrize(("n_tasks", "n_workers"), [(1, 2), (7, 1), (12, 2), (200, 2), (9, 3)])
def test_batches_cut_the_tasks_in_order_into_shrinking_runs(n_tasks, n_workers):
    """Guided self-scheduling: each run ⌈R / (2 W)⌉ of the R tasks left, so the sizes never
    grow, the last run is one task and the count is about 2 W (ln(n / 2W) + 1)."""
    spec = spec_from_mapping(
        {**SPEC, "sweep": {**SPEC["sweep"], "seeds": n_tasks}, "design": SPEC["design"][:1]}
    )
    tasks = spec.tasks()[:n_tasks]
    got = batches(tasks, n_workers)
    assert [t for b in got for t in b] == tasks  # every task once, in order
    sizes = [len(b) for b in got]
    left = n_tasks
    for size in sizes:  # each the guided share of what was left
        assert size == math.ceil(left / (GUIDED_SHARE * n_workers))
        left -= size
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 1
    share = GUIDED_SHARE * n_workers
    assert len(sizes) <= share * (math.log(max(n_tasks / share, 1.0)) + 1) + share


def test_batched_rows_on_two_workers_equal_the_serial_ones(tmp_path):
    pytest.importorskip("distributed")
    spec = spec_from_mapping({**SPEC, "sweep": {**SPEC["sweep"], "seeds": 9}})  # 36 tasks
    serial = run_sweep(spec, tmp_path / "serial.parquet", serial=True, task_fn=fake_task)
    done = []
    dask = run_sweep(
        spec,
        tmp_path / "dask.parquet",
        workers=2,
        task_fn=fake_task,
        on_result=lambda n, total: done.append(n),
    )
    assert dask.rows == serial.rows and len(dask.rows) == 36
    assert done == list(range(37))  # the progress counts every task, not every batch


def flaky_factory(directory: Path, fail_times: int):
    """A task that fails its first ``fail_times`` attempts per task (markers on disk, so it
    works across worker processes) and then succeeds."""

    def flaky(task: SweepTask) -> dict:
        marker = directory / task.key.replace("/", "_")
        n = int(marker.read_text()) if marker.exists() else 0
        if n < fail_times and task.contact_point_m > 0.2:
            marker.write_text(str(n + 1))
            raise RuntimeError(f"simulated crash #{n + 1}")
        return fake_task(task)

    return flaky


@pytest.mark.parametrize("serial", [True, False])
def test_a_crashing_task_is_retried_and_reported(tmp_path, serial):
    if not serial:
        pytest.importorskip("distributed")
    spec = spec_from_mapping(SPEC)
    rep = run_sweep(
        spec,
        tmp_path / "out.parquet",
        serial=serial,
        workers=1,
        retries=2,
        task_fn=flaky_factory(tmp_path, 1),
    )
    assert rep.failed == {}
    assert rep.retried == {"prototype/240000/0": 1, "short/240000/0": 1}
    assert [r["value"] for r in rep.rows] == [0.12, 0.24, 0.12, 0.24]


def test_a_task_failing_every_attempt_is_a_failed_row_not_fatal(tmp_path):
    spec = spec_from_mapping(SPEC)
    rep = run_sweep(
        spec, tmp_path / "out.parquet", serial=True, retries=1, task_fn=flaky_factory(tmp_path, 5)
    )
    assert set(rep.failed) == {"prototype/240000/0", "short/240000/0"}
    assert "simulated crash #2" in rep.failed["short/240000/0"]
    rows = pq.read_table(tmp_path / "out.parquet").to_pylist()
    assert [r["status"] for r in rows] == ["ok", "failed", "ok", "failed"]
    assert math.isnan(rows[1]["value"])
    # a rerun retries only the failed tasks
    again = run_sweep(spec, tmp_path / "out.parquet", serial=True, task_fn=fake_task)
    assert again.ran == 2 and again.resumed == 2 and again.failed == {}


def test_an_interrupted_sweep_resumes_from_its_part_files(tmp_path, monkeypatch):
    monkeypatch.setattr("beaksense.design.sweep.PART_ROWS", 1)
    spec = spec_from_mapping(
        {**SPEC, "sweep": {**SPEC["sweep"], "seeds": 3}}  # 12 tasks
    )
    out = tmp_path / "out.parquet"
    calls: list[str] = []

    def interrupted(task: SweepTask) -> dict:
        if len(calls) == 5:
            raise KeyboardInterrupt
        calls.append(task.key)
        return fake_task(task)

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, serial=True, task_fn=interrupted)
    assert not out.exists() and len(list(parts_dir(out).glob("*.parquet"))) == 5
    rerun: list[str] = []

    def counting(task: SweepTask) -> dict:
        rerun.append(task.key)
        return fake_task(task)

    rep = run_sweep(spec, out, serial=True, task_fn=counting)
    assert rep.resumed == 5 and rep.ran == 7 and not set(rerun) & set(calls)
    full = run_sweep(spec, tmp_path / "full.parquet", serial=True, task_fn=fake_task)
    assert rep.rows == full.rows
    assert not parts_dir(out).exists()


def test_bad_specifications_name_the_problem(tmp_path):
    with pytest.raises(ConfigError, match="unknown key 'seed'"):
        spec_from_mapping({"sweep": {"contact_points_mm": [100], "seed": 1}, "design": []})
    with pytest.raises(ConfigError, match="outside design 'prototype'"):
        spec_from_mapping({"sweep": {"contact_points_mm": [50]}, "design": [{"name": "prototype"}]})
    with pytest.raises(ConfigError, match="x2_m"):
        spec_from_mapping(
            {
                "sweep": {"contact_points_mm": [100]},
                "design": [{"name": "bad", "gauges": {"x2_m": 0.5}}],
            }
        )
    with pytest.raises(ConfigError, match="not found"):
        load_spec(tmp_path / "missing.toml")


def test_sweep_command_serial_prints_the_summary(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(
        '[sweep]\ncontact_points_mm = [150]\nseeds = 2\n\n[[design]]\nname = "prototype"\n',
        encoding="utf-8",
    )
    res = CliRunner().invoke(
        cli, ["sweep", str(spec), "--out", str(tmp_path / "r.parquet"), "--serial"]
    )
    assert res.exit_code == 0, res.output
    assert "2 tasks: 2 run, 0 resumed" in res.output and "prototype" in res.output
    res = CliRunner().invoke(cli, ["sweep", str(tmp_path / "nope.toml"), "--out", "x.parquet"])
    assert res.exit_code == 1 and "error: " in res.output.lower() and "nope.toml" in res.output


def test_rows_equal_counts_nan_as_equal_and_catches_a_difference():
    a = [{"k": "x", "v": math.nan, "w": 1.0}]
    assert rows_equal(a, [{"k": "x", "v": float("nan"), "w": 1.0}])
    assert not rows_equal(a, [{"k": "x", "v": math.nan, "w": 1.0 + 1e-15}])
    assert not rows_equal(a, [{"k": "x", "v": 0.0, "w": 1.0}])


def test_sweep_output_follows_the_output_rules(tmp_path):
    """--out is checked before the specification is read: the extension, never the spec
    itself, an existing file that is not a sweep's only with --force, a missing directory;
    the sweep's own earlier output is resumed, not refused."""
    spec = tmp_path / "spec.toml"
    text = '[sweep]\ncontact_points_mm = [150]\nseeds = 1\n\n[[design]]\nname = "prototype"\n'
    spec.write_text(text, encoding="utf-8")
    other = tmp_path / "recording.parquet"
    other.write_bytes(b"precious")
    run = CliRunner().invoke
    for out, words in [
        (spec, "'.toml' is not an extension for the sweep's results"),
        (tmp_path / "r.csv", "'.csv' is not an extension"),
        (other, "exists; add --force"),
        (tmp_path / "nodir" / "r.parquet", "does not exist"),
    ]:
        res = run(cli, ["sweep", str(spec), "--out", str(out), "--serial"])
        assert res.exit_code == 1 and words in res.output, res.output
    assert spec.read_text(encoding="utf-8") == text and other.read_bytes() == b"precious"
    assert not (tmp_path / "nodir").exists() and not (tmp_path / "r.csv").exists()
    out = tmp_path / "r.parquet"
    assert run(cli, ["sweep", str(spec), "--out", str(out), "--serial"]).exit_code == 0
    res = run(cli, ["sweep", str(spec), "--out", str(out), "--serial"])
    assert res.exit_code == 0 and "1 tasks: 0 run, 1 resumed" in res.output
    res = run(cli, ["sweep", str(out), "--out", str(tmp_path / "s.parquet"), "--serial"])
    assert res.exit_code == 1 and "not UTF-8 text" in res.output and "Traceback" not in res.output
