"""Instructions per sample of ``StreamingPipeline.update``, counted by callgrind.

A count of executed instructions is the same on a loaded machine and an idle one, so it
compares two versions of the per-sample path where wall-clock timings cannot. Needs
``valgrind``. Usage::

    python benchmarks/instructions.py [--grasps 25] [--pythonpath OTHER_CHECKOUT]

Runs the pipeline over ``grasps`` repeated grasps (800 samples each) with and without the
update loop under ``valgrind --tool=callgrind`` and prints the difference per sample.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

SCRIPT = """
import sys
sys.path.insert(0, {bench!r})
from run_benchmarks import long_recording
from beaksense.estimation.pipeline import StreamingPipeline
cfg, rec = long_recording({grasps})
cols = (rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)
rows = list(zip(*(c.tolist() for c in cols)))
update = StreamingPipeline(cfg).update
if {run}:
    for r in rows:
        update(*r)
"""


def count(grasps: int, run: bool, pythonpath: str | None) -> int:
    env = {**os.environ, "PYTHONHASHSEED": "0", "OPENBLAS_NUM_THREADS": "1"}
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "s.py"
        script.write_text(SCRIPT.format(bench=str(HERE), grasps=grasps, run=run))
        out = subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                f"--callgrind-out-file={tmp}/cg",
                sys.executable,
                str(script),
            ],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        )
    return int(re.search(r"Collected : (\d+)", out.stderr).group(1))


def instructions_per_sample(grasps: int = 25, pythonpath: str | None = None) -> float:
    """Instructions of the update loop per sample (loop run minus set-up only)."""
    return (count(grasps, True, pythonpath) - count(grasps, False, pythonpath)) / (grasps * 800)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=25)
    ap.add_argument("--pythonpath", default=None, help="Measure another checkout's package.")
    args = ap.parse_args()
    print(f"{instructions_per_sample(args.grasps, args.pythonpath):.0f} instructions/sample")
