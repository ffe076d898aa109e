"""Cost of one closed-loop sample: FE step, sensors, streaming pipeline, controller.

Writes ``benchmarks/control-realtime.md``: the CPU time per 5 ms sample of each part and
the real-time factor of the FE board (``beaksense emulate --model fe``), measured in one run.

    python benchmarks/bench_control.py
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from beaksense.config import SensorConfig
from beaksense.control.grasp import ControlSettings, GraspController, pipeline_config
from beaksense.estimation.pipeline import StreamingPipeline
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import SimulationParams
from beaksense.sim.stepped import SampleReader, SteppedBeak

N = 600


def main() -> None:
    rows = []
    for rigid in (False, True):
        cfg = SensorConfig().with_values(
            estimator__servo_compliance_rad_per_nm=0.0 if rigid else 1 / 0.6
        )
        sensors = sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": 0})
        params = SimulationParams(servo=ServoParams(rigid=rigid), sensors=sensors)
        th0, thc = math.radians(15), math.radians(10)
        beak = SteppedBeak(
            cfg,
            params,
            theta_l_rad=-thc,
            initial_command_rad=th0,
            contact_angle_rad=thc,
            contact_point_m=0.2,
        )
        reader = SampleReader(cfg, params)
        pipe = StreamingPipeline(pipeline_config(cfg))
        ctrl = GraspController(ControlSettings.from_config(cfg, open_angle_rad=th0), th0)
        ctrl.start()
        t_fe = t_read = t_pipe = t_ctrl = 0.0
        sample = beak.initial_sample()
        cmd = th0
        for i in range(N):
            a = time.perf_counter()
            g1, g2, tm, tl = reader.read(sample, beak.theta_l_rad)
            b = time.perf_counter()
            pipe.update(i * 0.005, g1, g2, tm, tl)
            c = time.perf_counter()
            new = ctrl.step_pipeline(pipe, tm)
            d = time.perf_counter()
            sample = beak.advance(cmd)
            e = time.perf_counter()
            cmd = new
            t_read += b - a
            t_pipe += c - b
            t_ctrl += d - c
            t_fe += e - d
        per = [x / N * 1e6 for x in (t_fe, t_read, t_pipe, t_ctrl)]
        rows.append((("rigid" if rigid else "compliant"), *per, 5000.0 / per[0]))
    lines = [
        "# Closed-loop cost per 5 ms sample",
        "",
        f"`python benchmarks/bench_control.py` ({N} samples: approach, impact, regulation "
        "at x_c = 200 mm, F_ref = 0.3 N).",
        "",
        "| servo | FE step [µs] | sensors [µs] | pipeline [µs] | controller [µs] "
        "| FE real-time factor |",
        "|---|---|---|---|---|---|",
    ]
    for servo, fe, rd, pl, ct, rt in rows:
        lines.append(f"| {servo} | {fe:.0f} | {rd:.0f} | {pl:.0f} | {ct:.1f} | {rt:.1f}× |")
    out = Path(__file__).with_name("control-realtime.md")
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
