"""Live force control end to end: the FE board on a pty ↔ `beaksense live --control force`.

Both are real subprocesses of the CLI, in real time: `beaksense emulate --model fe` runs the
FE beak as a board that takes command lines, `beaksense live --control force` closes the
loop. The regulated force is the board's ground truth (its ``--report``), not the host's
estimate. Each fault (lost command lines, a stalled board, a reset) must end in a safe
state: the force never passes the limit and the beak is not pushed blind.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.control import force_bound_n
from tests.pty_harness import wait_for_pty

BIN = [str(Path(sys.executable).with_name("beaksense"))]
#: One configuration for the board and the host: the prototype with its compliant servo.
CONFIG = str(Path(__file__).resolve().parent.parent / "examples" / "prototype-compliant-servo.toml")
LIMIT_N = SensorConfig().control.force_limit_n
F_REF = 0.3
T = SensorConfig().estimator.sample_period_s

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")


def _run(tmp: Path, faults: str = "", duration: float = 3.2, hold: float = 1.0):
    link = tmp / "beak"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    emu = subprocess.Popen(
        [
            *BIN,
            "emulate",
            "--pty",
            str(link),
            "--model",
            "fe",
            "--config",
            CONFIG,
            "--contact-mm",
            "200",
            "--duration",
            str(duration),
            "--faults",
            faults,
            "--report",
            str(tmp / "board.json"),
            "--connect-timeout",
            "120",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )
    wait_for_pty(link, emu)  # the FE board builds its model first; live then finds it
    live = subprocess.Popen(
        [
            *BIN,
            "live",
            "--port",
            str(link),
            "--config",
            CONFIG,
            "--control",
            "force",
            "--force-n",
            str(F_REF),
            "--hold-s",
            str(hold),
            "--exit-after-idle",
            "0.6",
            "--duration",
            "30",
            "--summary",
            str(tmp / "summary.json"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )
    try:
        emu_out, _ = emu.communicate(timeout=60)
        live_out, _ = live.communicate(timeout=60)
    finally:
        for p in (emu, live):
            if p.poll() is None:
                p.kill()
    assert emu.returncode == 0, emu_out.decode()
    assert live.returncode == 0, live_out.decode()
    board = json.loads((tmp / "board.json").read_text())
    summary = json.loads((tmp / "summary.json").read_text())
    return board, summary, live_out.decode() + emu_out.decode()


def _arrays(board: dict) -> tuple[np.ndarray, ...]:
    return tuple(np.asarray(board[k]) for k in ("t_s", "force_n", "target_rad", "motor_rad"))


def test_live_loop_regulates_the_true_force(tmp_path):
    board, summary, out = _run(tmp_path)
    t, force, _, _ = _arrays(board)
    log = summary["control"]["log"]
    detect = next(row[0] for row in log if row[4] == 2)
    release = next(row[0] for row in log if row[0] > detect and row[4] == 3)
    hold = (t >= release - 0.4) & (t < release)
    regulated = float(np.mean(force[hold]))
    assert abs(regulated / F_REF - 1) <= 0.05, (regulated, out)
    assert force.max() <= 1.10 * F_REF  # no overshoot past 10 %, the release included
    assert force[-1] == 0.0  # released
    assert board["commands_taken"] > 0.9 * board["sent"]
    assert summary["control"]["faults"][:1] in ([], ["board_stalled"])  # the board's end


def test_lost_command_lines_trip_the_watchdog_and_never_push(tmp_path):
    """The host sees the motor leave the commands' span, resynchronises on the reported
    angle and opens; the true force stays under the grasp's bound (it peaked at 1.7–3.5 N,
    8–16× a 0.2 N setpoint, before the safety layer)."""
    board, summary, out = _run(tmp_path, "lost_commands@1.8", duration=2.8, hold=5.0)
    t, force, target, motor = _arrays(board)
    assert board["commands_dropped"] > 0, out
    lost = (t >= 1.8) & (t < 2.3)
    assert np.all(np.diff(target[lost]) >= -1e-12)  # held, then opened: never closed
    assert force.max() <= force_bound_n(F_REF, LIMIT_N)
    assert "motor_not_following" in summary["control"]["faults"], out


def test_stalled_board_ends_released(tmp_path):
    board, summary, out = _run(tmp_path, "stall@1.8", duration=2.9, hold=5.0)
    t, force, _, motor = _arrays(board)
    assert board["stalls"] == 1
    assert "board_stalled" in summary["control"]["faults"], out
    stalled = (t >= 1.8) & (t < 2.3)
    assert np.ptp(motor[stalled]) < 1e-9  # the motor held while the board hung
    assert force[-1] == 0.0  # the board's watchdog opened it, the host's release went on
    assert force.max() <= force_bound_n(F_REF, LIMIT_N)


def test_board_reset_ends_released(tmp_path):
    board, summary, out = _run(tmp_path, "reset@1.8", duration=2.8, hold=5.0)
    t, force, target, _ = _arrays(board)
    assert board["resets"] == 1
    assert "board_reset" in summary["control"]["faults"], out
    after = t >= 1.8
    assert np.all(np.diff(target[after]) >= -1e-12)  # from the reset on, only opening
    assert force[-1] == 0.0
    assert force.max() < LIMIT_N
