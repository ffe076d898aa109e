"""Start-up of a small ``beaksense estimate`` against ``python -c "import numpy"``.

A 547-sample recording (``beaksense simulate --contact-mm 200``) is estimated by the
console command in fresh processes, alternating with ``python -c "import numpy"``, both
repeated and reported as medians with their difference and ratio (measured in the same
run, so a shared machine's load falls on both). The design tables come from a private
disk cache (``BEAKSENSE_CACHE_DIR``), built by one cold run first and timed on its own.

Two bytecode conditions: "bytecode cached" (a private ``PYTHONPYCACHEPREFIX``, warmed
first: an installed package) and "environment as is" (``PYTHONDONTWRITEBYTECODE`` as
inherited; without cached bytecode every beaksense module is compiled at each start).

Run alone: ``python benchmarks/bench_startup.py [--out benchmarks/startup.md]``; part of
``make bench`` (``run_benchmarks.py``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPEATS = 7

#: Printed by the probe: whether the warm estimate imported SciPy (or numba).
_PROBE = """
import runpy, sys
sys.argv = ['beaksense', 'estimate', sys.argv[1]]
try:
    runpy.run_module('beaksense.cli', run_name='__main__', alter_sys=True)
except SystemExit:
    pass
heavy = {m.split('.')[0] for m in sys.modules if m.split('.')[0] in ('scipy', 'numba')}
print('HEAVY', sorted(heavy | ({'numpy.ma'} & set(sys.modules))))
"""


def _wall(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _beaksense() -> list[str]:
    exe = Path(sys.executable).with_name("beaksense")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "beaksense.cli"]


def measure(repeats: int = REPEATS) -> dict[str, object]:
    """Medians [s] of the small estimate and of ``import numpy`` in both conditions."""
    work = Path(tempfile.mkdtemp(prefix="beaksense-startup-"))
    try:
        log = work / "small.csv"
        base = dict(os.environ, BEAKSENSE_CACHE_DIR=str(work / "cache"))
        subprocess.run(
            [*_beaksense(), "simulate", "--contact-mm", "200", "--out", str(log), "--force"],
            env=base,
            check=True,
            stdout=subprocess.DEVNULL,
        )
        estimate = [*_beaksense(), "estimate", str(log)]
        numpy_only = [sys.executable, "-c", "import numpy"]
        cold_s = _wall(estimate, base)  # builds the design tables (SciPy) into the cache
        conditions = {}
        cached = {k: v for k, v in base.items() if k != "PYTHONDONTWRITEBYTECODE"}
        cached["PYTHONPYCACHEPREFIX"] = str(work / "pyc")
        for name, env in (("bytecode cached", cached), ("environment as is", base)):
            _wall(estimate, env), _wall(numpy_only, env)  # warm-up (writes the bytecode)
            est, npy = [], []
            for _ in range(repeats):  # alternate, so that the load falls on both
                est.append(_wall(estimate, env))
                npy.append(_wall(numpy_only, env))
            conditions[name] = (statistics.median(est), statistics.median(npy))
        probe = subprocess.run(
            [sys.executable, "-c", _PROBE, str(log)],
            env=cached,
            capture_output=True,
            text=True,
            check=True,
        )
        heavy = probe.stdout.strip().splitlines()[-1].removeprefix("HEAVY ")
        rows = sum(1 for _ in log.open()) - 1
        return {"cold_s": cold_s, "conditions": conditions, "heavy": heavy, "samples": rows}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def run(results: list[str], repeats: int = REPEATS) -> None:
    """Append the start-up table to ``results`` (markdown lines)."""
    m = measure(repeats)
    dont_write = os.environ.get("PYTHONDONTWRITEBYTECODE") or "unset"
    results += [
        "## Start-up: a small `estimate` against `import numpy`",
        "",
        f"`beaksense estimate` of a {m['samples']}-sample log (`simulate --contact-mm 200`) "
        f'against `python -c "import numpy"`, alternating, median of {repeats} runs each '
        "(design tables in the disk cache; `bench_startup.py`):",
        "",
        "| bytecode | small estimate | import numpy | difference | ratio |",
        "|---|---|---|---|---|",
    ]
    for name, (est, npy) in m["conditions"].items():  # type: ignore[union-attr]
        label = (
            name
            if name != "environment as is"
            else f"{name} (PYTHONDONTWRITEBYTECODE={dont_write})"
        )
        results.append(
            f"| {label} | {est:.3f} s | {npy:.3f} s | {est - npy:+.3f} s | {est / npy:.2f} |"
        )
    results += [
        "",
        f"The first estimate, with an empty cache (computes and caches the design tables with "
        f"SciPy, the large-deflection table included): {m['cold_s']:.2f} s. "
        f"Heavy modules imported by a warm estimate: {m['heavy']}.",
        "",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/startup.md"))
    parser.add_argument("--repeats", type=int, default=REPEATS)
    args = parser.parse_args()
    results = [f"# beaksense start-up ({time.strftime('%Y-%m-%d %H:%M:%S')})", ""]
    run(results, args.repeats)
    text = "\n".join(results) + "\n"
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
