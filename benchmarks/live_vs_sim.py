"""The same grasp simulated and live, in real time: `beaksense emulate --model fe` on a pty
against `beaksense live --control force`, both with one configuration, against
``simulate_force_control`` with the same seed, contact point, setpoint, approach start and
the board's angles (its boot angle and its object's).

Settling (first true contact → end of the last 5 ms sample outside ±5 %) on the true
contact force at each sample, on both sides (the board's ``force_true_n``, the simulator's
``force_true_n``). Real time on a shared machine: a host reply may miss the board's next
read now and then (a late command: the board takes it with the next one), which the
simulator never does; the board counts them (``commands_late``) and the table shows them.

    python benchmarks/live_vs_sim.py --out benchmarks/live-vs-sim.md
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CONFIG = Path(__file__).resolve().parent.parent / "examples" / "prototype-compliant-servo.toml"
BIN = [sys.executable, "-m", "beaksense.cli"]


def live_run(x_mm: float, f: float, seed: int, hold_s: float = 1.5) -> tuple[float, dict]:
    from beaksense.report.control import settling_after

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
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
                str(CONFIG),
                "--contact-mm",
                f"{x_mm:g}",
                "--duration",
                "3.2",
                "--seed",
                str(seed),
                "--report",
                str(tmp / "board.json"),
                "--connect-timeout",
                "30",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=env,
        )
        # the FE board builds its model before it opens the pty: start the host after
        deadline = time.monotonic() + 120.0
        while not link.exists():
            if emu.poll() is not None or time.monotonic() > deadline:
                out = emu.communicate()[0].decode(errors="replace")
                raise SystemExit(f"the emulator opened no pty at {link}:\n{out}")
            time.sleep(0.05)
        live = subprocess.Popen(
            [
                *BIN,
                "live",
                "--port",
                str(link),
                "--config",
                str(CONFIG),
                "--control",
                "force",
                "--force-n",
                f"{f:g}",
                "--hold-s",
                f"{hold_s:g}",
                "--approach-after",
                "0.1",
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
        emu_out = emu.communicate(timeout=120)[0].decode(errors="replace")
        live_out = live.communicate(timeout=120)[0].decode(errors="replace")
        if not (tmp / "board.json").exists():
            raise SystemExit(f"no board report:\n{emu_out}\n{live_out}")
        board = json.loads((tmp / "board.json").read_text())
        summary = tmp / "summary.json"
        control = json.loads(summary.read_text()).get("control", {}) if summary.exists() else {}
        board["host_replies_late"] = control.get("replies_late", -1)
        board["host_replies_unstacked"] = control.get("replies_unstacked", -1)
    t, force = np.asarray(board["t_s"]), np.asarray(board["force_true_n"])
    t0 = board["first_contact_s"]
    log_end = t0 + hold_s  # the release request comes hold_s after the detected impact
    return settling_after(t, force, t0, min(t[-1], log_end), f), board


def sim_run(x_mm: float, f: float, seed: int, hold_s: float = 1.5) -> float:
    from beaksense.config import load_config
    from beaksense.report.control import settling_after
    from beaksense.sim.board import BOARD_CONTACT_ANGLE_RAD, BOARD_OPEN_ANGLE_RAD
    from beaksense.sim.closed_loop import servo_from_config, simulate_force_control
    from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
    from beaksense.sim.simulator import SimulationParams

    cfg = load_config(CONFIG)
    params = SimulationParams(
        servo=servo_from_config(cfg),
        sensors=sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": seed}),
    )
    r = simulate_force_control(
        cfg,
        x_mm * 1e-3,
        f,
        params=params,
        duration_s=3.2,
        open_angle_rad=BOARD_OPEN_ANGLE_RAD,  # the grasp the FE board runs
        contact_angle_rad=BOARD_CONTACT_ANGLE_RAD,
    )
    return settling_after(r.t_s, r.force_true_n, r.impact_time_s, r.impact_time_s + hold_s, f)


def loopback_run(
    x_mm: float, f: float, seed: int, hold_s: float = 1.5, late: int | None = None
) -> tuple[float, float]:
    """The live host against the FE board in process on a simulated clock, as
    ``run_loopback`` (the live code path without the machine's timing); with ``late``, the
    host's reply to sample ``late`` leaves 1 ms after the board's next read (by the host's
    clock, as a host that was held up writes it) and reaches the board with the next reply
    (a late command). Returns (settling [s], first contact [s])."""
    from beaksense.config import load_config
    from beaksense.control.live import ControlledSession
    from beaksense.report.control import settling_after
    from beaksense.sim.board import FeBoard
    from beaksense.sim.closed_loop import servo_from_config
    from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
    from beaksense.sim.simulator import SimulationParams

    cfg = load_config(CONFIG)
    params = SimulationParams(
        servo=servo_from_config(cfg),
        sensors=sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": seed}),
    )
    board = FeBoard(cfg, x_mm * 1e-3, params=params)
    clock = {"now": 0.0}
    host = ControlledSession(cfg, f, hold_s, 0.1, clock=lambda: clock["now"])
    to_board = held = b""
    T = board.period_s
    for i in range(round(3.2 / T)):
        t = board.t_s
        data = board.step(to_board)
        clock["now"] = t + 0.001  # run_loopback's host latency
        host.feed(data)
        host.tick()
        if i == late:
            clock["now"] = t + T + 0.002  # the reply leaves 1 ms after the board's next read
            held, to_board = host.outgoing(), b""
        else:
            to_board, held = held + host.outgoing(), b""
    rep = board.report
    t_s, force = np.asarray(rep.t_s), np.asarray(rep.force_true_n)
    t0 = rep.first_contact_s
    return settling_after(t_s, force, t0, min(t_s[-1], t0 + hold_s), f), t0


def worst_late(x_mm: float, f: float, seed: int, t0: float) -> tuple[float, float]:
    """The longest settling with one late command, over every sample from 25 ms before
    the first contact to 300 ms after it, and where that command was (after the contact)
    [s]."""
    T = 0.005
    first = int(t0 / T)
    runs = [
        (loopback_run(x_mm, f, seed, late=k)[0], k * T - t0) for k in range(first - 5, first + 60)
    ]
    return max(runs)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--points", default="100,150,200,250,285")
    p.add_argument("--force-n", type=float, default=0.2)
    p.add_argument("--seeds", default="0,1")
    p.add_argument(
        "--no-live",
        action="store_true",
        help="the simulator and the loopback only (no real-time run: its columns are nan)",
    )
    a = p.parse_args()
    rows = []
    for x in (float(v) for v in a.points.split(",")):
        for seed in (int(v) for v in a.seeds.split(",")):
            ts = sim_run(x, a.force_n, seed)
            tb, t0 = loopback_run(x, a.force_n, seed)
            tw, at = worst_late(x, a.force_n, seed, t0)
            if a.no_live:
                tl, board = math.nan, {"commands_taken": 0, "sent": 0, "commands_late": 0}
                board |= {"host_replies_late": 0, "host_replies_unstacked": 0}
            else:
                tl, board = live_run(x, a.force_n, seed)
            late = board["commands_late"]
            seen = (board["host_replies_late"], board["host_replies_unstacked"])
            rows.append(
                (x, seed, ts, tb, tl, board["commands_taken"], board["sent"], late, seen, tw, at)
            )
            print(rows[-1], flush=True)
    lines = [
        "# The same grasp simulated and live (real time, pty)",
        "",
        "`python benchmarks/live_vs_sim.py " + " ".join(sys.argv[1:]) + "`",
        "",
        f"`{CONFIG.name}` for both, F_ref = {a.force_n:g} N, typical noise, the approach "
        "0.1 s after the first sample in both; settling on the true contact force at each "
        "sample. Loopback: the live host against the FE board in one process on a simulated "
        "clock (`run_loopback`: the live code path, protocol and reader included, never late). "
        "Late commands: host replies that missed the board's next read and were taken with the "
        "next one (the board's count; counted in the commands taken too). Seen by the host: "
        "the replies its clock says left after the board's next read, and of those the "
        "closing ones whose step the next command did not stack on (`replies_late`, "
        "`replies_unstacked` of its summary). One late command, worst: the loopback's "
        "longest settling with the reply to one sample leaving after the board's next read, "
        "over every sample from 25 ms before the first contact to 300 ms after it (what one "
        "late command live can cost, and when after the contact it does).",
        "",
        "| x_c [mm] | seed | simulated [s] | loopback [s] | live [s] | live / simulated | "
        "commands taken / samples sent | late commands | seen by the host (not stacked on) "
        "| one late command, worst [s] (/ simulated, at) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for x, seed, ts, tb, tl, taken, sent, late, seen, tw, at in rows:
        lines.append(
            f"| {x:g} | {seed} | {ts:.3f} | {tb:.3f} | {tl:.3f} | {tl / ts:.3f} | "
            f"{taken}/{sent} | {late} | {seen[0]} ({seen[1]}) | "
            f"{tw:.3f} ({tw / ts:.3f}, +{at * 1e3:.0f} ms) |"
        )
    ratios = [r[4] / r[2] for r in rows]
    on_time = [r[4] / r[2] for r in rows if r[7] == 0 and r[4] == r[4]]
    loop = [r[3] / r[2] for r in rows]
    lines += [
        "",
        f"Worst ratio {max(ratios):.3f}, best {min(ratios):.3f}; "
        + (
            f"in the {len(on_time)} runs without a late command {max(on_time):.3f}, "
            f"{min(on_time):.3f}; "
            if on_time
            else ""
        )
        + f"loopback / simulated {max(loop):.4f}, {min(loop):.4f}; with one late command "
        + f"at worst {max(r[9] / r[2] for r in rows):.3f}, within 15 % at "
        + f"{sum(r[9] / r[2] <= 1.15 for r in rows)} of {len(rows)}.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if a.out is not None:
        a.out.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
