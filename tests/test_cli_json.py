"""Command-line conventions: ``--json`` of every table or summary (one document on stdout,
the table's numbers, SI units in the key names), ``live --json`` as JSON lines, ``-`` as
standard output for CSV and MCAP outputs, the multi-file progress bar on a terminal, and
the optional extras a command needs named before any work.

The JSON is checked against the text the same command prints (parsed back from its
rounded digits, so each comparison is at the precision the text shows) and, where one
exists, against a value known from outside the command (the samples written, the gains a
calibration table was made with, the paper's rule for γ).
"""

from __future__ import annotations

import json
import math
import os
import re
import select
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from beaksense.cli import cli
from beaksense.io.logs import write_log_csv
from beaksense.synthetic import synthetic_free_motion, synthetic_grasp
from tests.pty_harness import wait_for_pty

BIN = str(Path(sys.executable).with_name("beaksense"))
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def numbers(text: str) -> list[float]:
    """Every number in a line of text, in order."""
    return [float(v) for v in NUMBER.findall(text)]


def close(shown: float, value: float | None, decimals: int) -> bool:
    """``value`` rounds to ``shown``, printed with ``decimals`` decimals (half a unit of
    the last digit, plus the binary round-off of the decimal)."""
    assert value is not None
    return abs(shown - value) <= 0.5 * 10.0**-decimals * (1 + 1e-9) + 1e-12 * abs(value)


def close_sig(shown: float, value: float | None, digits: int) -> bool:
    """``value`` rounds to ``shown``, printed with ``digits`` significant digits (``g``)."""
    assert value is not None
    if value == 0.0:
        return shown == 0.0
    return abs(shown - value) <= 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - digits + 1) * (
        1 + 1e-9
    )


def invoke(*args: str) -> object:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result


def json_and_text(*args: str) -> tuple[dict, str]:
    """The command with --json (stdout parsed as one document) and without (its text)."""
    r = invoke(*args, "--json")
    doc = json.loads(r.stdout)  # the whole of stdout is one JSON document
    return doc, invoke(*args).stdout


@pytest.fixture()
def grasp_log(cfg, tmp_path):
    p = tmp_path / "grasp.csv"
    rec = synthetic_grasp(cfg, 0.21, noise_nm=1e-4, seed=4).recording
    write_log_csv(rec, p)
    return p, rec


# --- --json of every table ----------------------------------------------------------------


def test_config_show_json_carries_every_key_and_derived_quantity():
    doc, text = json_and_text("config", "show")
    section = None
    seen = 0
    for line in text.splitlines():
        if line.startswith("[") and line.endswith("]"):
            section = line[1:-1]
        elif "=" in line and not line.startswith("#"):
            key, value = (part.strip() for part in line.split("#")[0].split("=", 1))
            got = doc[section][key]
            if value.startswith('"'):
                assert got == value.strip('"')
            else:
                assert close_sig(float(value), got, 6), (section, key)
            seen += 1
    assert seen == sum(len(v) for k, v in doc.items() if isinstance(v, dict))
    derived = text.split("# derived\n")[1].splitlines()
    assert len(derived) == len(doc["derived"])
    for line, row in zip(derived, doc["derived"], strict=True):
        assert row["name"] in line and line.rstrip().endswith(row["unit"])
        shown = numbers(line.split(row["name"])[1].rsplit(row["unit"], 1)[0])[0]
        assert close_sig(shown, row["value"], 6)
    # the prototype's beam (paper, Table I): EI = E·πd⁴/64
    ei = next(r["value"] for r in doc["derived"] if r["name"] == "flexural rigidity EI")
    beam = doc["beam"]
    assert ei == pytest.approx(beam["youngs_modulus_pa"] * math.pi * beam["diameter_m"] ** 4 / 64)


def test_frequencies_json_carries_the_table_and_the_cutoff():
    doc, text = json_and_text("frequencies", "--points", "4")
    lines = text.splitlines()
    rows = [numbers(line) for line in lines[2:6]]
    assert len(doc["rows"]) == 4
    for shown, row in zip(rows, doc["rows"], strict=True):
        assert close(shown[0], row["lambda"], 4)
        assert close(shown[1], row["contact_point_m"] * 1e3, 2)
        for s, w in zip(shown[2:], row["omega_rad_s"], strict=True):
            assert close(s, w, 2)
    lo, hi = doc["omega1_range_lambda_0_3_to_1_rad_s"]
    assert "[116.3, 427.4] rad/s" in text  # as test_cli pins it
    assert close(116.3, lo, 1) and close(427.4, hi, 1)
    glo = doc["omega1_range_grasp_zone_rad_s"][0]
    assert doc["recommended_cutoff_rad_s"] == glo / 7.0
    cut = re.search(r"= ([\d.]+) rad/s \(configured", text)
    assert cut is not None and close(float(cut.group(1)), doc["recommended_cutoff_rad_s"], 2)


def test_info_json_counts_what_was_written(grasp_log, tmp_path):
    path, rec = grasp_log
    doc, text = json_and_text("info", path)
    assert doc["format"] == "csv" and doc["samples"] == len(rec)
    assert numbers(text.split(": format csv,")[1])[:3] == [len(rec), rec.t[0], rec.t[-1]]
    assert doc["t_start_s"] == rec.t[0] and doc["t_end_s"] == pytest.approx(rec.t[-1], abs=1e-15)
    mcap = tmp_path / "grasp.mcap"
    invoke("convert", path, mcap)
    doc, text = json_and_text("info", mcap)
    assert doc["samples"] == len(rec)
    assert doc["sensor_configuration"] is None and "none recorded" in text
    table = text.split("messages\n")[1].splitlines()
    assert len(table) == len(doc["topics"]) > 0
    for line, topic in zip(table, doc["topics"], strict=True):
        assert line.split() == [topic["topic"], topic["message_type"], str(topic["messages"])]


def test_calibrate_threshold_json_follows_the_papers_rule(cfg, tmp_path):
    logs = []
    for seed in (1, 2):
        p = tmp_path / f"free{seed}.csv"
        write_log_csv(synthetic_free_motion(cfg, noise_nm=5e-4, seed=seed), p)
        logs.append(p)
    doc, text = json_and_text("calibrate-threshold", *logs, "--margin", "0.5")
    # γ = max |residue| + 50 % (paper, IV-A), from the rows the JSON carries
    worst = max(f["max_abs_residue_nm"] for f in doc["files"])
    assert doc["impact_threshold_nm"] == pytest.approx(1.5 * worst, rel=4 * 2.0**-52)
    lines = text.splitlines()
    for line, row in zip(lines, doc["files"], strict=False):
        assert line.startswith(f"{row['path']}: {row['samples']} samples")
        assert close_sig(numbers(line.split("=")[1])[0], row["max_abs_residue_nm"], 6)
    assert f"impact_threshold_nm = {doc['impact_threshold_nm']!r}" in text


def test_calibrate_gauges_json_recovers_the_gains(cfg, tmp_path):
    from beaksense.calibration import synthetic_calibration_table

    gains, offsets = (2.5e-5, -4.0e-5), (2051.0, 1987.5)
    table = synthetic_calibration_table(cfg, gains, offsets, noise_units=0.5, seed=3)
    path = tmp_path / "cal.csv"
    cols = ("position_m", "mass_kg", "gauge1_raw", "gauge2_raw")
    np.savetxt(
        path,
        np.column_stack([table[c] for c in cols]),
        delimiter=",",
        header=",".join(cols),
        comments="",
    )
    doc, text = json_and_text("calibrate-gauges", path)
    for g, gain, offset in zip(doc["gauges"], gains, offsets, strict=True):
        # the table's truth, within 5 standard errors of the fit
        assert abs(g["gain_nm_per_unit"] - gain) < 5 * g["gain_stderr_nm_per_unit"]
        assert abs(g["offset_units"] - offset) < 5 * g["offset_stderr_units"]
    for key, value in doc["calibration"].items():
        assert f"{key} = {value!r}   # [calibration]" in text
    assert doc["readings"] == table["mass_kg"].size


def test_design_json_carries_the_summary_and_the_table():
    doc, text = json_and_text("design", "--no-threshold")
    m = re.search(r"ω1,min/7 = ([\d.]+) rad/s, delay", text)
    assert m is not None and close(float(m.group(1)), doc["recommended_cutoff_rad_s"], 2)
    assert doc["recommended_cutoff_rad_s"] == pytest.approx(doc["omega1_grasp_zone_rad_s"][0] / 7)
    assert doc["impact_threshold_nm"] is None
    header = next(i for i, line in enumerate(text.splitlines()) if line.lstrip().startswith("x_c"))
    table = text.splitlines()[header + 1 :]
    table = table[: table.index("")]
    by_point = {round(r["contact_point_m"] * 1e3, 1): r for r in doc["rows"]}
    assert len(table) >= 5
    for line in table:
        v = numbers(line)
        row = by_point[v[0]]
        assert close(v[1], row["force_n"], 3) and close(v[2], row["force_limit_n"], 3)
        assert close(v[3], row["omega1_rad_s"], 1)
        assert close(v[4], row["point_std_m"]["paper"] * 1e3, 3)
        assert close(v[5], row["point_std_m"]["beaksense"] * 1e3, 3)
        assert close(v[6], row["force_std_n"]["paper"] * 1e3, 3)
        assert close(v[8], row["point_bias_m"] * 1e3, 3)


def test_optimise_json_carries_the_designs_and_the_best_toml():
    doc, text = json_and_text("optimise", "--materials", "peek")
    row = next(line for line in text.splitlines() if line.split()[:1] == ["peek"])
    v = numbers(row)
    best = doc["best_by_material"]["peek"]
    assert close(v[0], best["diameter_m"] * 1e3, 2) and close(v[1], best["length_m"] * 1e3, 1)
    assert close(v[2], best["x2_m"] * 1e3, 2) and close_sig(v[3], best["mass_kg"] * 1e3, 3)
    assert close_sig(v[4], best["worst_total_error_m"] * 1e3, 3)
    assert doc["best"] == best and doc["best_config_toml"] in text
    assert best["mass_kg"] <= doc["constraints"]["max_mass_kg"]


def test_validity_json_carries_the_boundary_worst_errors_and_push(monkeypatch, tmp_path):
    monkeypatch.setattr("beaksense.cli.validity.PUSH_POINTS_M", (0.225,))  # one push: short
    r = invoke("validity", "--points", "5", "--loads", "5", "--out", tmp_path, "--json")
    doc = json.loads(r.stdout)
    md = (tmp_path / "validity.md").read_text()
    rows = [line for line in md.splitlines() if re.match(r"\| \d", line)]
    boundary = [row for row in rows if row.count("|") == 4]
    assert boundary and len(boundary) == len(doc["boundary"])
    for line, row in zip(boundary, doc["boundary"], strict=True):
        v = numbers(line)
        assert close(v[0], row["contact_arc_m"] * 1e3, 1)
        assert close(v[1], row["linear_max_tip_deflection_fraction"] * 100, 1)
        assert close(v[2], row["elastica_max_tip_deflection_fraction"] * 100, 1)
    worst = [line for line in md.splitlines() if re.match(r"\| \d+ % \|", line)]
    assert len(worst) == len(doc["worst_errors"]) == 4
    for line, row in zip(worst, doc["worst_errors"], strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert close(float(cells[0].rstrip(" %")), row["max_tip_deflection_fraction"] * 100, 0)
        for cell, key, scale, dec in (
            (cells[1], "linear_point_error_m", 1e3, 3),
            (cells[3], "elastica_point_error_m", 1e3, 4),
        ):
            if row[key] is None:
                assert cell == "nan"
            else:
                assert close(float(cell), row[key] * scale, dec)
    (push_line,) = [line for line in md.splitlines() if line.startswith("| 225 |")][:1]
    first = doc["push"][0]
    assert first["first_contact_m"] == 0.225 and first["statics"] == "auto"
    assert close(numbers(push_line)[1], first["tip_deflection_fraction"] * 100, 1)
    assert len(doc["push"]) == 2  # auto and linear statics


def test_control_report_json_carries_the_targets(monkeypatch, tmp_path):
    from beaksense.report import control as report
    from beaksense.report.control import ControlStudy, GraspMetrics

    # a study of known numbers: the command's run replaced, its table and JSON kept
    grasps = [
        GraspMetrics(0.19, 0.3, seed, err, settle, over, 0.2, 0.4, 0.9, False)
        for seed, (err, settle, over) in enumerate([(0.01, 0.12, 0.03), (0.07, 0.2, 0.05)])
    ]
    study = ControlStudy(grasps=grasps, seeds=2)

    class NoFigure:
        def savefig(self, path, **_kw):
            Path(path).write_bytes(b"")

    monkeypatch.setattr(report, "run_study", lambda *a, **k: study)
    monkeypatch.setattr(report, "force_figure", lambda _s: NoFigure())
    doc, text = json_and_text("control-report", "--out", tmp_path, "--seeds", "2")
    rows = {t["target"]: t for t in doc["targets"]}
    steady = rows["steady-state error (mean F, last 0.2 s)"]
    assert steady["median"] == pytest.approx(0.04) and steady["worst"] == 0.07
    assert steady["met"] is False and steady["runs_outside"] == "1/2"
    assert steady["unit"] == "fraction"
    settling = rows["settling to ±5 % after impact [s]"]
    assert settling["unit"] == "s" and settling["worst"] == 0.2 and settling["met"] is True
    assert "| steady-state error (mean F, last 0.2 s) | ≤ 5 % | +4.0 % | +7.0 % | 1/2 |" in text
    assert [g["steady_error"] for g in doc["grasps"]] == [0.01, 0.07]


def test_sweep_json_carries_the_summary(tmp_path):
    pytest.importorskip("pyarrow")
    spec = tmp_path / "sweep.toml"
    spec.write_text(
        '[sweep]\ncontact_points_mm = [240]\nseeds = 1\nnoise = "typical"\n\n'
        '[[design]]\nname = "prototype"\n'
    )
    out = tmp_path / "out.parquet"
    r = invoke("sweep", spec, "--out", out, "--serial", "--json")
    doc = json.loads(r.stdout)
    assert doc["tasks"] == doc["ran"] == 1 and doc["failed"] == {}
    (row,) = doc["rows"]
    assert row["design"] == "prototype" and row["contact_point_m"] == 0.24
    assert abs(row["point_bias_m"]) < 5e-3  # the estimate within 5 mm of the simulated contact
    text = invoke("sweep", spec, "--out", out, "--serial").stdout  # resumed: the same rows
    line = next(line for line in text.splitlines() if line.split()[:1] == ["prototype"])
    cells = line.split()  # design, x_c, valid/tasks, σx MC, σx pred, bias, σF MC, σF pred
    assert close(float(cells[1]), row["contact_point_m"] * 1e3, 1)
    assert cells[2] == f"{row['valid']}/{row['tasks']}"
    assert cells[3] == "nan" and row["point_std_m"] is None  # one seed: no spread
    assert close(float(cells[4]), row["predicted_point_std_m"] * 1e3, 4)
    assert close(float(cells[5]), row["point_bias_m"] * 1e3, 4)
    assert close(float(cells[7]), row["predicted_force_std_n"] * 1e3, 4)


def test_estimate_json_many_files_is_one_document(grasp_log, tmp_path):
    path, _ = grasp_log
    other = tmp_path / "b.csv"
    other.write_bytes(path.read_bytes())
    r = invoke("estimate", path, other, "--json")
    doc = json.loads(r.stdout)
    assert [len(f["events"]) for f in doc["files"]] == [1, 1]
    assert abs(doc["files"][0]["events"][0]["contact_point_m"] - 0.21) < 1e-3


# --- live --json ---------------------------------------------------------------------------


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")
def test_live_json_streams_one_object_per_line(tmp_path):
    link = tmp_path / "beak0"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    emu = subprocess.Popen(
        [
            *(BIN, "emulate", "--pty", str(link), "--speed", "4", "--connect-timeout", "120"),
            *("--report", str(tmp_path / "sent.json")),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )
    wait_for_pty(link, emu)
    live = subprocess.Popen(
        [BIN, "live", "--port", str(link), "--exit-after-idle", "5", "--duration", "60", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    try:
        emu_out, _ = emu.communicate(timeout=60)
        live_out, live_err = live.communicate(timeout=60)
    finally:
        for p in (emu, live):
            if p.poll() is None:
                p.kill()
    assert emu.returncode == 0, emu_out.decode()
    assert live.returncode == 0, live_err.decode()
    lines = live_out.decode().splitlines()
    objects = [json.loads(line) for line in lines]  # every stdout line is one JSON object
    types = [o["type"] for o in objects]
    assert types == ["impact", "event", "summary"], types
    impact, event, summary = objects
    assert event["valid"] and abs(event["contact_point_m"] - 0.24) < 2e-3
    assert event["impact_time_s"] == impact["impact_time_s"]
    sent = json.loads((tmp_path / "sent.json").read_text())
    assert summary["stats"]["received"] == sent["sent_good"]
    assert summary["events"] == [{k: v for k, v in event.items() if k != "type"}]
    err = live_err.decode()
    assert "# listening on" in err and "samples received" in err  # the text on stderr


# --- - as standard output ------------------------------------------------------------------


def test_dash_writes_csv_and_mcap_to_stdout(grasp_log, tmp_path):
    path, rec = grasp_log
    file_csv = tmp_path / "samples.csv"
    r = invoke("estimate", path, "--samples", file_csv)
    piped = invoke("estimate", path, "--samples", "-")
    assert piped.stdout_bytes == file_csv.read_bytes()  # the CSV alone on stdout
    assert "contact event(s)" in piped.stderr and "contact event(s)" in r.stdout
    # MCAP: the bytes on stdout are a complete MCAP of the estimate
    out = invoke("estimate", path, "--out", "-")
    mcap = tmp_path / "piped.mcap"
    mcap.write_bytes(out.stdout_bytes)
    doc = json.loads(invoke("info", mcap, "--json").stdout)
    assert doc["format"] == "mcap" and doc["samples"] == len(rec)
    # recordings: a log CSV, the same as the file's
    for args in (("synthesize",), ("convert", path)):
        to_file = tmp_path / f"{args[0]}.csv"
        invoke(*args, *(["--out"] if args[0] == "synthesize" else []), to_file)
        piped = invoke(*args, *(["--out"] if args[0] == "synthesize" else []), "-")
        assert piped.stdout_bytes == to_file.read_bytes()
        assert "standard output" in piped.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["estimate", "{log}", "--plot", "-"], "--plot -: a plot cannot go to standard output"),
        (["estimate", "{log}", "--samples", "-", "--json"], "both write to standard output"),
        (["estimate", "{log}", "--samples", "-", "--out", "-"], "only one output can go"),
        (["design", "--out", "-"], "--out -: a directory cannot go"),
        (["validity", "--out", "-"], "--out -: a directory cannot go"),
        (["demo", "--out", "-"], "--out -: a directory cannot go"),
        (["live", "--port", "/dev/null", "--record", "-"], "--record -: the live recording"),
        (["live", "--port", "/dev/null", "--summary", "-"], "--summary -: a JSON file"),
        (["calibrate-gauges", "{log}", "--write", "-"], "--write -: a configuration file"),
    ],
)
def test_dash_where_it_makes_no_sense_is_a_clear_error(grasp_log, args, message):
    path, _ = grasp_log
    r = CliRunner().invoke(cli, [a.format(log=path) for a in args])
    assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output


# --- the multi-file progress bar on a terminal ---------------------------------------------


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")
def test_progress_bar_on_a_terminal(grasp_log, tmp_path):
    path, _ = grasp_log
    runs = tmp_path / "runs"
    runs.mkdir()
    for name in ("a.csv", "b.csv"):
        (runs / name).write_bytes(path.read_bytes())
    master, slave = os.openpty()  # stderr a terminal: the bar is drawn
    proc = subprocess.Popen(
        [BIN, "estimate", str(runs / "*.csv"), "--jobs", "1"],
        stdout=subprocess.PIPE,
        stderr=slave,
        stdin=subprocess.DEVNULL,
    )
    os.close(slave)
    seen = b""
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.5)
            if ready:
                try:
                    chunk = os.read(master, 4096)
                except OSError:  # the child closed the terminal
                    break
                if not chunk:
                    break
                seen += chunk
            elif proc.poll() is not None:
                break
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    text = seen.decode(errors="replace")
    assert proc.returncode == 0, text
    assert "internal error" not in text and "estimating" in text
    assert out.decode().startswith("# 2 recordings, 2 contact event(s)")


# --- optional extras named before any work ----------------------------------------------------


def _never(*_a, **_k):
    raise AssertionError("the command started its work before naming the missing extra")


@pytest.mark.parametrize(
    ("module", "args", "work", "extra"),
    [
        (
            "matplotlib",
            ["reproduce", "--quick", "--out", "{tmp}/r"],
            "beaksense.report:run_reproduction",
            "plot",
        ),
        ("matplotlib", ["demo", "--out", "{tmp}/d"], "beaksense.demo:run_demo", "plot"),
        ("matplotlib", ["validity", "--out", "{tmp}/v"], "beaksense.cli.validity:_compute", "plot"),
        (
            "matplotlib",
            ["control-report", "--quick", "--out", "{tmp}/c"],
            "beaksense.report.control:run_study",
            "plot",
        ),
        (
            "matplotlib",
            ["design", "--out", "{tmp}/x"],
            "beaksense.design.assessment:assess_design",
            "plot",
        ),
        (
            "matplotlib",
            ["optimise", "--out", "{tmp}/o"],
            "beaksense.design.optimise:optimise_design",
            "plot",
        ),
        (
            "matplotlib",
            ["estimate", "{log}", "--plot", "{tmp}/p.png"],
            "beaksense.batch:run_file",
            "plot",
        ),
        (
            "pyarrow",
            ["sweep", "{spec}", "--out", "{tmp}/s.parquet", "--serial"],
            "beaksense.design.sweep:run_sweep",
            "parquet",
        ),
        (
            "distributed",
            ["sweep", "{spec}", "--out", "{tmp}/s.parquet"],
            "beaksense.design.sweep:run_sweep",
            "dask",
        ),
        (
            "pyarrow",
            ["simulate", "--contact-mm", "200", "--out", "{tmp}/s.parquet"],
            "beaksense.sim.scenarios:simulate_grasp",
            "parquet",
        ),
        (
            "mcap",
            ["estimate", "{log}", "--out", "{tmp}/e.mcap"],
            "beaksense.batch:run_file",
            "mcap",
        ),
        (
            "pyarrow",
            ["estimate", "{log}", "--samples", "{tmp}/e.parquet"],
            "beaksense.batch:run_file",
            "parquet",
        ),
        (
            "serial",
            ["live", "--port", "/dev/null", "--duration", "1"],
            "beaksense.io.live:run_serial",
            "live",
        ),
        (
            "mcap",
            ["convert", "{log}", "{tmp}/c.mcap"],
            "beaksense.io.formats:convert_recording",
            "mcap",
        ),
    ],
)
def test_a_missing_extra_is_named_before_any_work(
    monkeypatch, grasp_log, tmp_path, module, args, work, extra
):
    import importlib

    path, _ = grasp_log
    spec = tmp_path / "sweep.toml"
    spec.write_text('[sweep]\ncontact_points_mm = [240]\nseeds = 1\n\n[[design]]\nname = "p"\n')
    where, _, name = work.partition(":")
    monkeypatch.setattr(importlib.import_module(where), name, _never)
    monkeypatch.setitem(sys.modules, module, None)  # as if not installed
    r = CliRunner().invoke(cli, [a.format(tmp=tmp_path, log=path, spec=spec) for a in args])
    assert r.exit_code == 1, r.output
    assert f"pip install 'beaksense[{extra}]'" in r.output
    assert "AssertionError" not in r.output and "internal error" not in r.output


def test_a_missing_extra_in_a_fresh_process(tmp_path):
    """The real import path: a sitecustomize that makes matplotlib unimportable, and
    records the modules loaded at exit: the reproduction's were never imported."""
    block = tmp_path / "block"
    block.mkdir()
    loaded = tmp_path / "loaded.txt"
    (block / "sitecustomize.py").write_text(
        "import atexit, sys\n"
        "class _Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'matplotlib':\n"
        "            raise ImportError('blocked by the test')\n"
        "        return None\n"
        "sys.meta_path.insert(0, _Block())\n"
        f"atexit.register(lambda: open({str(loaded)!r}, 'w').write('\\n'.join(sys.modules)))\n"
    )
    paths = [str(block), *filter(None, [os.environ.get("PYTHONPATH")])]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    for args, work in (
        (["reproduce", "--quick", "--out", str(tmp_path / "r")], "beaksense.report.run"),
        (["demo", "--out", str(tmp_path / "d")], "beaksense.demo"),
    ):
        proc = subprocess.run([BIN, *args], capture_output=True, text=True, env=env, timeout=60)
        assert proc.returncode == 1, proc.stderr
        assert "pip install 'beaksense[plot]'" in proc.stderr
        modules = loaded.read_text().split()
        assert "beaksense.cli.report" in modules and work not in modules
        assert not Path(args[-1]).exists()  # nothing was started
