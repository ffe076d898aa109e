"""Peak memory of ``estimate`` and ``convert`` on a 24-hour recording, CSV and Parquet.

A 24-h log at 5 ms (17.28 M samples, tiled 60-s soak cycles with one grasp each) is
written as CSV, converted to Parquet with ``beaksense convert`` and back to CSV; each
command runs under ``/usr/bin/time -v`` (peak RSS of the whole process, start-up
included). The same commands on a 1-h file show whether memory grows with the file:
constant memory means the 24-h peak equals the 1-h peak. The estimator is the paper's
(its batch driver is the fastest; the input path, which is what is measured, is the same
for both methods). ``estimate -`` (standard input) is measured on the CSV too.

Results go to ``benchmarks/memory.md``. Run with ``python benchmarks/memory.py [--hours H]``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_files import timed_command  # noqa: E402
from soak import cycle_body, write_log  # noqa: E402

from beaksense.config import SensorConfig  # noqa: E402


def _exe() -> str:
    return str(Path(sys.executable).with_name("beaksense"))


def _stdin_command(args: list[str], path: Path) -> dict:
    """Like :func:`timed_command`, with ``path`` on standard input."""
    import re

    with path.open("rb") as f:
        proc = subprocess.run(
            ["/usr/bin/time", "-v", *args], stdin=f, capture_output=True, text=True, check=False
        )
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed: {proc.stderr[-2000:]}")
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr).group(1))
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", proc.stderr)
    parts = [float(p) for p in wall.group(1).split(":")]
    seconds = sum(p * 60**i for i, p in enumerate(reversed(parts)))
    return {"wall_s": seconds, "peak_rss_mib": rss / 1024, "stdout": proc.stdout}


def measure(hours: float, work: Path, paper: Path) -> list[tuple[str, dict]]:
    """Every measured command on a file of ``hours`` hours."""
    cfg = SensorConfig()
    dt = cfg.estimator.sample_period_s
    n = round(hours * 3600 / dt)
    csv_path = work / f"log-{hours:g}h.csv"
    pq_path = work / f"log-{hours:g}h.parquet"
    back = work / f"back-{hours:g}h.csv"
    mcap_path = work / f"log-{hours:g}h.mcap"
    back_mcap = work / f"back-mcap-{hours:g}h.csv"
    print(f"{hours:g} h: writing {n:,} samples", flush=True)
    write_log(csv_path, n, cycle_body(cfg), dt)
    exe, rows = _exe(), []
    size_mib = csv_path.stat().st_size / 2**20
    steps = [
        ("convert CSV → Parquet", [exe, "convert", str(csv_path), str(pq_path)]),
        (
            "estimate CSV (blocks)",
            [exe, "estimate", str(csv_path), "--json", "--config", str(paper)],
        ),
        (
            "estimate Parquet (blocks)",
            [exe, "estimate", str(pq_path), "--json", "--config", str(paper)],
        ),
        ("convert Parquet → CSV", [exe, "convert", str(pq_path), str(back)]),
        ("convert Parquet → MCAP", [exe, "convert", str(pq_path), str(mcap_path)]),
        (
            "estimate MCAP (blocks)",
            [exe, "estimate", str(mcap_path), "--json", "--config", str(paper)],
        ),
        ("convert MCAP → CSV", [exe, "convert", str(mcap_path), str(back_mcap)]),
    ]
    for label, args in steps:
        r = timed_command(args)
        r["events"] = len(json.loads(r["stdout"])["events"]) if "--json" in args else None
        rows.append((label, r))
        print(f"  {label}: {r['wall_s']:.1f} s, {r['peak_rss_mib']:.0f} MiB", flush=True)
    r = _stdin_command([exe, "estimate", "-", "--json", "--config", str(paper)], csv_path)
    r["events"] = len(json.loads(r["stdout"])["events"])
    rows.append(("estimate - (CSV on standard input)", r))
    print(f"  stdin: {r['wall_s']:.1f} s, {r['peak_rss_mib']:.0f} MiB", flush=True)
    same = _same_numbers(csv_path, back) and _same_numbers(csv_path, back_mcap)
    rows.append(
        (
            "sizes",
            {
                "csv_mib": size_mib,
                "parquet_mib": pq_path.stat().st_size / 2**20,
                "mcap_mib": mcap_path.stat().st_size / 2**20,
                "samples": n,
                "round_trip_same": same,
            },
        )
    )
    for p in (csv_path, pq_path, back, mcap_path, back_mcap):
        p.unlink()
        sidecar = p.with_name(p.name + ".toml")
        if sidecar.exists():
            sidecar.unlink()
    return rows


def _same_numbers(a: Path, b: Path) -> bool:
    """The CSV written back from Parquet has the same values as the original (float64),
    compared window by window (the two files split into blocks at different rows)."""
    import numpy as np

    from beaksense.io.formats import iter_blocks

    cols = ("t", "gamma1", "gamma2", "theta_m", "theta_l")

    def windows(path: Path, size: int = 1_000_000):
        buf = {c: [] for c in cols}
        held = 0
        for block in iter_blocks(path):
            for c in cols:
                buf[c].append(getattr(block, c))
            held += len(block)
            while held >= size:
                joined = {c: np.concatenate(buf[c]) for c in cols}
                yield {c: v[:size] for c, v in joined.items()}
                buf = {c: [v[size:]] for c, v in joined.items()}
                held -= size
        if held:
            yield {c: np.concatenate(buf[c]) for c in cols}

    for x, y in zip(windows(a), windows(b), strict=True):
        if not all(np.array_equal(x[c], y[c]) for c in cols):
            return False
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--small-hours", type=float, default=1.0)
    parser.add_argument("--out", type=Path, default=HERE / "memory.md")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="beaksense-memory-"))
    try:
        paper = work / "paper.toml"
        paper.write_text('[beam]\n[gauges]\n[estimator]\nmethod = "paper"\n')
        start = time.perf_counter()
        small = measure(args.small_hours, work, paper)
        big = measure(args.hours, work, paper)
        total = time.perf_counter() - start
    finally:
        shutil.rmtree(work, ignore_errors=True)
    s_small, s_big = dict(small)["sizes"], dict(big)["sizes"]
    lines = [
        f"# Peak memory on a {args.hours:g}-hour recording",
        "",
        "Generated by `benchmarks/memory.py`. Peak RSS of the whole `beaksense` process "
        "(`/usr/bin/time -v`, start-up and imports included) on tiled 60-s soak cycles at "
        "5 ms, paper estimator. Constant memory: the long file's peak is the short file's.",
        "",
        f"- {args.small_hours:g} h: {s_small['samples']:,} samples, CSV "
        f"{s_small['csv_mib']:.0f} MiB, Parquet {s_small['parquet_mib']:.0f} MiB, "
        f"MCAP {s_small['mcap_mib']:.0f} MiB",
        f"- {args.hours:g} h: {s_big['samples']:,} samples, CSV {s_big['csv_mib']:.0f} MiB, "
        f"Parquet {s_big['parquet_mib']:.0f} MiB, MCAP {s_big['mcap_mib']:.0f} MiB",
        "- Parquet → CSV and Parquet → MCAP → CSV give back the same float64 values: "
        f"{s_big['round_trip_same']}",
        f"- whole benchmark: {total:.0f} s",
        "",
        f"| command | peak RSS {args.small_hours:g} h [MiB] | peak RSS {args.hours:g} h [MiB] "
        f"| ratio | wall {args.hours:g} h [s] | events {args.hours:g} h |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for (label, a), (_, b) in zip(small, big, strict=True):
        if label == "sizes":
            continue
        ev = "" if b["events"] is None else str(b["events"])
        lines.append(
            f"| `{label}` | {a['peak_rss_mib']:.0f} | {b['peak_rss_mib']:.0f} | "
            f"{b['peak_rss_mib'] / a['peak_rss_mib']:.2f} | {b['wall_s']:.1f} | {ev} |"
        )
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
