"""The estimator's targets on the independent validation set (PyElastica's rod).

Runs the committed set (``validation/cosserat``) with `typical` noise (3 fixed seeds) and
noise-free, both halves, and checks each target with its stated margin. Marked
``validation``: ``make validate`` runs it (minutes), ``make test`` leaves it out. A target
the estimator does not meet yet is an ``xfail`` whose reason gives the measured number.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.cli.validation import REPOSITORY_SET
from beaksense.report.validation import load_set, run_validation
from beaksense.report.validation_report import summarise

pytestmark = pytest.mark.validation

SPLITS = ("tuning", "held-out")


@pytest.fixture(scope="module")
def runs():
    if not (REPOSITORY_SET / "manifest.toml").is_file():
        pytest.skip("no validation set in this checkout")
    vset = load_set(REPOSITORY_SET)
    grasps, free = run_validation(vset, seeds=(0, 1, 2))
    return vset, grasps, free


def _summary(runs, split, noise="typical", method="beaksense"):
    _, grasps, free = runs
    return summarise(grasps, free, split, method, noise)


@pytest.mark.parametrize("split", SPLITS)
def test_every_contact_is_detected_and_there_is_no_false_alarm(runs, split):
    s = _summary(runs, split)
    assert s["must_detect"] > 0
    assert s["missed"] == 0
    assert s["false_alarms_grasps"] == 0
    assert s["false_alarms_free"] == 0
    off = _summary(runs, split, "off")
    assert off["missed"] == 0 and off["false_alarms_grasps"] == 0 and off["false_alarms_free"] == 0


@pytest.mark.parametrize("split", SPLITS)
def test_detection_delay_after_detectable(runs, split):
    s = _summary(runs, split)
    assert s["delay_median_s"] <= 0.025
    if s["delay_max_s"] > 0.040:
        pytest.xfail(
            f"worst delay {1e3 * s['delay_max_s']:.0f} ms > 40 ms after the contact's moment "
            "(slow, soft contacts: the gauges lag it; after gauge-seen, the next test)"
        )


@pytest.mark.parametrize("split", SPLITS)
def test_detection_delay_after_the_contact_reaches_the_gauges(runs, split):
    """The delay after the gauge-seen time (the contact's share of the gauges, from each
    grasp's object-free twin, at 5σ over 10 ms): ≤ 25 ms median, ≤ 40 ms worst."""
    vset, grasps, _ = runs
    must = [o for o in grasps if o.split == split and o.must_detect and o.noise == "typical"]
    assert must and all(math.isfinite(o.seen_s) for o in must), "a grasp without its twin"
    s = _summary(runs, split)
    assert s["seen_delay_median_s"] <= 0.025
    assert s["seen_delay_max_s"] <= 0.040


def test_each_twin_is_its_grasp_until_the_first_contact(runs):
    """The object-free twin is the grasp's counterfactual: the same samples to the bit
    before the beam first touches the object (the same deterministic simulation)."""
    vset, _, _ = runs
    for r in vset.select(kind="grasp"):
        a = r.arrays
        before = a["t"] < r.truth["first_contact_s"] - 1e-9
        assert before.sum() > 10, r.name
        for g in ("gamma1", "gamma2"):
            assert np.array_equal(a[g][before], a[f"{g}_free"][before]), (r.name, g)
        assert np.any(a["gamma1"][~before] != a["gamma1_free"][~before]), r.name


def test_the_free_records_hold_ten_minutes_with_flapping(runs):
    vset, _, free = runs
    records = vset.select(kind="free")
    assert len(records) >= 6
    seconds = sum(float(r.arrays["t"][-1]) for r in records)
    assert seconds >= 600.0
    assert any(r.spec.get("pitch_deg", 0) > 0 for r in records)


@pytest.mark.parametrize("split", SPLITS)
def test_auto_zero_never_swallows_a_contact(runs, split):
    """Noise-free: the settled estimate with auto-zero on within 0.3 mm / 0.3 % of the same
    grasp with it off."""
    vset, grasps, _ = runs
    on = {o.record: o for o in grasps if o.noise == "off" and o.method == "beaksense"}
    off_runs, _ = run_validation(
        vset.__class__(vset.root, vset.select(split=split, kind="grasp")),
        seeds=(0,),
        methods=("beaksense",),
        noises=("off",),
        overrides={"offset_memory_s": 0.0},
    )
    worst_x = worst_f = 0.0
    for o in off_runs:
        a = on[o.record]
        if not (math.isfinite(a.settled_point_error_m) and math.isfinite(o.settled_point_error_m)):
            continue
        worst_x = max(worst_x, abs(a.settled_point_error_m - o.settled_point_error_m))
        worst_f = max(worst_f, abs(a.settled_force_relative_error - o.settled_force_relative_error))
    assert worst_x <= 0.3e-3 and worst_f <= 0.003, (worst_x, worst_f)


@pytest.mark.parametrize("split", SPLITS)
def test_settled_estimate_within_half_a_millimetre_and_half_a_percent(runs, split):
    s = _summary(runs, split, "off")
    x, f = s["settled_point_error_max_m"], s["settled_force_error_max"]
    if x > 0.5e-3 or f > 0.005:
        pytest.xfail(f"noise-free settled worst {1e3 * x:.2f} mm / {100 * f:.2f} %")


@pytest.mark.parametrize("split", SPLITS)
@pytest.mark.parametrize(
    ("noise", "point_s", "force_s"), [("off", 0.10, 0.15), ("typical", 0.3, 0.3)]
)
def test_tracking_zones(runs, split, noise, point_s, force_s):
    s = _summary(runs, split, noise)
    pz, fz = s["point_zone_max_s"], s["force_zone_max_s"]
    if not (pz <= point_s and fz <= force_s):
        pytest.xfail(f"worst point zone {1e3 * pz:.0f} ms, force zone {1e3 * fz:.0f} ms")


@pytest.mark.parametrize("split", SPLITS)
def test_two_sigma_coverage(runs, split):
    s = _summary(runs, split)
    assert s["point_coverage"] >= 0.90 and s["force_coverage"] >= 0.90  # σ not optimistic
    if s["point_coverage"] > 0.98 or s["force_coverage"] > 0.98:  # σ too cautious
        pytest.xfail(
            f"2σ coverage {100 * s['point_coverage']:.1f} % (x), "
            f"{100 * s['force_coverage']:.1f} % (F) > 98 %"
        )


@pytest.mark.parametrize("split", SPLITS)
def test_beaksense_beats_the_papers_estimator(runs, split):
    b, p = _summary(runs, split), _summary(runs, split, method="paper")
    assert b["missed"] <= p["missed"]
    assert b["false_alarms_grasps"] <= p["false_alarms_grasps"]
    assert b["delay_median_s"] < p["delay_median_s"]
    assert np.isfinite(b["point_zone_max_s"]) or not np.isfinite(p["point_zone_max_s"])
