"""The large-deflection estimator: speed of the per-sample and the batch path (one run) and
its accuracy beside the linear estimator's over tip deflection.

* per-sample: :meth:`LargeDeflectionTable.correct` (plain floats), and the whole tracker
  step (:class:`ContactTracker`) with ``statics`` = linear, auto and elastica, in µs per
  sample (median of repeats);
* batch: :meth:`LargeDeflectionTable.correct_arrays` on 10⁶ estimates, estimates/s;
* accuracy: the estimators' worst errors against the exact statics over the grasp zone and
  13 attitudes, noise-free, by tip deflection;
* the table's build time (once per beam; then cached on disk).

Nothing is asserted (shared machines). Run with
``python benchmarks/bench_elastica.py [--out benchmarks/elastica.md]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from beaksense.config import SensorConfig
from beaksense.estimation import large_deflection as ld
from beaksense.estimation.contact import ContactEstimator
from beaksense.estimation.large_deflection_build import build_table
from beaksense.estimation.tracking import ContactTracker, TrackerSettings
from beaksense.report.validity import validity_map

REPEATS = 7
SCALAR_SAMPLES = 20_000
BATCH_SAMPLES = 1_000_000
ATTITUDES_DEG = tuple(range(-90, 91, 15))
DEFLECTIONS = (0.02, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30)


def _inputs(cfg: SensorConfig, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Linear estimates (u, F_lin, θu) of random contacts over the zone, up to 30 % of L."""
    rng = np.random.default_rng(seed)
    x2, L = cfg.grasp_zone_m
    u = rng.uniform(x2 + 0.002, L, n)
    v = rng.uniform(0.0, 0.3, n)
    f = v * L * 6 * cfg.flexural_rigidity_nm2 / (u * u * (3 * L - u))
    return u, f, rng.uniform(-1.5, 1.5, n)


def scalar_us(cfg: SensorConfig, table: ld.LargeDeflectionTable) -> dict[str, float]:
    u, f, th = (a.tolist() for a in _inputs(cfg, SCALAR_SAMPLES, 1))
    rows = list(zip(u, f, th, strict=True))
    out: dict[str, float] = {}
    correct = table.correct
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for a, b, c in rows:
            correct(a, b, c)
        times.append(time.perf_counter() - t0)
    out["table lookup (correct)"] = statistics.median(times) / len(rows) * 1e6
    # the tracker step on (Γ1, Γ2): moments of the linear estimate, gravity put back
    rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    L, x2 = cfg.grasp_zone_m[1], cfg.gauges.x2_m
    g = [
        (
            b * a - rho_g * math.cos(c) * L * L / 2,
            b * (a - x2) - rho_g * math.cos(c) * (L - x2) ** 2 / 2,
            c,
        )
        for a, b, c in rows
    ]
    for statics in ("linear", "auto", "elastica"):
        c2 = cfg.with_values(estimator__statics=statics)
        tr = ContactTracker(TrackerSettings.from_config(c2, with_statics=True))
        step = tr.step
        times = []
        for _ in range(REPEATS):
            tr.start()
            t0 = time.perf_counter()
            for g1, g2, c in g:
                step(g1, g2, c, 2e-4)
            times.append(time.perf_counter() - t0)
        out[f"tracker step, statics = {statics}"] = statistics.median(times) / len(g) * 1e6
    return out


def batch_rate(cfg: SensorConfig, table: ld.LargeDeflectionTable) -> dict[str, float]:
    u, f, th = _inputs(cfg, BATCH_SAMPLES, 2)
    lin = ContactEstimator.from_config(cfg)
    times, lin_times = [], []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        table.correct_arrays(u, f, th)
        times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        lin.evaluate_arrays(f * u, f * (u - cfg.gauges.x2_m), th)
        lin_times.append(time.perf_counter() - t0)
    return {
        "elastica (correct_arrays)": BATCH_SAMPLES / statistics.median(times),
        "linear (evaluate_arrays, eqs. 10–12 and checks)": BATCH_SAMPLES
        / statistics.median(lin_times),
    }


def accuracy(cfg: SensorConfig) -> list[tuple[float, float, float, float, float]]:
    maps = [validity_map(cfg, math.radians(a), points=45, loads=45) for a in ATTITUDES_DEG]
    rows = []
    for d in DEFLECTIONS:
        lp = max(m.worst_errors("linear", d)[0] for m in maps)
        lf = max(m.worst_errors("linear", d)[1] for m in maps)
        ep = max(m.worst_errors("elastica", d)[0] for m in maps)
        ef = max(m.worst_errors("elastica", d)[1] for m in maps)
        rows.append((d, lp, lf, ep, ef))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("elastica.md"))
    args = parser.parse_args()
    cfg = SensorConfig()
    t0 = time.perf_counter()
    table = build_table(cfg)
    build_s = time.perf_counter() - t0
    scal = scalar_us(cfg, table)
    rates = batch_rate(cfg, table)
    acc = accuracy(cfg)
    lines = [
        "# Large-deflection estimator: speed and accuracy",
        "",
        "`python benchmarks/bench_elastica.py` (shared 2-core machine; medians of "
        f"{REPEATS} repeats, all measured in one run).",
        "",
        "## Speed",
        "",
        "| per-sample path (plain floats) | µs/sample |",
        "|---|---|",
        *(f"| {k} | {v:.2f} |" for k, v in scal.items()),
        "",
        f"| batch path (NumPy, {BATCH_SAMPLES:,} estimates) | estimates/s |",
        "|---|---|",
        *(f"| {k} | {v:.3g} |" for k, v in rates.items()),
        "",
        f"Building the table (once per beam, then cached on disk): {build_s:.1f} s.",
        "",
        "## Accuracy against the exact statics (noise-free)",
        "",
        "Worst errors over the grasp zone (45 contact points) and 13 attitudes "
        f"({ATTITUDES_DEG[0]}° to {ATTITUDES_DEG[-1]}°), for every load up to each exact tip "
        "deflection:",
        "",
        "| tip deflection ≤ (% of L) | linear point (mm) | linear force (%) "
        "| elastica point (mm) | elastica force (%) |",
        "|---|---|---|---|---|",
        *(
            f"| {d * 100:.0f} | {lp * 1e3:.3f} | {lf * 100:.3f} | {ep * 1e3:.4f} | {ef * 100:.4f} |"
            for d, lp, lf, ep, ef in acc
        ),
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
