"""File estimation, batch throughput and start-up time (part of ``make bench``).

* ``beaksense estimate FILE --json`` on a 2.4-hour recording (1.728 M samples, the soak
  cycle) as CSV and as Parquet, by each path the command offers, under ``/usr/bin/time -v``
  (wall time and peak RSS of the whole command, start-up included);
* ``run_batch`` on 10⁷ samples (the automatic kernel and the NumPy path) beside a plain
  NumPy reference that runs the same filters and formulas (``numpy_reference.py``), and
  the start-up of the compiled loops in a fresh process (their break-even);
* the start-up time of ``beaksense --help``;
* the CSV chunk parsers against plain ``pyarrow.csv`` and pandas, and ``beaksense
  estimate`` before/after the pyarrow chunk parser (``bench_csv.py``).

Nothing is asserted: the machines are shared, so the report gives medians and ratios
measured in the same run. Run alone with ``python benchmarks/bench_files.py`` (``--batch``: the
batch-throughput section only).
"""

from __future__ import annotations

import json
import math
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

FILE_SAMPLES = 1_728_000  # 2.4 h at 5 ms
BATCH_SAMPLES = 10_000_000
RUNS = 3


def _exe() -> str:
    return str(Path(sys.executable).with_name("beaksense"))


def timed_command(args: list[str]) -> dict:
    """Wall time [s], peak RSS [MiB] and stdout of one command under /usr/bin/time -v."""
    proc = subprocess.run(
        ["/usr/bin/time", "-v", *args], capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed: {proc.stderr[-2000:]}")
    err = proc.stderr
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", err).group(1))
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", err).group(1)
    parts = [float(p) for p in wall.split(":")]
    seconds = sum(p * 60**i for i, p in enumerate(reversed(parts)))
    return {"wall_s": seconds, "peak_rss_mib": rss / 1024, "stdout": proc.stdout}


def make_files(work: Path) -> tuple[Path, Path]:
    """The 2.4-h soak log as CSV and Parquet (same samples)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    from soak import cycle_body, write_log

    from beaksense.config import SensorConfig

    cfg = SensorConfig()
    csv_path = work / "big.csv"
    write_log(csv_path, FILE_SAMPLES, cycle_body(cfg), cfg.estimator.sample_period_s)
    table = pacsv.read_csv(
        csv_path,
        read_options=pacsv.ReadOptions(skip_rows=1),
        convert_options=pacsv.ConvertOptions(
            column_types=dict.fromkeys(
                ("t", "gamma1", "gamma2", "theta_m", "theta_l"), pa.float64()
            )
        ),
    )
    pq_path = work / "big.parquet"
    pq.write_table(table, pq_path, row_group_size=262_144)
    return csv_path, pq_path


def _median_command(args: list[str]) -> dict:
    runs = [timed_command(args) for _ in range(RUNS)]
    best = sorted(runs, key=lambda r: r["wall_s"])[len(runs) // 2]
    events = json.loads(best["stdout"])["events"]
    return {
        "wall_s": best["wall_s"],
        "peak_rss_mib": max(r["peak_rss_mib"] for r in runs),
        "events": len(events),
        "digest": json.dumps(events, sort_keys=True),
    }


def bench_file_paths(results: list[str], work: Path) -> None:
    csv_path, pq_path = make_files(work)
    help_out = subprocess.run([_exe(), "estimate", "--help"], capture_output=True, text=True)
    # the paper method (its batch driver is the vectorised one); the beaksense method once
    paper = work / "paper.toml"
    paper.write_text('[beam]\n[gauges]\n[estimator]\nmethod = "paper"\n')
    modes = [("default (blocks), paper method", ["--config", str(paper)])]
    if "--streaming" in help_out.stdout:
        modes.append(
            ("--streaming (per sample), paper method", ["--streaming", "--config", str(paper)])
        )
    modes.append(
        ("--batch (whole file in memory), paper method", ["--batch", "--config", str(paper)])
    )
    rows = []
    for label, path in (("CSV", csv_path), ("Parquet", pq_path)):
        measured = {}
        for mode, extra in modes:
            r = _median_command([_exe(), "estimate", str(path), "--json", *extra])
            measured[mode] = r
            rows.append((label, mode, r))
            print(label, mode, f"{r['wall_s']:.2f} s", f"{r['peak_rss_mib']:.0f} MiB", flush=True)
        same = len({r["digest"] for r in measured.values()}) == 1
        rows.append((label, "same events from every path", {"same": same}))
        if label == "CSV":
            r = _median_command([_exe(), "estimate", str(path), "--json"])
            rows.append((label, "default (blocks), beaksense method", r))
            print(label, "beaksense", f"{r['wall_s']:.2f} s", flush=True)
    results += [
        f"## File estimation (`beaksense estimate FILE --json`, {FILE_SAMPLES:,} samples = "
        f"{FILE_SAMPLES * 0.005 / 3600:.1f} h; median of {RUNS} runs, start-up included)",
        "",
        "| file | path | wall time [s] | µs/sample | peak RSS [MiB] | events |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for label, mode, r in rows:
        if "same" in r:
            continue
        results.append(
            f"| {label} | {mode} | {r['wall_s']:.2f} | {r['wall_s'] / FILE_SAMPLES * 1e6:.2f} | "
            f"{r['peak_rss_mib']:.0f} | {r['events']} |"
        )
    results.append("")
    results += in_process(csv_path, pq_path)
    for label in ("CSV", "Parquet"):
        by_mode = {m: r for lab, m, r in rows if lab == label and "same" not in r}
        same = next(r["same"] for lab, m, r in rows if lab == label and "same" in r)
        streaming = "--streaming (per sample), paper method"
        default = "default (blocks), paper method"
        if streaming in by_mode:
            ratio = by_mode[streaming]["wall_s"] / by_mode[default]["wall_s"]
            results.append(
                f"- {label}: the default path is {ratio:.2f}× faster than the per-sample "
                f"streaming path (target ≥ 3×); identical events from every path: {same}."
            )
        else:
            results.append(f"- {label}: identical events from every path: {same}.")
    results.append("")


def in_process(csv_path: Path, pq_path: Path) -> list[str]:
    """The same runs inside one process (``estimate_file``): no start-up in the times."""
    from beaksense.config import SensorConfig
    from beaksense.runner import estimate_file

    cfg = SensorConfig().with_values(estimator__method="paper")
    lines = [
        "In one process (`beaksense.runner.estimate_file`, median of "
        f"{RUNS}; the command above adds its start-up, mostly importing SciPy):",
        "",
        "| file | blocks [s] | streaming [s] | streaming / blocks |",
        "|---|---:|---:|---:|",
    ]
    for label, path in (("CSV", csv_path), ("Parquet", pq_path)):
        times = {}
        for mode in ("blocks", "streaming"):
            runs = []
            for _ in range(RUNS):
                t0 = time.perf_counter()
                estimate_file(path, cfg, mode)
                runs.append(time.perf_counter() - t0)
            times[mode] = statistics.median(runs)
        ratio = times["streaming"] / times["blocks"]
        lines.append(
            f"| {label} | {times['blocks']:.2f} | {times['streaming']:.2f} | {ratio:.1f}× |"
        )
        print(label, "in process", times, flush=True)
    return [*lines, ""]


def tiled_recording(n: int):
    """``n`` samples of repeated grasps (the pipeline benchmark's 4-s cycle, tiled)."""
    from run_benchmarks import long_recording

    from beaksense.recording import Recording

    cfg, rec = long_recording(250)
    reps = math.ceil(n / len(rec))
    dt = cfg.estimator.sample_period_s
    t = np.arange(n) * dt
    cols = [np.tile(c, reps)[:n] for c in (rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)]
    return cfg, Recording.from_arrays(t, *cols)


FIRST_CALL_SCRIPT = """
import sys, time
sys.path.insert(0, {here!r})
from bench_files import tiled_recording
from beaksense.estimation.pipeline import run_batch
cfg, rec = tiled_recording(20_000)
run_batch(cfg, rec, kernel="numpy")
t0 = time.perf_counter()
run_batch(cfg, rec, kernel="compiled")
t1 = time.perf_counter()
run_batch(cfg, rec, kernel="compiled")
t2 = time.perf_counter()
print("FIRST", (t1 - t0) - (t2 - t1))
"""


def compiled_start_up_s() -> float:
    """Wall time [s] of the compiled loops' one-off start-up in a fresh process (importing
    numba, loading the cached machine code), median of 3; the cache is warmed first."""
    script = FIRST_CALL_SCRIPT.format(here=str(HERE))
    times = []
    for _ in range(RUNS + 1):  # the first run may compile and write the cache
        out = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, check=True
        ).stdout
        times.append(float(out.split("FIRST")[-1]))
    return statistics.median(times[1:])


def bench_batch_vs_reference(results: list[str]) -> None:
    from numpy_reference import numpy_reference, reference_coefficients

    from beaksense.estimation import pipeline as pl

    cfg, rec = tiled_recording(BATCH_SAMPLES)
    n = len(rec)
    coeffs = reference_coefficients(cfg)
    compiled = not isinstance(pl.compiled_batch_kernels(), str)
    auto_kernel = "compiled" if pl.uses_compiled_kernels(n) and compiled else "numpy"
    if compiled:  # load the compiled loops outside the timed runs (start-up: below)
        pl.run_batch(cfg, tiled_recording(1000)[1], kernel="compiled")
    times: dict[str, list[float]] = {"auto": [], "numpy": [], "reference": []}
    outputs = {}
    for _ in range(RUNS):  # interleaved, so that all three see the same machine load
        for name in times:
            t0 = time.perf_counter()
            if name == "reference":
                numpy_reference(coeffs, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)
            else:
                outputs[name] = pl.run_batch(cfg, rec, kernel=name)
            times[name].append(time.perf_counter() - t0)
    t = {name: statistics.median(v) for name, v in times.items()}
    a, b = outputs["auto"], outputs["numpy"]
    same = np.array_equal(a.phase, b.phase) and np.array_equal(a.reason, b.reason)
    same = same and [e.to_json() for e in a.events] == [e.to_json() for e in b.events]
    ratio = t["auto"] / t["reference"]
    verdict = "met" if n / t["auto"] >= 1e7 and ratio <= 1.5 else "MISSED"
    results += [
        f"## Batch throughput ({n:,} samples, {len(a.events)} grasps; median of {RUNS} runs, "
        "interleaved)",
        "",
        "| implementation | time [s] | samples/s | time / reference |",
        "|---|---:|---:|---:|",
        f'| `run_batch` (state machine, events, per-sample outputs; `kernel="auto"` → '
        f"{auto_kernel}) | {t['auto']:.3f} | {n / t['auto']:.3g} | {ratio:.2f} |",
        f'| `run_batch(kernel="numpy")` (the vectorised NumPy path) | {t["numpy"]:.3f} | '
        f"{n / t['numpy']:.3g} | {t['numpy'] / t['reference']:.2f} |",
        f"| plain NumPy reference (same filters and formulas, no state machine) | "
        f"{t['reference']:.3f} | {n / t['reference']:.3g} | 1.00 |",
        "",
        f"Target: `run_batch` ≥ 1e7 samples/s and ≤ 1.5× the reference's time: {verdict} "
        f"({n / t['auto']:.3g} samples/s, {ratio:.2f}×). Both kernels give the same phases, "
        f"reasons and events: {same}.",
        "",
    ]
    if compiled:
        start = compiled_start_up_s()
        saving = (t["numpy"] - t["auto"]) / n if auto_kernel == "compiled" else math.nan
        even = start / saving if saving > 0 else math.inf
        results += [
            f"Compiled loops' one-off start-up in a fresh process (import numba, load the "
            f"cached machine code): {start * 1e3:.0f} ms (median of {RUNS}); they save "
            f"{saving * 1e9:.0f} ns/sample over the NumPy path, so they repay it from "
            f'{even:.2g} samples; `kernel="auto"` loads them from '
            f"{pl.COMPILED_BREAK_EVEN_SAMPLES:.2g} samples in one block (or when already "
            "loaded).",
            "",
        ]
    else:
        results += ["(numba not installed: the compiled loops were not measured)", ""]
    print(
        f"batch {n / t['auto']:.3g}/s ({auto_kernel}), numpy {n / t['numpy']:.3g}/s, "
        f"reference {n / t['reference']:.3g}/s",
        flush=True,
    )


def bench_startup(results: list[str]) -> None:
    times = []
    for _ in range(7):
        t0 = time.perf_counter()
        subprocess.run([_exe(), "--help"], capture_output=True, check=True)
        times.append(time.perf_counter() - t0)
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, beaksense.cli as c; c.cli(['--help'], standalone_mode=False); "
            "print('HEAVY:' + ','.join(sorted(m for m in ('scipy', 'numpy', 'matplotlib', "
            "'pyarrow') if m in sys.modules)))",
        ],
        capture_output=True,
        text=True,
    )
    marks = [line for line in probe.stdout.splitlines() if line.startswith("HEAVY:")]
    heavy = marks[-1].removeprefix("HEAVY:") if marks else "?"
    results += [
        "## Start-up",
        "",
        f"`beaksense --help`: {statistics.median(times) * 1e3:.0f} ms (median of 7; "
        f"target < 500 ms). Heavy modules imported by it: {heavy or 'none'}.",
        "",
    ]
    print(f"startup {statistics.median(times) * 1e3:.0f} ms, imports {heavy}", flush=True)


def run(results: list[str], work: Path | None = None) -> None:
    """Append all three sections to ``results``."""
    import bench_csv

    bench_startup(results)
    bench_batch_vs_reference(results)
    with tempfile.TemporaryDirectory(prefix="beaksense-bench-") as tmp:
        bench_file_paths(results, work or Path(tmp))
        bench_csv.run(results, path=(work or Path(tmp)) / "big.csv")


if __name__ == "__main__":
    lines: list[str] = []
    if "--batch" in sys.argv:  # the batch-throughput section alone
        bench_batch_vs_reference(lines)
    else:
        run(lines)
    print("\n".join(lines))
