"""Peak memory and time of reading MCAP: a 24-hour recording, chunk by chunk.

Writes a 24 h MCAP (17.28 M samples at 5 ms: a 2.4 s synthetic grasp tiled 36 000 times)
and runs, each under ``/usr/bin/time -v`` (peak RSS of the whole process, start-up
included):

* ``beaksense info FILE`` (every sample message read and decoded, sample by sample);
* ``beaksense estimate FILE --json`` (blocks through the batch pipeline);

and, on a 1-hour file of the same samples, these and ``estimate --streaming`` (sample by
sample), and ``info`` and ``estimate`` with the reader this one replaced (``--old PATH``: a
checkout of the previous version, run on the same file). Nothing is asserted; results go to
``benchmarks/mcap-memory.md``. Run with ``python benchmarks/mcap_memory.py [--old DIR]``.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DAY_SAMPLES = 17_280_000  # 24 h at 5 ms
HOUR_SAMPLES = 720_000


def timed(args: list[str], pythonpath: Path) -> dict:
    """Wall time [s] and peak RSS [MiB] of one command under /usr/bin/time -v."""
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    # run from a neutral directory: ``python -m`` puts the working directory first on
    # sys.path, which would shadow PYTHONPATH with the checkout the script runs in
    with tempfile.TemporaryDirectory() as cwd:
        proc = subprocess.run(
            ["/usr/bin/time", "-v", *args],
            capture_output=True,
            text=True,
            check=False,
            env=env,
            cwd=cwd,
        )
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed: {proc.stderr[-2000:]}")
    err = proc.stderr
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", err).group(1))
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", err).group(1)
    parts = [float(p) for p in wall.split(":")]
    seconds = sum(p * 60**i for i, p in enumerate(reversed(parts)))
    return {"wall_s": seconds, "peak_rss_mib": rss / 1024, "stdout": proc.stdout}


def write_tiled(path: Path, n: int) -> float:
    """An MCAP of ``n`` samples: the synthetic grasp tiled; returns the seconds taken."""
    from beaksense.config import SensorConfig
    from beaksense.io.mcap_io import McapRecordingWriter
    from beaksense.synthetic import synthetic_grasp

    cfg = SensorConfig()
    rec = synthetic_grasp(cfg, 0.2, noise_nm=2e-4, seed=0).recording
    m = len(rec)
    T = cfg.estimator.sample_period_s
    cols = [c.tolist() for c in (rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)]
    start = time.perf_counter()
    with McapRecordingWriter(path, (), "benchmark: tiled synthetic grasp", cfg) as w:
        write = w.write_sample
        for i in range(n):
            k = i % m
            write(i * T, cols[0][k], cols[1][k], cols[2][k], cols[3][k])
            if i % 1_000_000 == 0:
                print(f"  {i / n:5.1%} written", flush=True)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", type=Path, default=None, help="checkout of the previous reader")
    ap.add_argument("--out", type=Path, default=HERE / "mcap-memory.md")
    ap.add_argument("--samples", type=int, default=DAY_SAMPLES)
    ap.add_argument(
        "--hour-only",
        action="store_true",
        help="rerun the 1-hour rows only, keeping the 24-hour rows of the existing --out",
    )
    args = ap.parse_args()
    kept: list[str] = []
    if args.hour_only:
        old = args.out.read_text().splitlines()
        kept = [ln for ln in old if ln.startswith("| 24 h")]
        head = [ln for ln in old if ln.startswith("File: ")]
    py = sys.executable
    rows = []
    with tempfile.TemporaryDirectory(dir=os.environ.get("BENCH_TMP")) as tmp:
        day = Path(tmp) / "day.mcap"
        hour = Path(tmp) / "hour.mcap"
        cli = [py, "-m", "beaksense.cli"]
        if not args.hour_only:
            print(f"writing {args.samples} samples", flush=True)
            wt = write_tiled(day, args.samples)
            size = day.stat().st_size
            print(f"  {wt:.0f} s, {size / 2**20:.0f} MiB", flush=True)
            for name, cmd in [
                ("info", [*cli, "info", str(day)]),
                ("estimate (blocks)", [*cli, "estimate", str(day), "--json"]),
            ]:
                print(f"running {name} on 24 h", flush=True)
                rows.append((f"24 h, {name}", args.samples, timed(cmd, ROOT)))
        write_tiled(hour, HOUR_SAMPLES)
        hour_cmds = [
            ("info", [*cli, "info", str(hour)]),
            ("estimate (blocks)", [*cli, "estimate", str(hour), "--json"]),
            ("estimate --streaming", [*cli, "estimate", str(hour), "--json", "--streaming"]),
        ]
        for name, cmd in hour_cmds:
            print(f"running {name} on 1 h", flush=True)
            rows.append((f"1 h, {name}", HOUR_SAMPLES, timed(cmd, ROOT)))
        if args.old is not None:
            for name, cmd in hour_cmds[:2]:
                print(f"running {name} on 1 h with the previous reader", flush=True)
                rows.append((f"1 h, {name}, previous reader", HOUR_SAMPLES, timed(cmd, args.old)))
    if args.hour_only:
        file_line = head
    else:
        file_line = [
            f"File: {args.samples} samples (24 h at 5 ms), {size / 2**20:.0f} MiB of MCAP "
            f"(zstd chunks of 1 MiB, samples and joint states); written in {wt:.0f} s "
            f"({wt / args.samples * 1e6:.1f} µs per sample)."
        ]
    lines = [
        "# MCAP reading: peak memory on a 24-hour recording",
        "",
        "Generated by `python benchmarks/mcap_memory.py"
        + (" --old <previous checkout>" if args.old else "")
        + "` (shared 2-core machine; one run each; the 1-hour rows may come from a later "
        "`--hour-only` run).",
        "",
        *file_line,
        "",
        "| command | samples | wall [s] | µs / sample | peak RSS [MiB] |",
        "|---|---:|---:|---:|---:|",
        *kept,
    ]
    for name, n, r in rows:
        lines.append(
            f"| {name} | {n} | {r['wall_s']:.1f} | {r['wall_s'] / n * 1e6:.2f} | "
            f"{r['peak_rss_mib']:.0f} |"
        )
    lines += [
        "",
        "Peak RSS includes the interpreter, NumPy, SciPy and the mcap modules "
        "(about 100 MiB before the first sample). The reader holds one decompressed chunk "
        f"at a time (at most {64} MiB, the cap; the writer's chunks are 1 MiB).",
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
