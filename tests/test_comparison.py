"""The estimator comparison of the reproduction, on 220 FE grasps (the report's first ten
seeds): the targets of the beaksense estimator against the paper's on the same samples.

Deterministic (fixed seeds); the margins are stated at each assertion.
"""

from __future__ import annotations

import pytest

from beaksense.config import SensorConfig
from beaksense.report.comparison import COVERAGE_K, run_comparison
from beaksense.report.experiments import RunPlan
from beaksense.report.progress import ProgressBar


@pytest.fixture(scope="module")
def comparison():
    plan = RunPlan(quick=True, seeds=10)
    result, _ = run_comparison(SensorConfig(), plan, ProgressBar(1, False))
    return result


def test_enough_grasps(comparison):
    assert comparison.n_grasps >= 200


def test_two_sigma_bands_are_calibrated(comparison):
    """90–98 % of settled errors within 2σ, for contact point and force (the noise's 1σ:
    the comparison runs without the model floor, its FE beam being the model)."""
    b = comparison.beaksense
    i = list(comparison.reliability_k).index(COVERAGE_K)
    assert 0.90 <= b.coverage_point[i] <= 0.98
    assert 0.90 <= b.coverage_force[i] <= 0.98


def test_detection_within_three_samples_with_typical_noise(comparison):
    b, p = comparison.beaksense, comparison.paper
    assert b.detection_delay_samples.min >= 0 and b.detection_delay_samples.max <= 3
    assert p.detection_delay_samples.max > b.detection_delay_samples.max  # fixed γ is later


def test_faster_than_the_paper_and_no_worse_settled(comparison):
    b, p = comparison.beaksense, comparison.paper
    assert b.time_to_point_s.median <= 0.085 < 0.3 <= p.time_to_point_s.median
    # the targets: every grasp within ±10 mm by 0.10 s and within the force band by
    # 0.15 s after first contact, and staying there (no margin on the first: the worst
    # grasps, near the tip, are limited by the gauge noise)
    assert b.time_to_point_s.max <= 0.100
    assert b.time_to_force_s.max <= 0.150
    assert b.worst_point_error_mm <= p.worst_point_error_mm
    # settled force: the same as the paper's within 5 % (both average the held force)
    assert b.settled_force_error_n.max <= 1.05 * p.settled_force_error_n.max
    assert b.missed == 0 and b.extra_events == 0


def test_offsets_of_2_mN_m(comparison):
    """Auto-zero: the worst error with offsets within 1.2× the one without; the paper's
    estimator (no auto-zero) is off by tens of mm."""
    b, p = comparison.beaksense, comparison.paper
    assert b.worst_point_error_offsets_mm <= 1.2 * b.worst_point_error_mm
    assert p.worst_point_error_offsets_mm > 10 * b.worst_point_error_offsets_mm
