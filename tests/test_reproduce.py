"""``beaksense reproduce --quick``: the paper's headline numbers must not drift.

Tolerances are the paper's own statements (section V): simulation errors ≤ 2 mm and
≤ 2 % of the force (Table I / text), the K = 0 estimator's growing bias (Table I: over
30 mm from 270 mm on), experimental errors ≤ 2.7 % of L (Table II / conclusions), every
impact detected with the paper's 0.01 N·m threshold. Independent references: the statics
of a rigid push, F = 3 EI Δθ / x_c², and the K = 0 bias law from eq. 8.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from beaksense.config import SensorConfig
from beaksense.report import (
    README_BEGIN,
    README_END,
    render_report,
    render_summary,
    run_reproduction,
)

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("reproduce")
    metrics = run_reproduction(out, quick=True, progress=False)
    return out, metrics


def _row(metrics: dict, x_mm: float) -> dict:
    return next(r for r in metrics["table1"]["rows"] if r["x_mm"] == pytest.approx(x_mm))


def test_outputs_written_and_report_is_rendered_from_metrics(quick):
    out, metrics = quick
    for name in (
        "report.md",
        "metrics.json",
        "summary.md",
        "fig2_table1.png",
        "fig4_motor_positions.png",
        "fig5_torques.png",
        "fig6_convergence.png",
        "fig7_table2.png",
        "fig_frequencies.png",
    ):
        assert (out / name).stat().st_size > 1000, name
    stored = json.loads((out / "metrics.json").read_text())
    assert stored == metrics
    # every number of the report comes from metrics.json: re-rendering gives the same text
    assert (out / "report.md").read_text() == render_report(stored)
    assert render_summary(stored) in (out / "report.md").read_text()
    assert stored["meta"]["quick"] is True


def test_table1_gravity_aware_errors_within_paper_statement(quick):
    _, m = quick
    t1 = m["table1"]
    assert t1["n_valid"] == len(t1["rows"]) == 9
    for r in t1["rows"]:
        assert abs(r["x_grav_err_mm"]) <= 2.0, r["x_mm"]
        assert abs(r["f_grav_err_pct"]) <= 2.0, r["x_mm"]
        assert r["n_events"] == 1


def test_table1_true_forces_follow_rigid_push_statics(quick):
    _, m = quick
    ei = SensorConfig().flexural_rigidity_nm2
    push = math.radians(3.0)
    for r in m["table1"]["rows"]:
        reference = 3.0 * ei * push / (r["x_mm"] / 1e3) ** 2
        assert r["f_true_n"] == pytest.approx(reference, rel=0.01)


def test_table1_k0_bias_grows_as_in_the_paper(quick):
    _, m = quick
    cfg = SensorConfig()
    rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    L, x2 = cfg.length_m, cfg.gauges.x2_m
    biases = []
    for x_mm in (90, 120, 150, 180, 210, 240, 270, 290, 300):
        r = _row(m, x_mm)
        biases.append(r["x_k0_err_mm"])
        # eq. 8 with K = 0 in eqs. 10-12: x* = (F x_c - ρgL²/2) / (F - ρg(L - x2/2))
        f = r["f_true_n"]
        x_ref = (f * x_mm / 1e3 - rho_g * L**2 / 2) / (f - rho_g * (L - x2 / 2))
        assert r["x_k0_mm"] == pytest.approx(1e3 * x_ref, abs=1.0)
    assert all(abs(b) < 5 for b in biases[:3])  # near the base both estimators agree
    assert all(b > 30 for b in biases[6:])  # the paper's growing bias from 270 mm on
    assert biases[6] < biases[7] < biases[8]


def test_experiment_like_errors_within_paper_statement(quick):
    _, m = quick
    ex = m["experiments"]
    L_mm = m["meta"]["length_mm"]
    assert ex["n_detected"] == ex["grasps"]
    assert ex["n_false_alarms"] == 0
    assert ex["n_valid"] == ex["grasps"]
    assert ex["worst_abs_x_err_mm"] <= 0.027 * L_mm  # paper: max 8 mm = 2.7 % of L
    assert ex["worst_abs_f_err_pct"] <= 5.0  # paper: 0.03 N, 5 %
    assert ex["max_tip_deflection_pct_l"] < 10.0  # paper: deflection under 10 % of L


def test_frequency_range_and_cutoff(quick):
    _, m = quick
    fr = m["frequencies"]
    assert fr["omega1_min_rad_s"] == pytest.approx(116.2, abs=0.5)
    assert fr["omega1_max_rad_s"] == pytest.approx(427.3, abs=0.5)
    assert 6.5 <= fr["cutoff_factor_paper_range"] <= 8.0  # "about seven times lower"


def test_summary_covers_every_headline(quick):
    _, m = quick
    names = " ".join(r["quantity"] for r in m["summary"])
    for key in ("Table I", "K = 0", "Fig. 4", "Table II", "Convergence", "ω1", "Cut-off"):
        assert key in names
    assert all(r["verdict"] in ("matched", "beaten", "missed") for r in m["summary"])
    # a markdown table: every row has the same number of unescaped cell separators
    rows = render_summary(m).splitlines()
    counts = {len(re.findall(r"(?<!\\)\|", line)) for line in rows}
    assert counts == {6}


def test_cli_registers_reproduce():
    from beaksense.cli import cli

    result = CliRunner().invoke(cli, ["reproduce", "--help"])
    assert result.exit_code == 0
    assert "--quick" in result.output


def test_committed_results_match_readme():
    """docs/results and the README's Results table come from the same run."""
    metrics_path = REPO / "docs" / "results" / "metrics.json"
    readme = REPO / "README.md"
    if not metrics_path.exists() or not readme.exists():
        pytest.skip("no committed results or README yet")
    text = readme.read_text(encoding="utf-8")
    if README_BEGIN not in text:
        pytest.skip("README has no reproduce summary markers")
    table = text.split(README_BEGIN, 1)[1].split(README_END, 1)[0].strip()
    assert table == render_summary(json.loads(metrics_path.read_text())).strip()
