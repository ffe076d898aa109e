"""The same grasp simulated and live, in real time: `beaksense emulate --model fe` on a pty
against `beaksense live --control force`, both with one configuration, against
``simulate_force_control`` with the same seed, contact point, setpoint and approach start.

Settling (first true contact → end of the last 5 ms sample outside ±5 %) on the board's
true force. Real time on a shared machine: the host's replies may miss a board period now
and then, which the simulator never does.

    python benchmarks/live_vs_sim.py --out benchmarks/live-vs-sim.md
"""

from __future__ import annotations

import argparse
import json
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
    t, force = np.asarray(board["t_s"]), np.asarray(board["force_n"])
    t0 = board["first_contact_s"]
    log_end = t0 + hold_s  # the release request comes hold_s after the detected impact
    return settling_after(t, force, t0, min(t[-1], log_end), f), board


def sim_run(x_mm: float, f: float, seed: int, hold_s: float = 1.5) -> float:
    from beaksense.config import load_config
    from beaksense.report.control import settling_after
    from beaksense.sim.closed_loop import servo_from_config, simulate_force_control
    from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
    from beaksense.sim.simulator import SimulationParams

    cfg = load_config(CONFIG)
    params = SimulationParams(
        servo=servo_from_config(cfg),
        sensors=sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": seed}),
    )
    r = simulate_force_control(cfg, x_mm * 1e-3, f, params=params, duration_s=3.2)
    return settling_after(r.t_s, r.force_true_n, r.impact_time_s, r.impact_time_s + hold_s, f)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--points", default="100,150,200,250,285")
    p.add_argument("--force-n", type=float, default=0.2)
    p.add_argument("--seeds", default="0,1")
    a = p.parse_args()
    rows = []
    for x in (float(v) for v in a.points.split(",")):
        for seed in (int(v) for v in a.seeds.split(",")):
            ts = sim_run(x, a.force_n, seed)
            tl, board = live_run(x, a.force_n, seed)
            rows.append((x, seed, ts, tl, board["commands_taken"], board["sent"]))
            print(rows[-1], flush=True)
    lines = [
        "# The same grasp simulated and live (real time, pty)",
        "",
        "`python benchmarks/live_vs_sim.py " + " ".join(sys.argv[1:]) + "`",
        "",
        f"`{CONFIG.name}` for both, F_ref = {a.force_n:g} N, typical noise, the approach "
        "0.1 s after the first sample in both; settling on the board's true force.",
        "",
        "| x_c [mm] | seed | simulated [s] | live [s] | live / simulated | commands taken / "
        "samples sent |",
        "|---|---|---|---|---|---|",
    ]
    for x, seed, ts, tl, taken, sent in rows:
        lines.append(f"| {x:g} | {seed} | {ts:.3f} | {tl:.3f} | {tl / ts:.3f} | {taken}/{sent} |")
    ratios = [tl / ts for _, _, ts, tl, _, _ in rows]
    lines += ["", f"Worst ratio {max(ratios):.3f}, best {min(ratios):.3f}.", ""]
    text = "\n".join(lines)
    print(text)
    if a.out is not None:
        a.out.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
