"""Simulator speed: wall time per simulated second of a 2 s grasp (issue 3, ``make bench``).

Target: at 120 elements the simulator runs at least 20× faster than real time. Written as
results, never asserted (no timed asserts). Run alone with
``python benchmarks/bench_sim.py``.
"""

from __future__ import annotations

import math
import time

ELEMENTS = (30, 60, 120, 240)
SIMULATED_S = 2.0
REPEATS = 3


def _time_grasp(n_elements: int, rigid: bool) -> tuple[float, float, int]:
    """(best wall time [s] of a 2 s grasp, internal step [s], substeps)."""
    from beaksense.config import SensorConfig
    from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import BeakModel, SimulationParams

    cfg = SensorConfig()
    params = SimulationParams(n_elements=n_elements, servo=ServoParams(rigid=rigid))
    model = BeakModel(cfg, params)
    man = GraspManoeuvre()
    best = math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        simulate_grasp(
            cfg, 0.24, math.radians(3.0), model=model, manoeuvre=man, duration_s=SIMULATED_S
        )
        best = min(best, time.perf_counter() - t0)
    return best, model.step_s, model.substeps


def run(results: list[str]) -> None:
    """Append markdown lines: wall time per simulated second and the ratio to real time."""
    results.append("## Simulator speed (2 s grasp, x_c = 240 mm, push 3°)")
    results.append("")
    results.append(
        "| elements | servo | internal step [ms] | wall time per simulated s [ms] | × real time |"
    )
    results.append("|---:|---|---:|---:|---:|")
    for n in ELEMENTS:
        for rigid in (False, True):
            wall, step, _ = _time_grasp(n, rigid)
            per_s = wall / SIMULATED_S
            results.append(
                f"| {n} | {'rigid' if rigid else 'compliant'} | {step * 1e3:.4f} | "
                f"{per_s * 1e3:.1f} | {1.0 / per_s:.1f} |"
            )
    results.append("")
    results.append(
        "Target: ≥ 20× real time at 120 elements. Best of "
        f"{REPEATS} runs, model assembly excluded (it is done once per sweep)."
    )
    results.append("")


if __name__ == "__main__":
    lines: list[str] = []
    run(lines)
    print("\n".join(lines))
