"""Paper reproduction: Tables I, II and Figs. 2, 4–7 of section V, side by side.

``beaksense reproduce --out DIR [--quick]`` runs :func:`run_reproduction`, which writes
``DIR/report.md``, ``DIR/metrics.json`` (every number the report quotes), ``DIR/summary.md``
and the figures (PNG).
"""

from __future__ import annotations

from beaksense.report.reproduce import (
    render_report,
    render_summary,
    run_reproduction,
    update_readme,
)

__all__ = ["render_report", "render_summary", "run_reproduction", "update_readme"]
