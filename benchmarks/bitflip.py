"""Single bit flips in a grasp log CSV without its sidecar: what does the estimator make of them?

Writes the synthetic grasp of the torture suite (x_c = 200 mm, 1e-4 N·m of gauge noise,
seed 3) as a log CSV, removes its sidecar (which would name the file's checksum), and flips
``N`` single bits (fixed seed), one per run, each in a random digit of the five columns the
estimator reads (t, gamma1, gamma2, theta_m, theta_l) of a random data row. Each flipped
file goes through ``estimate_file`` (what ``beaksense estimate`` runs) and is classified:

* **error** — a clear ``BeaksenseError`` (a cell that is no number, a time step off);
* **same numbers** — the events are those of the clean file, to the last digit;
* **flagged** — the run flagged or dropped the flipped sample (``non_finite_input`` at its
  row) or warned of it, and its events are those of the clean file within their 1σ;
* **plausible, within 1σ** — not flagged, the events within their 1σ of the clean file's,
  and the flipped reading one the beam and the sensors can give: a gauge moved by at most
  5σ of its noise, an angle by at most 0.01 rad (2 rad/s over a sample, twice the nominal
  closing rate), the time by at most 1 % of a step;
* **implausible, within 1σ** — not flagged, a reading beyond those limits, but the events
  within their 1σ (an angle that moves the gravity moment by less than the gauge noise);
  the table also counts those whose row carries a valid estimate (right within its noise);
* **plausible, beyond 1σ** — a reading within the limits that moved the events beyond
  their 1σ (the estimate's sensitivity to one sample, not a plausibility failure);
* **flagged, beyond 1σ** — flagged or warned, but the events moved, appeared or vanished;
* **silently wrong** — an implausible reading, not flagged, that moved the events beyond
  their 1σ (or made or lost one, or changed its validity).

Usage: ``python benchmarks/bitflip.py [N]`` (default 250); prints the table of
docs/torture.md's "Bit flips in a log CSV" section.
"""

from __future__ import annotations

import math
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

from beaksense.config import SensorConfig
from beaksense.errors import BeaksenseError
from beaksense.estimation.contact import Reason
from beaksense.io.formats import write_recording
from beaksense.runner import estimate_file
from beaksense.synthetic import synthetic_grasp

SEED = 2026
NOISE_NM = 1e-4
CORE = 5  # t, gamma1, gamma2, theta_m, theta_l
OUTCOMES = (
    "error",
    "same numbers",
    "flagged",
    "plausible, within 1σ",
    "implausible, within 1σ",
    "implausible, within 1σ, valid at its row",
    "plausible, beyond 1σ",
    "flagged, beyond 1σ",
    "silently wrong",
)


def _digits(lines: list[str]) -> list[tuple[int, int]]:
    """(line, column in the line) of every digit of the core cells of the data rows."""
    out = []
    for n, line in enumerate(lines[1:], start=1):
        pos = 0
        for cell in line.split(",")[:CORE]:
            out.extend((n, pos + j) for j, ch in enumerate(cell) if ch.isdigit())
            pos += len(cell) + 1
    return out


def _close(a: list, b: list) -> bool:
    """Same events, each settled estimate within its 1σ of the clean one."""
    if len(a) != len(b):
        return False
    for ea, eb in zip(a, b, strict=True):
        if ea.valid != eb.valid:
            return False
        if ea.valid:
            sx = eb.contact_point_std_m or 0.0
            sf = eb.force_std_n or 0.0
            if abs(ea.contact_point_m - eb.contact_point_m) > sx:
                return False
            if abs(ea.force_n - eb.force_n) > sf:
                return False
    return True


def _plausible(clean: str, flipped: str, column: int, period_s: float) -> bool:
    """Whether the flipped cell is a reading the beam and the sensors can give."""
    try:
        a, b = float(clean), float(flipped)
    except ValueError:
        return False
    if not math.isfinite(b):
        return False
    limit = (0.01 * period_s, 5 * NOISE_NM, 5 * NOISE_NM, 0.01, 0.01)[column]
    return abs(a - b) <= limit


def run(n: int) -> Counter:
    cfg = SensorConfig()
    rec = synthetic_grasp(cfg, 0.200, noise_nm=NOISE_NM, seed=3).recording
    rng = np.random.default_rng(SEED)
    outcomes: Counter = Counter()
    with tempfile.TemporaryDirectory() as tmp:
        clean_path = Path(tmp) / "grasp.csv"
        write_recording(rec, clean_path, cfg)
        for side in Path(tmp).glob("grasp.csv.*"):
            side.unlink()  # no sidecar: nothing names the file's checksum
        text = clean_path.read_text(encoding="ascii")
        clean = estimate_file(clean_path, cfg, keep=True)
        lines = text.split("\n")
        digits = _digits(lines)
        path = Path(tmp) / "flipped.csv"
        for _ in range(n):
            line_no, col = digits[int(rng.integers(len(digits)))]
            bit = int(rng.integers(8))
            line = lines[line_no]
            ch = chr(ord(line[col]) ^ (1 << bit))
            new = line[:col] + ch + line[col + 1 :]
            bad = list(lines)
            bad[line_no] = new
            path.write_bytes("\n".join(bad).encode("latin-1"))
            column = line[:col].count(",")
            cell_clean = line.split(",")[column]
            cell_new = new.split(",")[column]
            try:
                res = estimate_file(path, cfg, keep=True)
            except BeaksenseError:
                outcomes["error"] += 1
                continue
            except Exception as exc:  # an internal error is a defect: shown, not hidden
                outcomes[f"internal error ({type(exc).__name__})"] += 1
                continue
            row = line_no - 1
            same = [e.to_json() for e in res.events] == [e.to_json() for e in clean.events]
            assert res.result is not None and clean.result is not None
            flagged = (
                row < len(res.result.reason)
                and res.result.reason[row] == Reason.NON_FINITE_INPUT
                and clean.result.reason[row] != Reason.NON_FINITE_INPUT
            ) or len(res.warnings) > len(clean.warnings)
            close = _close(res.events, clean.events)
            plausible = _plausible(cell_clean, cell_new, column, cfg.estimator.sample_period_s)
            valid_row = row < len(res.result.reason) and res.result.reason[row] == Reason.VALID
            if same:
                outcome = "same numbers"
            elif flagged:
                outcome = "flagged" if close else "flagged, beyond 1σ"
            elif plausible:
                outcome = "plausible, within 1σ" if close else "plausible, beyond 1σ"
            elif close:
                outcome = "implausible, within 1σ"
                outcomes["implausible, within 1σ, valid at its row"] += valid_row
            else:
                outcome = "silently wrong"
            outcomes[outcome] += 1
            if outcome in ("silently wrong", "flagged, beyond 1σ", "plausible, beyond 1σ") or (
                outcome == "implausible, within 1σ" and valid_row
            ):
                print(
                    f"{outcome}: row {row} column {column} {cell_clean!r} → {cell_new!r}, "
                    f"valid at its row {valid_row}, "
                    f"events {[(e.contact_point_m, e.force_n) for e in res.events]}",
                    file=sys.stderr,
                )
    return outcomes


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 250
    outcomes = run(n)
    print("| outcome | flips |")
    print("|---|---|")
    for name in OUTCOMES:
        print(f"| {name} | {outcomes.get(name, 0)} |")
    for name, count in outcomes.items():
        if name not in OUTCOMES:
            print(f"| {name} | {count} |")
    total = sum(v for k, v in outcomes.items() if not k.endswith("valid at its row"))
    print(f"| total | {total} |")


if __name__ == "__main__":
    main()
