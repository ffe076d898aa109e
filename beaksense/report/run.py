"""One reproduction run: the experiments, ``metrics.json``, the report, the figures.

:func:`run_reproduction` runs every experiment of :mod:`beaksense.report.experiments`,
gives the verdicts (:mod:`beaksense.report.summary`), draws the figures and writes
``metrics.json`` (every number the report quotes), ``report.md`` and ``summary.md``
(rendered from that document only, :mod:`beaksense.report.render`).
:func:`update_readme` puts the summary table into a README between its markers.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from beaksense.config import SensorConfig
from beaksense.io.output import atomic_write_text
from beaksense.report import figures
from beaksense.report.analysis import F_ZONE_N, X_ZONE_M
from beaksense.report.comparison import (
    COMPARISON_ATTITUDES_DEG,
    COMPARISON_POINTS_M,
    run_comparison,
)
from beaksense.report.experiments import (
    FIG5_POINT_M,
    FIG6_POINTS_M,
    RunPlan,
    noise_metrics,
    run_experiments,
    run_fig4,
    run_frequencies,
    run_meta,
    run_sensitivity,
    run_table1,
    run_threshold,
)
from beaksense.report.large_push import (
    LARGE_PUSH_POINTS_M,
    LARGE_PUSH_SERVOS,
    LARGE_PUSHES_DEG,
    fig_large_push,
    run_large_push,
)
from beaksense.report.progress import ProgressBar
from beaksense.report.render import render_comparison_summary, render_report, render_summary
from beaksense.report.results import Metrics
from beaksense.report.summary import build_summary

#: The README markers between which :func:`update_readme` writes the summary table.
README_BEGIN = "<!-- reproduce:summary:begin -->"
README_END = "<!-- reproduce:summary:end -->"
#: The README markers of the estimator comparison's headline table.
COMPARE_BEGIN = "<!-- reproduce:comparison:begin -->"
COMPARE_END = "<!-- reproduce:comparison:end -->"


def run_reproduction(
    out_dir: str | Path,
    quick: bool = False,
    progress: bool = True,
    cfg: SensorConfig | None = None,
) -> dict[str, Any]:
    """Run every experiment, write ``report.md``, ``metrics.json`` and the figures.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created if needed).
    quick : bool
        Fewer seeds, motor positions and free motions, no sensitivity sweep
        (:meth:`RunPlan.make`); the model and the contact points are the full run's.
    progress : bool
        Show a progress bar on stderr.
    cfg : SensorConfig, optional
        Sensor configuration (default: the paper's prototype).

    Returns
    -------
    dict
        The metrics, as written to ``metrics.json``.
    """
    t0 = time.perf_counter()
    sensor = cfg or SensorConfig()
    cfg = sensor.with_values(estimator__method="paper")  # the paper's experiments
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan = RunPlan.make(quick)

    n_comparison = len(COMPARISON_POINTS_M) * len(COMPARISON_ATTITUDES_DEG)
    pushes = LARGE_PUSHES_DEG if not plan.quick else (3.0, 20.0)
    n_large = len(pushes) * len(LARGE_PUSH_POINTS_M) * len(LARGE_PUSH_SERVOS)
    bar = ProgressBar(plan.n_simulations() + n_comparison + n_large, progress)
    try:
        t1 = run_table1(cfg, plan, bar)
        f4, f4_series = run_fig4(cfg, plan, bar)
        fr, fr_series = run_frequencies(cfg)
        th = run_threshold(cfg, plan, bar)
        ex, kept = run_experiments(cfg, plan, bar)
        sens = run_sensitivity(cfg, plan, bar)
        comparison, comparison_run = run_comparison(sensor, plan, bar)
        large = run_large_push(sensor, pushes_deg=pushes, progress=lambda: bar.step("large push"))
    finally:
        bar.close()
    metrics = Metrics(
        meta=run_meta(cfg, plan, out_dir),
        table1=t1,
        fig4=f4,
        frequencies=fr,
        threshold=th,
        experiments=ex,
        noise=noise_metrics(cfg, kept),
        sensitivity=sens,
        comparison=comparison,
    )
    summary = build_summary(metrics)
    figures.fig2_table1(t1, out / "fig2_table1.png")
    figures.fig4_motor_positions(cfg, f4_series, out / "fig4_motor_positions.png")
    figures.fig_frequencies(fr, fr_series, out / "fig_frequencies.png")
    figures.fig5_torques(cfg, kept[FIG5_POINT_M], out / "fig5_torques.png")
    figures.fig6_convergence(
        cfg, [kept[x] for x in FIG6_POINTS_M], out / "fig6_convergence.png", X_ZONE_M, F_ZONE_N
    )
    figures.fig7_table2(ex, out / "fig7_table2.png")
    figures.fig_comparison(comparison, comparison_run, out / "fig_comparison.png")
    figures.fig_reliability(comparison, out / "fig_reliability.png")
    fig_large_push(large, out / "fig_large_push.png")
    meta = replace(metrics.meta, wall_time_s=time.perf_counter() - t0)
    document = {
        **replace(metrics, meta=meta).to_json(),
        "summary": [row.to_json() for row in summary],
        "large_push": {"cases": [c.to_json() for c in large]},
    }
    atomic_write_text(out / "metrics.json", json.dumps(document, indent=1, allow_nan=False) + "\n")
    atomic_write_text(out / "report.md", render_report(document))
    atomic_write_text(out / "summary.md", render_summary(document) + "\n")
    return document


def _between(text: str, begin: str, end: str, body: str) -> str | None:
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        return None
    return text[: i + len(begin)] + "\n" + body + "\n" + text[j:]


def update_readme(readme: str | Path, metrics: dict[str, Any]) -> bool:
    """Replace the summary table between the README markers (and the estimator comparison
    between its own, if present); False if there are no summary markers."""
    path = Path(readme)
    text = path.read_text(encoding="utf-8")
    new = _between(text, README_BEGIN, README_END, render_summary(metrics))
    if new is None:
        return False
    compared = _between(new, COMPARE_BEGIN, COMPARE_END, render_comparison_summary(metrics))
    atomic_write_text(path, compared if compared is not None else new)
    return True


__all__ = ["README_BEGIN", "README_END", "run_reproduction", "update_readme"]
