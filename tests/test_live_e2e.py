"""End to end: emulator on a pty → bytes → `beaksense live` → events on screen, samples on disk.

Both processes are real subprocesses of the CLI; every wait is bounded. Expectations come
from the emulator's own account of what it sent (independent of the reader).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from beaksense.io.emulator import FAULT_KINDS
from beaksense.io.formats import read_recording
from tests.pty_harness import wait_for_pty

BIN = [str(Path(sys.executable).with_name("beaksense"))]
TRUE_XC_M = 0.24

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")


def _run_pair(
    tmp: Path, faults: str, seed: int = 1, board: tuple[str, ...] = ()
) -> tuple[dict, dict, str]:
    link = tmp / "beak0"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    emu = subprocess.Popen(
        [
            *BIN,
            "emulate",
            "--pty",
            str(link),
            "--faults",
            faults,
            "--seed",
            str(seed),
            "--report",
            str(tmp / "sent.json"),
            "--connect-timeout",  # a cold machine builds the design tables first
            "120",
            "--speed",  # the checks are on counts and board time, not on the wall clock
            "4",
            *board,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )
    wait_for_pty(link, emu)
    live = subprocess.Popen(
        [
            *BIN,
            "live",
            "--port",
            str(link),
            "--record",
            str(tmp / "rec.csv"),
            "--exit-after-idle",
            "1.5",
            "--duration",
            "60",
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
    sent = json.loads((tmp / "sent.json").read_text())
    summary = json.loads((tmp / "summary.json").read_text())
    return sent, summary, live_out.decode()


def _check(tmp: Path, sent: dict, summary: dict, out: str) -> None:
    st = summary["stats"]
    # nothing good is lost: sent == received == recorded == acknowledged
    assert st["received"] == sent["sent_good"]
    assert st["recorded"] == sent["sent_good"]
    assert st["acknowledged"] == st["durable"] == sent["sent_good"]
    # every bad line counted by its kind, nothing else rejected
    expected = {k: 0 for k in st["rejected"]}
    expected.update(sent["expected_rejects"])
    assert st["rejected"] == expected
    assert st["missing_samples"] == sent["expected_missing"]
    assert st["resets"] == sent["resets"]
    assert st["reconnects"] == sent["disconnects"]
    # the recorded file holds exactly the sent samples, times strictly increasing
    rec = read_recording(tmp / "rec.csv")
    got = list(
        zip(
            rec.extras["seq"].astype(int).tolist(),
            np.round(rec.extras["t_board_s"] * 1e6).astype(int).tolist(),
            rec.extras["gauge1_raw"].tolist(),
            rec.extras["gauge2_raw"].tolist(),
            rec.extras["encoder_counts"].astype(int).tolist(),
            np.round(rec.theta_l * 1e3, 9).tolist(),
            strict=True,
        )
    )
    want = [(a, b, c, d, e, round(f, 9)) for a, b, c, d, e, f in sent["good"]]
    assert got == want
    # every sample is stamped with the host's clock too (UNIX time), in arrival order
    host = rec.extras["t_host_unix_s"]
    assert np.all(np.diff(host) >= 0) and abs(float(host[-1]) - time.time()) < 3600
    # one grasp of a synthetic object at 240 mm: one event, printed live, close to the truth
    events = summary["events"]
    assert len(events) == 1
    assert events[0]["valid"]
    assert abs(events[0]["contact_point_m"] - TRUE_XC_M) < 0.01
    assert "impact at t =" in out and "x_c =" in out


def test_clean_stream(tmp_path: Path) -> None:
    sent, summary, out = _run_pair(tmp_path, "")
    assert sent["sent_good"] > 400 and sum(sent["injected"].values()) == 0
    _check(tmp_path, sent, summary, out)
    assert summary["stats"]["rejected_total"] == 0
    print("clean:", json.dumps(summary["stats"]))


@pytest.mark.parametrize(("protocol", "seq_bits"), [("2", "16"), ("3", "8")])
def test_v2_board_and_a_narrow_seq_counter(tmp_path: Path, protocol: str, seq_bits: str) -> None:
    """A v2 (CRC-16) board is still read; an 8-bit seq wraps 8 times in the grasp and costs
    nothing (no gap, no reset, the one event at its place)."""
    board = ("--protocol", protocol, "--seq-bits", seq_bits)
    sent, summary, out = _run_pair(tmp_path, "", board=board)
    _check(tmp_path, sent, summary, out)
    st = summary["stats"]
    assert (st["rejected_total"], st["gaps"], st["resets"], st["clock_steps"]) == (0, 0, 0, 0)
    assert st["v2_lines"] == (sent["sent_good"] if protocol == "2" else 0)


def test_every_fault_injected(tmp_path: Path) -> None:
    sent, summary, out = _run_pair(tmp_path, "all", seed=1)
    assert set(sent["injected"]) == set(FAULT_KINDS)
    assert all(v == 1 for v in sent["injected"].values())
    _check(tmp_path, sent, summary, out)
    assert "board reset" in out and "reconnected" in out
    print("faults:", json.dumps(summary["stats"]), json.dumps(sent["injected"]))


@pytest.mark.parametrize("ext", ["csv", "mcap"])
def test_kill_mid_run_keeps_acknowledged_samples(tmp_path: Path, ext: str) -> None:
    """SIGKILL the live process mid-stream: every acknowledged sample is readable (an MCAP
    cut short reads its complete chunks, with a warning)."""
    link = tmp_path / "beak0"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    emu = subprocess.Popen(
        [*BIN, "emulate", "--pty", str(link), "--connect-timeout", "120"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    live = subprocess.Popen(
        [
            *BIN,
            "live",
            "--port",
            str(link),
            "--record",
            str(tmp_path / f"rec.{ext}"),
            "--acks",
            "--duration",
            "60",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
    )
    acked = 0
    try:
        deadline = time.monotonic() + 40
        assert live.stderr is not None
        while time.monotonic() < deadline:
            line = live.stderr.readline().decode()
            if line.startswith("ack "):
                acked = int(line.split()[1])
                if acked >= 150:
                    break
        live.send_signal(signal.SIGKILL)
        live.wait(timeout=10)
    finally:
        for p in (emu, live):
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)
    assert acked >= 150
    if ext == "csv":
        rec = read_recording(tmp_path / "rec.csv")  # readable: no partial last line
    else:
        from beaksense.errors import BeaksenseWarning

        with pytest.warns(BeaksenseWarning, match="cut short"):
            rec = read_recording(tmp_path / "rec.mcap")  # its complete chunks
    assert len(rec) >= acked
    assert np.all(np.diff(rec.extras["seq"]) == 1)
    print(f"kill: acknowledged {acked}, readable after SIGKILL {len(rec)}")
