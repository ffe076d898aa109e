"""Paper reproduction: Tables I, II and Figs. 2, 4–7 of section V, side by side.

The paper: Feliu-Talegón, Acosta, Feliu-Batlle, Ollero, *A lightweight beak-like sensing
system for grasping tasks of flapping aerial robots*.

``beaksense reproduce --out DIR [--quick]`` runs :func:`run_reproduction`, which writes
``DIR/report.md``, ``DIR/metrics.json`` (every number the report quotes), ``DIR/summary.md``
and the figures (PNG). The modules:

* :mod:`~beaksense.report.paper` — the paper's published numbers;
* :mod:`~beaksense.report.experiments` — the run plan and the experiments;
* :mod:`~beaksense.report.results` — their typed results (``metrics.json``);
* :mod:`~beaksense.report.analysis` — delays, filtered and K = 0 estimates, convergence;
* :mod:`~beaksense.report.summary` — the verdicts;
* :mod:`~beaksense.report.render` — the markdown report, one function per section;
* :mod:`~beaksense.report.figures` — the figures;
* :mod:`~beaksense.report.run` — one run, its files, the README update;
* :mod:`~beaksense.report.progress`, :mod:`~beaksense.report.records`,
  :mod:`~beaksense.report.text` — progress bar, JSON records, wording helpers.
"""

from __future__ import annotations

from beaksense.report.render import render_report, render_summary
from beaksense.report.run import README_BEGIN, README_END, run_reproduction, update_readme

__all__ = [
    "README_BEGIN",
    "README_END",
    "render_report",
    "render_summary",
    "run_reproduction",
    "update_readme",
]
