"""Where `run_batch`'s time goes: each stage of the paper method's batch pipeline, in ns per
sample (= ms per 10⁶ samples), for the NumPy path and the compiled loops.

The stages are timed by wrapping the kernels' functions (each call adds ~0.1 µs, a few
thousand calls per 10⁶ samples: < 1 % of the total); "rest of the driver" is the total
less the stages (slicing, the outputs' first touch, the NaN fill, gathers and scatters of
the NumPy path, the events). CPU time of this process (``time.process_time``), the run
with the median total of 3, so that other processes on a shared machine count less.

    python benchmarks/batch_stages.py [--samples 1e7] [--out benchmarks/batch-stages.md]

The file ends with the same table measured before the compiled loops (kept in
``batch-stages-before.md``).
"""

from __future__ import annotations

import argparse
import collections
import functools
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

RUNS = 3


def _wrap(owner, name: str, label: str, acc: collections.Counter) -> None:
    f = getattr(owner, name, None)
    if f is None:  # (a version of the pipeline without this stage)
        return

    @functools.wraps(f)
    def timed(*args, **kwargs):
        t0 = time.process_time()
        try:
            return f(*args, **kwargs)
        finally:
            acc[label] += time.process_time() - t0

    setattr(owner, name, timed)


def stages(n: int) -> dict[str, dict[str, float]]:
    """{kernel: {stage: ns per sample}} for ``n`` samples of repeated grasps."""
    from bench_files import tiled_recording

    from beaksense.estimation import conditioning, contact, lowpass
    from beaksense.estimation import pipeline as pl
    from beaksense.model import free_motion

    # the batch driver's own module (before it was split out: the pipeline's)
    batch = sys.modules.get("beaksense.estimation.batch", pl)
    acc: collections.Counter = collections.Counter()
    wraps = [
        (
            conditioning.InputConditioner,
            "condition_arrays",
            "conditioning (hold last valid, times)",
        ),
        (lowpass.SignalFilters, "filter_arrays", "low-pass filters (lfilter)"),
        (contact.ContactEstimator, "loads_arrays", "loads, eqs. 10–11"),
        (free_motion.FreeMotionPredictor, "block", "free-motion block pass (2 lfilter, cos)"),
        (pl.BatchPipeline, "_find_impact", "residue and impact search per free segment"),
        (pl.BatchPipeline, "_walk_phases", "phase walk"),
        (contact.ContactEstimator, "check_arrays", "eq. 12 and the checks"),
        (pl.BatchPipeline, "_settle_events", "settled estimates, reason counts"),
        (pl.BatchPipeline, "_filter_compiled", "low-pass filters (compiled loop)"),
        (pl.PipelineResult, "empty", "output allocation (NaN-filled)"),
        (batch, "_batch_outputs", "output allocation (uninitialised)"),
        (pl.BatchPipeline, "_walk_compiled", "phase walk"),
    ]
    kernels = getattr(pl, "BATCH_KERNELS", None)  # None: before the compiled loops
    compiled = pl.compiled_batch_kernels() if kernels else "not in this version"
    if not isinstance(compiled, str):
        wraps.append((compiled, "walk_block", "compiled walk: residue, eqs. 10–12, checks"))
    for owner, name, label in wraps:
        _wrap(owner, name, label, acc)
    cfg, rec = tiled_recording(n)
    out: dict[str, dict[str, float]] = {}
    for kernel in ("numpy", "compiled"):
        if kernel == "compiled" and isinstance(compiled, str):
            continue
        options = {"kernel": kernel} if kernels else {}
        pl.run_batch(cfg, rec, **options)  # warm (and load the compiled loops)
        runs = []
        for _ in range(RUNS):
            acc.clear()
            t0 = time.process_time()
            pl.run_batch(cfg, rec, **options)
            total = time.process_time() - t0
            runs.append((total, dict(acc)))
        total, parts = sorted(runs, key=lambda r: r[0])[len(runs) // 2]
        # nested stages: report each one's own time
        if "residue and impact search per free segment" in parts:
            parts["phase walk"] -= parts["residue and impact search per free segment"]
        if "compiled walk: residue, eqs. 10–12, checks" in parts:
            parts["phase walk"] -= parts["compiled walk: residue, eqs. 10–12, checks"]
            parts["np.cos ×2, events from the marks"] = parts.pop("phase walk")
        parts = {k: v for k, v in parts.items() if v > 0}
        parts["rest of the driver"] = total - sum(parts.values())
        out[kernel] = {k: v / n * 1e9 for k, v in parts.items()}
        out[kernel]["total"] = total / n * 1e9
        print(kernel, f"{total / n * 1e9:.1f} ns/sample", flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=float, default=1e7)
    parser.add_argument("--out", type=Path, default=HERE / "batch-stages.md")
    args = parser.parse_args()
    n = int(args.samples)
    table = stages(n)
    lines = [
        "# Where the batch pipeline's time goes",
        "",
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}, Python {platform.python_version()}, "
        f"{platform.machine()}, NumPy {np.__version__}; `run_batch` (paper method) on "
        f"{n:,} samples of repeated grasps (one every 4 s); CPU ns per sample (= ms per "
        f"10⁶ samples), the run with the median total of {RUNS} "
        "(`python benchmarks/batch_stages.py`).",
        "",
    ]
    for kernel, parts in table.items():
        total = parts.pop("total")
        title = "NumPy path" if kernel == "numpy" else "compiled loops (numba)"
        lines += [
            f'## `kernel="{kernel}"`: {title}, {total:.1f} ns/sample ({1e9 / total:.3g} samples/s)',
            "",
            "| stage | ns/sample | share |",
            "|---|---:|---:|",
        ]
        for stage, ns in sorted(parts.items(), key=lambda kv: -kv[1]):
            lines.append(f"| {stage} | {ns:.1f} | {ns / total:.0%} |")
        lines.append("")
    before = HERE / "batch-stages-before.md"
    if before.exists():
        lines += [before.read_text(encoding="utf-8").replace("# Before", "## Before", 1)]
    text = "\n".join(lines) + "\n"
    args.out.write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
