"""`beaksense simulate --control force`: the closed loop from the command line."""

from __future__ import annotations

import re

from click.testing import CliRunner

from beaksense.cli.main import cli
from beaksense.io.formats import read_recording


def test_simulate_control_force_writes_the_closed_loop_log(tmp_path):
    out = tmp_path / "cl.csv"
    res = CliRunner().invoke(
        cli,
        [
            "simulate",
            "--control",
            "force",
            "--force-n",
            "0.3",
            "--contact-mm",
            "150",
            "--noise",
            "typical",
            "--hold-s",
            "0.6",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "setpoint 0.300 N" in res.output
    rec = read_recording(out)
    held = rec.extras["true_force_n"][-20:].mean()
    assert abs(held / 0.3 - 1) < 0.05
    assert {"command_rad", "force_est_n", "setpoint_n"} <= set(rec.extras)


def test_simulate_control_rejects_a_setpoint_over_the_limit(tmp_path):
    res = CliRunner().invoke(
        cli,
        [
            "simulate",
            "--control",
            "force",
            "--force-n",
            "5",
            "--contact-mm",
            "150",
            "--out",
            str(tmp_path / "x.csv"),
        ],
    )
    assert res.exit_code != 0
    assert "--force-n" in res.output and "force_limit_n" in res.output
    assert "Traceback" not in res.output


def test_simulate_control_force_on_the_exact_beam(tmp_path):
    """--beam nonlinear closes the loop on the geometrically exact beak: 0.6 N at 250 mm
    deflects the tip by ~24 % of L (beyond the old 10 % cap) and is held within 5 %."""
    out = tmp_path / "large.csv"
    res = CliRunner().invoke(
        cli,
        [
            "simulate",
            "--control",
            "force",
            "--force-n",
            "0.6",
            "--contact-mm",
            "250",
            "--beam",
            "nonlinear",
            "--noise",
            "typical",
            "--hold-s",
            "0.6",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    held = read_recording(out).extras["true_force_n"][-20:].mean()
    assert abs(held / 0.6 - 1) < 0.05


def test_simulate_control_says_when_the_setpoint_is_out_of_reach(tmp_path):
    """0.8 N at 285 mm is beyond the motor's travel: a warning line with the cap and its
    cause, and the summary line says the setpoint was capped (not "setpoint 0.800 N")."""
    from pathlib import Path

    config = Path(__file__).resolve().parent.parent / "examples" / "prototype-compliant-servo.toml"
    res = CliRunner().invoke(
        cli,
        [
            "simulate",
            "--control",
            "force",
            "--config",
            str(config),
            "--force-n",
            "0.8",
            "--contact-mm",
            "285",
            "--hold-s",
            "0.6",
            "--out",
            str(tmp_path / "capped.csv"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "warning: setpoint 0.8 N is out of reach at x_c = 285 mm" in res.output
    assert "the motor's travel" in res.output
    capped = re.search(r"capped at (\d+\.\d+) N: motor_travel", res.output)
    assert capped is not None, res.output
    assert 0.6 <= float(capped.group(1)) < 0.8  # the motor's travel, short of 0.8 N
