"""`make bench`: speed of the pipeline (streaming vs batch), of file estimation, of start-up
and of the simulator.

Writes a markdown results file. Nothing here asserts a time: the machines are shared and
noisy, so the report gives medians of several runs and ratios measured in the same run.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

RUNS = 5


def long_recording(n_grasps: int, method: str = "paper"):
    """Repeated grasps (close, push 3°, hold, open, rest) at the prototype's 5 ms; the
    configuration with ``[estimator] method``."""
    from beaksense.config import SensorConfig
    from beaksense.synthetic import minimum_jerk, synthetic_recording

    cfg = SensorConfig().with_values(estimator__method=method)
    dt = cfg.estimator.sample_period_s
    period_s = 4.0
    t = np.arange(round(n_grasps * period_s / dt)) * dt
    phase = np.mod(t, period_s)
    push, open_angle = math.radians(3), math.radians(15)
    travel = open_angle + push
    theta = open_angle - travel * minimum_jerk((phase - 0.3) / 0.5)
    theta = theta + travel * minimum_jerk((phase - 2.5) / 0.5)
    return cfg, synthetic_recording(cfg, t, theta, 0.0, 0.2, noise_nm=2e-4, seed=1)


def bench_pipeline(results: list[str], n_grasps: int, method: str = "paper") -> None:
    from beaksense.estimation.pipeline import StreamingPipeline, run_batch, run_streaming

    cfg, rec = long_recording(n_grasps, method)
    n = len(rec)
    rows = list(
        zip(
            rec.t.tolist(),
            rec.gamma1.tolist(),
            rec.gamma2.tolist(),
            rec.theta_m.tolist(),
            rec.theta_l.tolist(),
            strict=True,
        )
    )
    per_sample = []
    for _ in range(RUNS):
        p = StreamingPipeline(cfg)
        update = p.update
        t0 = time.perf_counter()
        for row in rows:
            update(*row)
        per_sample.append((time.perf_counter() - t0) / n)
    with_arrays = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        s = run_streaming(cfg, rec)
        with_arrays.append((time.perf_counter() - t0) / n)
    # run_batch as called (kernel "auto"), and the paper method's kernels by name: at this
    # size "auto" is the NumPy path in a fresh process, so it and "numpy" take turns before
    # the compiled loops are loaded (which makes "auto" choose them), then "compiled"
    auto, names = "", []
    if method == "paper":
        from beaksense.estimation.pipeline import uses_compiled_kernels

        auto = "compiled" if uses_compiled_kernels(n) else "numpy"
        # (find_spec does not import numba: "auto" must not find the loops loaded)
        names = ["numpy"] + (["compiled"] if importlib.util.find_spec("numba") else [])
    batch = []
    kernels: dict[str, list[float]] = {name: [] for name in names}
    run_batch(cfg, rec)  # warm (the model's cached responses)
    for _ in range(RUNS):
        t0 = time.perf_counter()
        b = run_batch(cfg, rec)
        batch.append(time.perf_counter() - t0)
        if "numpy" in kernels:
            t0 = time.perf_counter()
            run_batch(cfg, rec, kernel="numpy")
            kernels["numpy"].append(time.perf_counter() - t0)
    if "compiled" in kernels:
        run_batch(cfg, rec, kernel="compiled")  # (loads the compiled loops)
        for _ in range(RUNS):
            t0 = time.perf_counter()
            run_batch(cfg, rec, kernel="compiled")
            kernels["compiled"].append(time.perf_counter() - t0)
    kernel_s = {name: statistics.median(v) for name, v in kernels.items()}
    stream_us = statistics.median(per_sample) * 1e6
    arrays_us = statistics.median(with_arrays) * 1e6
    batch_s = statistics.median(batch)
    period_us = cfg.estimator.sample_period_s * 1e6
    same = len(s.events) == len(b.events) and np.array_equal(s.phase, b.phase)
    same = same and all(a.to_json() == c.to_json() for a, c in zip(s.events, b.events, strict=True))
    stream_target = "≤ 5 µs/sample" if method == "paper" else "≤ 10 µs/sample"
    batch_target = (
        "— (≥ 1e7 samples/s on 10⁷ samples: batch throughput below)"
        if method == "paper"
        else "— (steps the scalar kernels)"
    )
    results += [
        f"## Pipeline speed, `{method}` method ({n:,} samples = "
        f"{n * cfg.estimator.sample_period_s / 3600:.2f} h at "
        f"5 ms, {len(b.events)} grasps; median of {RUNS} runs)",
        "",
        "| path | cost | ratio to the 5 ms sample period | target |",
        "|---|---|---|---|",
        f"| streaming, `StreamingPipeline.update` per sample | {stream_us:.2f} µs/sample | "
        f"{stream_us / period_us:.2e} | {stream_target} |",
        "| streaming with per-sample outputs stored (`run_streaming`) | "
        f"{arrays_us:.2f} µs/sample | "
        f"{arrays_us / period_us:.2e} | — |",
        f"| batch (`run_batch`) | {n / batch_s:.3g} samples/s ({batch_s * 1e3:.1f} ms) | "
        f"{batch_s / n * 1e6 / period_us:.2e} | {batch_target} |",
        *(
            f'| batch, `kernel="{name}"`{" (what `run_batch` chose)" if name == auto else ""}'
            f" | {n / k_s:.3g} samples/s ({k_s * 1e3:.1f} ms) | "
            f"{k_s / n * 1e6 / period_us:.2e} | — |"
            for name, k_s in kernel_s.items()
        ),
        "",
        f"Batch is {stream_us * 1e-6 * n / batch_s:.0f}× faster than streaming on the same "
        f"recording; both found the same {len(b.events)} events and phases: {same}.",
        "",
        *(
            [
                "The beaksense method's batch driver runs its scalar kernels sample by sample "
                "(identical results by construction); the paper method's is vectorised.",
            ]
            if method == "beaksense"
            else []
        ),
        "",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results.md"))
    parser.add_argument("--grasps", type=int, default=250, help="grasps in the pipeline recording")
    parser.add_argument("--no-sim", action="store_true", help="skip the simulator benchmark")
    parser.add_argument(
        "--no-files", action="store_true", help="skip file estimation, batch vs reference"
    )
    args = parser.parse_args()
    results = [
        "# beaksense benchmarks",
        "",
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}, Python {platform.python_version()}, "
        f"{platform.machine()}, NumPy {np.__version__}",
        "",
    ]
    print("pipeline ...", flush=True)
    bench_pipeline(results, args.grasps, "paper")
    bench_pipeline(results, max(10, args.grasps // 5), "beaksense")
    try:
        from instructions import instructions_per_sample

        per_sample = instructions_per_sample()
        results += [
            f"Streaming, instructions per sample (`instructions.py`, callgrind): {per_sample:.0f}.",
            "",
        ]
    except (OSError, RuntimeError, ValueError, AttributeError, subprocess.CalledProcessError):
        results += ["(valgrind not available: no instruction count)", ""]
    import bench_startup

    print("start-up of a small estimate ...", flush=True)
    bench_startup.run(results)
    if not args.no_files:
        import bench_files

        print("start-up, batch vs reference, files ...", flush=True)
        bench_files.run(results)
    if not args.no_sim:
        try:
            import bench_sim
        except ImportError:
            bench_sim = None
        if bench_sim is not None:
            print("simulator speed ...", flush=True)
            bench_sim.run(results)
            print("simulator accuracy ...", flush=True)
            bench_sim.accuracy(results)
        import bench_nonlinear

        print("geometrically exact beam: speed ...", flush=True)
        bench_nonlinear.speed(results)
    before = Path(__file__).resolve().parent / "before-refactor.md"
    if before.exists():
        results += ["", before.read_text(encoding="utf-8").replace("# Before", "## Before", 1)]
    text = "\n".join(results) + "\n"
    args.out.write_text(text)
    print(text)
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
