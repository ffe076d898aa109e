"""The large-deflection statics in the real-time pipeline: a rigid-servo push whose moments
come from the exact statics (the object a fixed point, the beam sliding over it)."""

from __future__ import annotations

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.estimation import pipeline as pl
from beaksense.estimation.contact import Reason
from beaksense.report.validity import push_recording, quasi_static_push, validity_map

CFG = SensorConfig()


@pytest.fixture(scope="module")
def push10():
    return push_recording(CFG, 0.15, 10.0, hold_s=2.0)


def test_push_geometry_keeps_the_object_fixed_and_slides():
    # equilibrium found for a fixed object: the contact's arc length changes with the push
    dth = np.radians([0.0, 5.0, 10.0])
    sc, f, _, _, tip = quasi_static_push(CFG, 0.15, dth)
    assert sc[0] == pytest.approx(0.15, abs=1e-9) and f[0] == pytest.approx(0.0, abs=1e-9)
    assert abs(sc[2] - 0.15) > 1e-5  # it slid
    # small push: the linear force 3 EI Δθ / x_c² (statics.force_for_base_rotation)
    small = quasi_static_push(CFG, 0.15, np.radians([0.2]))[1][0]
    assert small == pytest.approx(
        3 * CFG.flexural_rigidity_nm2 * np.radians(0.2) / 0.15**2, rel=2e-3
    )
    assert tip[2] / CFG.length_m > 0.15  # a large deflection


def test_ten_degree_rigid_push_at_150_mm_gives_a_valid_estimate(push10):
    rec, sc, f, _ = push10
    res = pl.run_streaming(CFG, rec)
    assert res.reason[-1] == Reason.VALID
    assert abs(res.contact_point_m[-1] - sc[-1]) <= 0.5e-3
    assert abs(res.force_n[-1] / f[-1] - 1) <= 0.005
    (event,) = res.events
    assert event.valid and event.reason == "ok"
    assert abs(event.contact_point_m - sc[-1]) <= 0.5e-3
    assert abs(event.force_n / f[-1] - 1) <= 0.005
    batch = pl.run_batch(CFG, rec)
    assert [e.to_json() for e in batch.events] == [e.to_json() for e in res.events]
    # the linear statics with the paper's 10 % check refuses the end of the push
    lin = pl.run_streaming(CFG.with_values(estimator__statics="linear"), rec)
    assert lin.reason[-1] == Reason.DEFLECTION_OVER_LIMIT


def test_auto_is_the_linear_estimate_inside_its_region():
    rec, *_ = push_recording(CFG, 0.15, 3.0, rest_s=0.3, hold_s=0.5)
    auto = pl.run_streaming(CFG.with_values(estimator__statics="auto"), rec)
    lin = pl.run_streaming(CFG.with_values(estimator__statics="linear"), rec)
    np.testing.assert_array_equal(auto.contact_point_m, lin.contact_point_m)
    np.testing.assert_array_equal(auto.force_n, lin.force_n)


def test_validity_map_regions():
    vm = validity_map(CFG, points=9, loads=12)
    lin, ela = vm.boundary("linear", 0.03), vm.boundary("elastica", 0.03)
    assert (ela >= 0.38).all()  # the whole map up to ~39 % of L
    assert (lin < ela).all() and lin[-1] < 0.10 < lin[0]  # the linear one shrinks to the tip
    p, f = vm.worst_errors("elastica", 0.30)
    assert p <= 0.5e-3 and f <= 0.005


def test_validity_command_writes_figure_and_table(tmp_path):
    from click.testing import CliRunner

    from beaksense.cli.main import cli

    out = tmp_path / "v"
    r = CliRunner().invoke(cli, ["validity", "--out", str(out), "--points", "6", "--loads", "6"])
    assert r.exit_code == 0, r.output
    assert (out / "validity.png").stat().st_size > 10_000
    text = (out / "validity.md").read_text()
    assert "| 150 | 20.5 | auto | True |" in text and "| linear | True |" in text
    bad = CliRunner().invoke(cli, ["validity", "--points", "1"])
    assert bad.exit_code != 0 and "--points" in bad.output and "Traceback" not in bad.output


@pytest.mark.parametrize("statics", ["auto", "elastica"])
def test_tracker_never_raises_on_wild_samples(statics):
    # the pipeline's conditioner hands the tracker finite readings (the last valid ones
    # for bad samples); any finite value, however wild, gives a reason, never an exception
    from beaksense.estimation.tracking import ContactTracker, TrackerSettings

    cfg = CFG.with_values(estimator__statics=statics)
    tr = ContactTracker(TrackerSettings.from_config(cfg, with_statics=True))
    rng = np.random.default_rng(4)
    values = [0.0, -1.0, 1e9, -1e9, 1e-300, 5.0]
    for k in range(3000):
        if k % 500 == 0:
            tr.start()
        g1, g2 = (
            float(rng.choice(values)) if rng.random() < 0.2 else float(rng.normal(0, 0.3))
            for _ in range(2)
        )
        th = float(rng.uniform(-4, 4))
        point, force, _, _, reason = tr.step(g1, g2, th, 2e-4, bool(rng.random() < 0.9))
        assert isinstance(reason, Reason)
        if reason == Reason.VALID:
            assert CFG.gauges.x2_m - 0.003 < point < CFG.length_m + 0.003 and force > 0
