"""The verdict table: records looked up by contact point, and the K = 0 bias rule."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from beaksense.report import paper
from beaksense.report.summary import (
    K0_BIAS_GROWTH_MM,
    K0_BIAS_POINTS_MM,
    K0BiasPoint,
    SummaryRow,
    build_summary,
    k0_bias_points,
    k0_bias_verdict,
    verdict_error,
)

REPO = Path(__file__).resolve().parents[1]
METRICS_JSON = REPO / "docs" / "results" / "metrics.json"


def _k0_row(rows: list[SummaryRow]) -> SummaryRow:
    return next(r for r in rows if "K = 0 bias" in r.quantity)


def test_paper_tables_are_looked_up_by_contact_point():
    assert paper.table1_at(270.0).x_k0_mm == 333.0
    assert paper.table1_at(1e3 * 0.29).k0_bias_mm == pytest.approx(83.2)
    assert paper.table1_at(300.0) is None  # in the paper's text, not its table
    assert paper.table2_at(295.0).f_est_n == 0.19
    assert list(paper.TABLE1) == list(paper.TABLE1_X_MM)


def test_committed_summary_is_what_the_committed_metrics_give(document, metrics):
    assert [r.to_json() for r in build_summary(metrics)] == document["summary"]


def test_summary_does_not_depend_on_the_order_of_table1_rows(metrics):
    reordered = dataclasses.replace(
        metrics, table1=dataclasses.replace(metrics.table1, rows=metrics.table1.rows[::-1])
    )
    assert build_summary(reordered) == build_summary(metrics)


def test_k0_points_are_ours_and_the_papers_at_the_same_contact_point(metrics):
    points = k0_bias_points(metrics)
    assert [p.x_mm for p in points] == list(K0_BIAS_POINTS_MM)
    for p in points:
        assert p.ours_mm == metrics.table1.row_at(p.x_mm).x_k0_err_mm
        assert p.paper_mm == paper.table1_at(p.x_mm).k0_bias_mm


def test_a_missing_k0_point_is_an_error_not_another_point(metrics):
    rows = [r for r in metrics.table1.rows if r.x_mm != K0_BIAS_POINTS_MM[-1]]
    short = dataclasses.replace(metrics, table1=dataclasses.replace(metrics.table1, rows=rows))
    with pytest.raises(KeyError, match=f"{K0_BIAS_POINTS_MM[-1]:g} mm"):
        k0_bias_points(short)


def test_k0_verdict_matched_needs_growth_and_the_zone():
    zone = 10.0
    grow = K0_BIAS_GROWTH_MM + 30
    close = [K0BiasPoint(270.0, grow, grow + 5), K0BiasPoint(290.0, grow + 20, grow + 15)]
    assert k0_bias_verdict(close, zone)[0] == "matched"
    far = [close[0], K0BiasPoint(290.0, grow + 20, grow + 8)]
    verdict, why = k0_bias_verdict(far, zone)
    assert verdict == "missed"
    assert "at 290 mm" in why and "12 mm lower than ours" in why and "±10 mm" in why
    flat = [K0BiasPoint(270.0, K0_BIAS_GROWTH_MM - 1, grow), close[1]]
    verdict, why = k0_bias_verdict(flat, zone)
    assert verdict == "missed" and "does not pass" in why
    assert k0_bias_verdict([K0BiasPoint(270.0, None, grow)], zone)[0] == "missed"


def test_k0_row_uses_the_runs_contact_point_zone(metrics):
    wide = dataclasses.replace(metrics, meta=dataclasses.replace(metrics.meta, x_zone_mm=50.0))
    narrow = dataclasses.replace(metrics, meta=dataclasses.replace(metrics.meta, x_zone_mm=1.0))
    assert _k0_row(build_summary(wide)).verdict == "matched"
    assert _k0_row(build_summary(narrow)).verdict == "missed"


def test_error_verdicts():
    assert verdict_error(None, 1.0) == "missed"
    assert verdict_error(0.5, 1.0) == "beaten"
    assert verdict_error(1.1, 1.0) == "matched"
    assert verdict_error(1.2, 1.0) == "missed"
