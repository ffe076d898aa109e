"""The command line: every subcommand on the prototype, and its error messages."""

from __future__ import annotations

import json

import click
import pytest
from click.testing import CliRunner

from beaksense.cli import cli
from beaksense.io.logs import write_log_csv
from beaksense.synthetic import synthetic_free_motion, synthetic_grasp


@pytest.fixture()
def runner():
    return CliRunner()


@pytest.fixture()
def grasp_log(cfg, tmp_path):
    p = tmp_path / "grasp.csv"
    write_log_csv(synthetic_grasp(cfg, 0.21, noise_nm=1e-4, seed=4).recording, p)
    return p


def test_config_show_defaults_and_file(runner, tmp_path):
    r = runner.invoke(cli, ["config", "show"])
    assert r.exit_code == 0 and "flexural rigidity EI" in r.output and "0.0558841" in r.output
    p = tmp_path / "c.toml"
    p.write_text("[beam]\nlength_m = 0.25\n[gauges]\n[estimator]\n")
    r = runner.invoke(cli, ["config", "show", str(p)])
    assert r.exit_code == 0 and "length_m               = 0.25" in r.output


def test_config_errors_exit_nonzero_with_key_and_file(runner, tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[beam]\nlenght_m = 0.25\n[gauges]\n[estimator]\n")
    r = runner.invoke(cli, ["config", "show", str(p)])
    assert r.exit_code != 0 and "lenght_m" in r.output and str(p) in r.output


def test_frequencies(runner):
    r = runner.invoke(cli, ["frequencies"])
    assert r.exit_code == 0
    assert "[116.3, 427.4] rad/s" in r.output
    assert "recommended low-pass cut-off" in r.output


def test_estimate_table_json_and_plot(runner, grasp_log, tmp_path):
    r = runner.invoke(cli, ["estimate", str(grasp_log)])
    assert r.exit_code == 0 and " 210." in r.output and "yes" in r.output
    r = runner.invoke(cli, ["estimate", str(grasp_log), "--json"])
    assert r.exit_code == 0
    data = json.loads(r.output)
    (event,) = data["events"]
    for key in ("impact_time_s", "estimate_time_s", "contact_point_m", "force_n", "valid"):
        assert key in event
    assert event["valid"] and abs(event["contact_point_m"] - 0.21) < 1e-3
    png = tmp_path / "out.png"
    r = runner.invoke(cli, ["estimate", str(grasp_log), "--plot", str(png), "--batch"])
    assert r.exit_code == 0 and png.stat().st_size > 10_000


def test_estimate_bad_log_names_line(runner, tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t,gamma1,gamma2,theta_m\n0,1,2,3\n0.005,x,2,3\n")
    r = runner.invoke(cli, ["estimate", str(p)])
    assert r.exit_code != 0 and "bad.csv:3: column 'gamma1'" in r.output


def test_calibrate_threshold(runner, cfg, tmp_path):
    logs = []
    for seed in (1, 2):
        p = tmp_path / f"free{seed}.csv"
        write_log_csv(synthetic_free_motion(cfg, noise_nm=5e-4, seed=seed), p)
        logs.append(str(p))
    r = runner.invoke(cli, ["calibrate-threshold", *logs])
    assert r.exit_code == 0 and "impact_threshold_nm =" in r.output


def test_synthesize_then_estimate(runner, tmp_path):
    p = tmp_path / "s.csv"
    r = runner.invoke(cli, ["synthesize", "--contact-mm", "150", "--out", str(p)])
    assert r.exit_code == 0
    r = runner.invoke(cli, ["estimate", str(p), "--json"])
    assert abs(json.loads(r.output)["events"][0]["contact_point_m"] - 0.150) < 1e-4


def test_every_command_is_registered_and_version(runner):
    ctx = click.Context(cli)
    names = cli.list_commands(ctx)
    # registered by name, imported on lookup: each name resolves to its own command
    for name in names:
        command = cli.get_command(ctx, name)
        assert isinstance(command, click.Command) and command.name == name
    assert cli.get_command(ctx, "nosuch") is None
    assert names == [
        "calibrate-gauges",
        "calibrate-threshold",
        "config",
        "control-report",
        "convert",
        "demo",
        "design",
        "emulate",
        "estimate",
        "frequencies",
        "info",
        "live",
        "optimise",
        "reproduce",
        "rezero",
        "ros2",
        "simulate",
        "sweep",
        "synthesize",
        "validate",
        "validity",
    ]
    r = runner.invoke(cli, ["--version"])
    assert r.exit_code == 0 and r.output == "beaksense, version 0.1.0\n"


def test_a_reader_that_goes_away_is_not_an_error(tmp_path):
    # `beaksense estimate … | head`: the pipe closes before the output is written
    import subprocess
    import sys

    log = tmp_path / "g.csv"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "beaksense.cli",
            "synthesize",
            "--contact-mm",
            "200",
            "--out",
            str(log),
        ],
        check=True,
        capture_output=True,
    )
    p = subprocess.Popen(
        [sys.executable, "-m", "beaksense.cli", "estimate", str(log), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    p.stdout.close()
    err = p.stderr.read().decode()
    p.stderr.close()
    assert p.wait() == 141 and "Traceback" not in err and "Error" not in err


# --- sidecars, globs, directories, extras, pipes -------------------------------------------


def test_a_glob_skips_the_sidecars_of_its_recordings(runner, tmp_path, cfg):
    from beaksense.io.formats import write_recording

    for i, x in enumerate((0.2, 0.22)):
        write_recording(synthetic_grasp(cfg, x, seed=i).recording, tmp_path / f"r{i}.csv", cfg)
    assert (tmp_path / "r0.csv.toml").is_file()
    r = runner.invoke(cli, ["estimate", str(tmp_path / "*")])
    assert r.exit_code == 0, r.output
    assert "# 2 recordings" in r.output and ".toml" not in r.output
    # as the shell expands runs/* (every file named): the sidecars beside their recordings
    shell = sorted(str(p) for p in tmp_path.iterdir())
    assert len(shell) == 4
    r = runner.invoke(cli, ["estimate", *shell])
    assert r.exit_code == 0, r.output
    assert "# 2 recordings" in r.output and ".toml" not in r.output
    # a sidecar named alone as LOG is still refused: it is not a recording
    r = runner.invoke(cli, ["estimate", str(tmp_path / "r0.csv.toml")])
    assert r.exit_code == 1 and "'.toml'" in r.output


def test_a_csv_output_never_overwrites_a_sidecar_it_would_replace(runner, grasp_log, tmp_path):
    cfg_file = tmp_path / "q.csv.toml"
    cfg_file.write_text("[beam]\nlength_m = 0.3\n")
    precious = cfg_file.read_bytes()
    cases = [
        ["simulate", "--free", "--config", str(cfg_file), "--out", str(tmp_path / "q.csv")],
        [
            "estimate",
            str(grasp_log),
            "--config",
            str(cfg_file),
            "--samples",
            str(tmp_path / "q.csv"),
        ],
        ["convert", str(grasp_log), str(tmp_path / "q.csv"), "--config", str(cfg_file)],
    ]
    for args in cases:
        for force in ([], ["--force"]):  # an input, even with --force
            r = runner.invoke(cli, [*args, *force])
            assert r.exit_code == 1 and "is the input" in r.output, (args, r.output)
    assert cfg_file.read_bytes() == precious and not (tmp_path / "q.csv").exists()
    side = tmp_path / "n.csv.toml"
    side.write_text("precious\n")
    for args in (
        ["convert", str(grasp_log), str(tmp_path / "n.csv")],
        ["estimate", str(grasp_log), "--samples", str(tmp_path / "n.csv")],
        ["synthesize", "--out", str(tmp_path / "n.csv")],
        ["simulate", "--free", "--out", str(tmp_path / "n.csv")],
    ):
        r = runner.invoke(cli, args)
        assert r.exit_code == 1 and "n.csv.toml: exists; add --force" in r.output, args
    assert side.read_text() == "precious\n" and not (tmp_path / "n.csv").exists()
    r = runner.invoke(cli, ["convert", str(grasp_log), str(tmp_path / "n.csv"), "--force"])
    assert r.exit_code == 0 and "precious" not in side.read_text()


def test_convert_reads_a_rosbag2_directory(runner, tmp_path, cfg):
    pytest.importorskip("rosbags")
    from tests.test_rosbag_read import write_bag

    rec = synthetic_grasp(cfg, 0.22, seed=3).recording
    write_bag(tmp_path / "bag", rec, "sqlite3")
    r = runner.invoke(cli, ["convert", str(tmp_path / "bag"), str(tmp_path / "bag.csv")])
    assert r.exit_code == 0, r.output
    assert f"{len(rec)} samples" in r.output
    (tmp_path / "plain").mkdir()
    r = runner.invoke(cli, ["convert", str(tmp_path / "plain"), str(tmp_path / "p.csv")])
    assert r.exit_code == 1 and "not a rosbag2" in r.output


def test_plot_without_matplotlib_fails_before_any_work(runner, grasp_log, tmp_path, monkeypatch):
    import sys

    import beaksense.batch

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # as in a core-only install
    monkeypatch.setattr(beaksense.batch, "run_file", lambda *a, **k: pytest.fail("estimated"))
    r = runner.invoke(cli, ["estimate", str(grasp_log), "--plot", str(tmp_path / "p.png")])
    assert r.exit_code == 1 and "beaksense[plot]" in r.output and "--plot" in r.output


def test_config_init_needs_toml_and_no_recordings_sidecar(runner, grasp_log, tmp_path):
    r = runner.invoke(cli, ["config", "init", str(tmp_path / "t.json")])
    assert r.exit_code == 1 and "'.json'" in r.output and ".toml" in r.output
    assert not (tmp_path / "t.json").exists()
    r = runner.invoke(cli, ["config", "init", str(grasp_log) + ".toml", "--force"])
    assert r.exit_code == 1 and "metadata sidecar" in r.output


@pytest.mark.parametrize(("cmd", "name"), [("estimate", "f.parquet"), ("info", "f.mcap")])
def test_parquet_or_mcap_on_a_fifo_is_an_error_not_a_hang(runner, tmp_path, cmd, name):
    import contextlib
    import os
    import threading

    fifo = tmp_path / name
    os.mkfifo(fifo)  # no writer: opening it for reading would block forever

    done = threading.Event()
    opened: list[bool] = []

    def unblock() -> None:  # should the check regress: a writer comes and goes, no hang
        while not done.wait(0.2):  # until the command returns (a loaded machine may open
            with contextlib.suppress(OSError):  # late); ENXIO: no reader has it open
                os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
                opened.append(True)

    writer = threading.Thread(target=unblock, daemon=True)
    writer.start()
    try:
        r = runner.invoke(cli, [cmd, str(fifo)])
    finally:
        done.set()
        writer.join()
    assert not opened, f"{cmd} opened the FIFO before refusing it"
    assert r.exit_code == 1 and "seekable regular file" in r.output and name in r.output
