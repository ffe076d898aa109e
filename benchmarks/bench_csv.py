"""Reading a long log CSV: the chunk parsers (``numpy.loadtxt``, ``pyarrow.csv``) against
plain ``pyarrow.csv.read_csv`` and ``pandas.read_csv``, and ``beaksense estimate`` before
and after the pyarrow chunk parser (part of ``make bench``, through ``bench_files.py``).

The file is the soak benchmark's 2.4-hour log (1.728 M samples at 5 ms, a ``#`` comment
line, then the header). In one process, taking turns (best of :data:`RUNS`, CPU and wall
time): ``iter_csv_blocks`` with every plain chunk parsed by NumPy (a core install) and as
installed (pyarrow from :data:`beaksense.io.logs.ARROW_FROM_BYTES`), then the two plain
library readers on the same file. Then ``beaksense estimate FILE --json`` with the paper
method (its batch driver is vectorised, so the reading is a visible share) in fresh
processes of the tree before the change (``--before REV``: its ``beaksense`` from git)
and of this one, taking turns; the events must be the same.

Run alone with ``python benchmarks/bench_csv.py [--before REV] [--out FILE]``.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

RUNS = 3
COLUMNS = ("t", "gamma1", "gamma2", "theta_m", "theta_l")


def _best(fn, runs: int = RUNS) -> tuple[float, float]:
    """(best wall [s], best CPU [s]) of ``fn()``."""
    wall = cpu = float("inf")
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


def in_process(results: list[str], path: Path) -> None:
    import numpy as np
    import pandas as pd
    import pyarrow as pa
    import pyarrow.csv as pacsv

    from beaksense.io import logs

    def blocks(numpy_only: bool):
        def run():
            real = logs._arrow_csv
            if numpy_only:
                logs._arrow_csv = lambda bytes_read: None
            try:
                parts = [[b[c] for c in COLUMNS] for b in logs.iter_csv_blocks(path)]
                return {c: np.concatenate([p[i] for p in parts]) for i, c in enumerate(COLUMNS)}
            finally:
                logs._arrow_csv = real

        return run

    def arrow(threads: bool):
        return lambda: pacsv.read_csv(
            path,
            read_options=pacsv.ReadOptions(skip_rows=1, use_threads=threads),
            convert_options=pacsv.ConvertOptions(column_types=dict.fromkeys(COLUMNS, pa.float64())),
        )

    readers = {
        "`iter_csv_blocks`, every chunk by `numpy.loadtxt` (core install; the reader before)": (
            blocks(True)
        ),
        "`iter_csv_blocks` as installed (chunks by `pyarrow.csv`)": blocks(False),
        "plain `pyarrow.csv.read_csv`, one thread": arrow(False),
        "plain `pyarrow.csv.read_csv`, threads": arrow(True),
        "`pandas.read_csv(comment='#')`": lambda: pd.read_csv(path, comment="#"),
    }
    same = True
    a, b = blocks(True)(), blocks(False)()
    for c in COLUMNS:
        same = same and a[c].tobytes() == b[c].tobytes()
    times = {name: (float("inf"), float("inf")) for name in readers}
    for _ in range(RUNS):  # taking turns, so that all see the same load
        for name, fn in readers.items():
            w, c = _best(fn, 1)
            times[name] = (min(times[name][0], w), min(times[name][1], c))
            print(name, f"{w:.2f} s wall, {c:.2f} s CPU", flush=True)
    ref = times[
        "`iter_csv_blocks`, every chunk by `numpy.loadtxt` (core install; the reader before)"
    ]
    n = len(a["t"])
    results += [
        f"## Reading a long log CSV ({n:,} samples, {path.stat().st_size / 2**20:.0f} MiB; "
        f"best of {RUNS}, taking turns; load average {os.getloadavg()[0]:.1f})",
        "",
        "| reader | wall [s] | CPU [s] | CPU / the NumPy chunks' |",
        "|---|---:|---:|---:|",
        *(f"| {name} | {w:.2f} | {c:.2f} | {c / ref[1]:.2f} |" for name, (w, c) in times.items()),
        "",
        f"The two chunk parsers give bit-identical columns: {same}.",
        "",
    ]


def _tree(rev: str, folder: Path) -> Path:
    """The ``beaksense`` package of commit ``rev`` extracted into ``folder``."""
    archive = folder / "tree.tar"
    with archive.open("wb") as handle:
        subprocess.run(
            ["git", "-C", str(ROOT), "archive", rev, "beaksense"], stdout=handle, check=True
        )
    with tarfile.open(archive) as tar:
        tar.extractall(folder, filter="data")
    return folder


def _estimate(path: Path, config: Path, pythonpath: Path) -> tuple[float, float, str]:
    """(wall [s], CPU [s] of the child, events JSON) of one ``beaksense estimate``."""
    exe = str(Path(sys.executable).with_name("beaksense"))
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(
        [exe, "estimate", str(path), "--json", "--config", str(config)],
        capture_output=True,
        text=True,
        check=True,
        env=env,
    ).stdout
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.dumps(json.loads(out)["events"], sort_keys=True)


def estimate_before_after(results: list[str], path: Path, rev: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        before = _tree(rev, Path(tmp))
        config = Path(tmp) / "paper.toml"
        config.write_text('[estimator]\nmethod = "paper"\n')
        trees = {"before": before, "here": ROOT}
        best = {k: (float("inf"), float("inf")) for k in trees}
        events = {}
        for _ in range(RUNS):
            for name, tree in trees.items():
                w, c, ev = _estimate(path, config, tree)
                best[name] = (min(best[name][0], w), min(best[name][1], c))
                events[name] = ev
                print("estimate", name, f"{w:.2f} s wall, {c:.2f} s CPU", flush=True)
    short = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", rev], capture_output=True, text=True
    ).stdout.strip()
    (bw, bc), (hw, hc) = best["before"], best["here"]
    results += [
        f"`beaksense estimate FILE --json` (paper method), fresh processes, best of {RUNS}, "
        f"taking turns: before ({short}) {bw:.2f} s wall / {bc:.2f} s CPU, here {hw:.2f} s "
        f"wall / {hc:.2f} s CPU (CPU ratio {hc / bc:.2f}); the same events: "
        f"{events['before'] == events['here']} ({len(json.loads(events['here']))} events).",
        "",
    ]


def make_log(work: Path) -> Path:
    from soak import cycle_body, write_log

    from beaksense.config import SensorConfig

    cfg = SensorConfig()
    path = work / "long.csv"
    write_log(path, 1_728_000, cycle_body(cfg), cfg.estimator.sample_period_s)
    return path


def former_revision() -> str | None:
    """The parent of the oldest commit with the pyarrow chunk parser (None outside git)."""
    try:
        args = ["git", "-C", str(ROOT), "log", "--format=%H", "-S", "def _arrow_rows"]
        out = subprocess.run(
            [*args, "--", "beaksense/io/logs.py"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        return None
    return out[-1] + "^" if out else None


def run(results: list[str], rev: str | None = None, path: Path | None = None) -> None:
    """Append both sections (``rev``: the tree before; default: found in git)."""
    with tempfile.TemporaryDirectory(prefix="beaksense-csv-") as tmp:
        path = path or make_log(Path(tmp))
        in_process(results, path)
        rev = rev or former_revision()
        if rev is not None:
            estimate_before_after(results, path, rev)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--before", help="commit of the tree before (for estimate)")
    parser.add_argument("--file", type=Path, help="use this log CSV instead of generating one")
    parser.add_argument("--out", type=Path, help="also write the markdown to this file")
    args = parser.parse_args()
    lines = [f"# CSV reading benchmark ({time.strftime('%Y-%m-%d %H:%M:%S')})", ""]
    run(lines, args.before, args.file)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text, encoding="utf-8")
