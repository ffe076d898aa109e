"""Each kernel's scalar step equals its array twin, and blocks carry state exactly.

The streaming pipeline is the reference: the batch pipeline over any split of a recording
into blocks must give its per-sample outputs and events.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from beaksense.config import SensorConfig
from beaksense.estimation import pipeline as pl
from beaksense.estimation.conditioning import InputConditioner
from beaksense.estimation.contact import ContactEstimator, Reason
from beaksense.estimation.lowpass import SignalFilters
from beaksense.model.free_motion import FreeMotionPredictor, free_motion_model
from beaksense.recording import Recording
from beaksense.synthetic import minimum_jerk, synthetic_grasp, synthetic_recording
from tests.roundoff import (
    ELEMENTARY_FUNCTION_ULP,
    UNIT_ROUNDOFF,
    gamma,
    impulse_response_l1,
    recursive_filter_bound,
)
from tests.test_pipeline import assert_same

CFG = SensorConfig()
T = CFG.estimator.sample_period_s


def _concat(parts: list[pl.PipelineResult]) -> pl.PipelineResult:
    names = (
        "t",
        "phase",
        "residue_nm",
        "gamma1_filtered_nm",
        "gamma2_filtered_nm",
        "theta_u_filtered_rad",
        "contact_point_m",
        "force_n",
        "reason",
    )
    return pl.PipelineResult(**{n: np.concatenate([getattr(p, n) for p in parts]) for n in names})


def run_in_blocks(cfg: SensorConfig, rec: Recording, cuts: list[int]) -> pl.PipelineResult:
    """The batch pipeline over ``rec`` split at ``cuts``."""
    p = pl.BatchPipeline(cfg)
    bounds = [0, *sorted(set(c for c in cuts if 0 < c < len(rec))), len(rec)]
    parts = [
        p.process(rec.t[a:b], rec.gamma1[a:b], rec.gamma2[a:b], rec.theta_m[a:b], rec.theta_l[a:b])
        for a, b in itertools.pairwise(bounds)
    ]
    out = _concat(parts)
    out.events = p.finish()
    return out


def two_grasps(noise: float = 2e-4, seed: int = 3) -> Recording:
    t = np.arange(round(5.0 / T)) * T
    open_angle, push = math.radians(15), math.radians(3)
    travel = open_angle + push
    th = open_angle - travel * minimum_jerk((t - 0.3) / 0.5)
    th = th + travel * minimum_jerk((t - 2.0) / 0.5)
    th = th - travel * minimum_jerk((t - 3.2) / 0.5)
    return synthetic_recording(CFG, t, th, 0.0, 0.21, noise_nm=noise, seed=seed)


REC = two_grasps()


@pytest.mark.parametrize("cuts", [[], [1], [62, 63, 64], [300, 301], list(range(0, 1000, 97))])
def test_blocks_equal_streaming_at_fixed_cuts(cuts):
    s = pl.run_streaming(CFG, REC)
    assert len(s.events) == 2
    assert_same(s, run_in_blocks(CFG, REC, cuts))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    cuts=st.lists(st.integers(1, 999), max_size=12),
    holes=st.lists(st.integers(0, 999), max_size=20),
    column=st.sampled_from(["gamma1", "gamma2", "theta_m", "theta_l", "t"]),
    value=st.sampled_from([math.nan, math.inf, -1.0]),
)
def test_blocks_equal_streaming_on_damaged_input(cuts, holes, column, value):
    cols = {k: v.copy() for k, v in REC.columns().items() if k != "true_contact"}
    cols = {k: cols[k] for k in ("t", "gamma1", "gamma2", "theta_m", "theta_l")}
    if column == "t" and value == -1.0:
        cols["t"][holes] = cols["t"][np.maximum(np.array(holes, dtype=int) - 3, 0)]
    else:
        cols[column][holes] = value
    rec = Recording.from_arrays(**cols)
    assert_same(pl.run_streaming(CFG, rec), run_in_blocks(CFG, rec, cuts))


def test_blocks_that_start_with_no_valid_sample():
    g = synthetic_grasp(CFG, 0.25).recording
    g1 = g.gamma1.copy()
    g1[:30] = np.nan
    rec = Recording.from_arrays(g.t, g1, g.gamma2, g.theta_m, g.theta_l)
    assert_same(pl.run_streaming(CFG, rec), run_in_blocks(CFG, rec, [10, 20, 30, 31]))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.floats(-1e3, 1e3),
        ),
        min_size=1,
        max_size=40,
    ),
    st.integers(0, 39),
)
def test_time_repair_array_twin_equals_scalar_step(times, cut):
    """Any sequence of times, repaired in two blocks, equals the scalar repair."""
    n = len(times)
    ok_values = np.zeros(n)
    scalar = InputConditioner(T)
    expected = [scalar.condition(k, t, 0.0, 0.0, 0.0, 0.0)[1] for k, t in enumerate(times)]
    arrays = InputConditioner(T)
    t = np.array(times)
    cut = min(cut, n)
    got = []
    for a, b in ((0, cut), (cut, n)):
        if b > a:
            z = ok_values[a:b]
            got.extend(arrays.condition_arrays(a, t[a:b], z, z, z, z).t.tolist())
    np.testing.assert_array_equal(got, expected)
    if max(abs(x) for x in expected) < 1e9:  # beyond, t + T rounds back to t
        assert all(b > a for a, b in itertools.pairwise(expected))


def test_hold_last_valid_array_twin_equals_scalar_step():
    rng = np.random.default_rng(1)
    n = 200
    cols = rng.normal(size=(4, n))
    cols[rng.random((4, n)) < 0.2] = np.nan
    cols[0, :5] = np.nan  # nothing valid at first
    t = np.arange(n) * T
    scalar = InputConditioner(T)
    rows = [scalar.condition(k, t[k], *cols[:, k]) for k in range(n)]
    arrays = InputConditioner(T)
    blocks = [arrays.condition_arrays(a, t[a:b], *cols[:, a:b]) for a, b in ((0, 70), (70, n))]
    ok = np.concatenate([b.ok for b in blocks])
    np.testing.assert_array_equal(ok, [r is not None and r[0] for r in rows])
    first = blocks[0].first
    assert all(r is None for r in rows[:first]) and rows[first] is not None
    for name, i in (("gamma1", 2), ("gamma2", 3), ("theta_m", 4), ("theta_l", 5)):
        got = np.concatenate([getattr(b, name) for b in blocks])[first:]
        np.testing.assert_array_equal(got, [r[i] for r in rows[first:]], err_msg=name)


def test_a_reading_at_full_scale_is_saturated_in_both_paths():
    """A clipping ADC reads exactly its full scale: that reading is invalid (held over),
    as is anything beyond; just below it is a reading."""
    r = 0.2
    g1 = np.array([0.1, 0.2 - 1e-9, 0.2, -0.2, 0.25, 0.1])
    expected = [True, True, False, False, False, True]
    scalar = InputConditioner(T, r)
    rows = [scalar.condition(k, k * T, g, 0.0, 0.0, 0.0) for k, g in enumerate(g1)]
    assert [row[0] for row in rows] == expected
    z = np.zeros(g1.size)
    block = InputConditioner(T, r).condition_arrays(0, np.arange(g1.size) * T, g1, z, z, z)
    assert block.ok.tolist() == expected


def test_signal_filters_array_twin_equals_scalar_step():
    rng = np.random.default_rng(2)
    u = rng.normal(size=(4, 300))
    for attitude in (20.0, 0.0):
        a, b = SignalFilters(15.0, attitude, T), SignalFilters(15.0, attitude, T)
        a.start(*u[:, 0])
        b.start(*u[:, 0])
        steps = np.array([a.step(*u[:, k]) for k in range(300)]).T
        arrays = np.hstack(
            [np.array(b.filter_arrays(*u[:, s])) for s in (slice(0, 123), slice(123, 300))]
        )
        np.testing.assert_allclose(arrays, steps, rtol=1e-13, atol=1e-15)


def test_free_motion_predictor_array_twin_equals_scalar_step():
    t = np.arange(400) * T
    theta = 0.3 * np.sin(2 * t) + 0.1 * minimum_jerk((t - 0.5) / 0.4)
    a = FreeMotionPredictor(free_motion_model(CFG), T)
    b = FreeMotionPredictor(free_motion_model(CFG), T)
    a.reset(theta[0])
    b.reset(theta[0])
    steps = np.array([a.step(x) for x in theta])
    arrays = np.concatenate([b.predict_arrays(theta[:150]), b.predict_arrays(theta[150:])])
    # the tolerance is the round-off of the two evaluation orders (one DF2T recursion of
    # both inputs against two lfilter passes summed): the theta and gravity filters' bounds,
    # np.cos against math.cos (a few ulp of g), and the final sums with the static moment
    g = a.gravity_m_s2
    out = float(np.max(np.abs(steps - a.static_nm)))
    u_theta = float(np.max(np.abs(theta - theta[0])))
    u_gravity = float(np.max(np.abs(g * np.cos(theta) - g * math.cos(theta[0]))))
    cos_error = 2 * (ELEMENTARY_FUNCTION_ULP + 1) * UNIT_ROUNDOFF * g
    bound = (
        recursive_filter_bound(a.b_theta, a.a_den, u_theta, out)
        + recursive_filter_bound(a.b_gravity, a.a_den, u_gravity, out)
        + np.abs(a.b_gravity).sum() * impulse_response_l1(a.a_den) * cos_error
        + gamma(3) * float(np.max(np.abs(steps)))
    )
    np.testing.assert_allclose(arrays, steps, rtol=0, atol=bound)
    # a wrong coefficient is far outside that bound (the test can fail)
    assert bound < 1e-8 * float(np.max(np.abs(steps)))
    # at rest the prediction is the static moment −ρ g cos θ L²/2
    a.reset(0.4)
    rest = [a.step(0.4) for _ in range(50)]
    expected = -CFG.linear_density_kg_m * 9.80665 * math.cos(0.4) * CFG.length_m**2 / 2
    np.testing.assert_allclose(rest, expected, rtol=1e-12)


@settings(max_examples=300, deadline=None)
@given(
    g1=st.floats(-0.2, 0.2),
    g2=st.floats(-0.2, 0.2),
    th=st.floats(-1.5, 1.5),
    prev=st.floats(-1.0, 1.0) | st.just(math.nan),
    ok=st.booleans(),
)
def test_contact_estimator_array_twin_equals_scalar_step(g1, g2, th, prev, ok):
    est = ContactEstimator.from_config(CFG)
    point, force, reason = est.evaluate(g1, g2, th, prev, ok)
    pa, fa, ra = est.evaluate_arrays([g1], [g2], [th], [prev], [ok])
    assert Reason(int(ra[0])) == reason
    np.testing.assert_allclose([pa[0], fa[0]], [point, force], rtol=1e-12, equal_nan=True)
    torque, forces, _ = est.loads_arrays([g1], [g2], [th])
    np.testing.assert_allclose(forces, [force], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("r", [0, 1, 2, 3, 4, 5, 137])
def test_block_state_equals_the_filters_own_state(r):
    """The DF2T state rebuilt from the last four samples equals lfilter's final state."""
    from scipy import signal

    rng = np.random.default_rng(r)
    theta = 0.2 + 0.05 * rng.normal(size=200)
    p = FreeMotionPredictor(free_motion_model(CFG), T)
    block = p.block(theta)
    ug = CFG.environment.gravity_m_s2 * np.cos(theta)
    bt, bg, a = (np.array(c) for c in (p.b_theta, p.b_gravity, p.a_den))
    zt = signal.lfilter(bt, a, theta[:r], zi=np.zeros(4))[1] if r else np.zeros(4)
    zg = signal.lfilter(bg, a, ug[:r], zi=np.zeros(4))[1] if r else np.zeros(4)
    np.testing.assert_allclose(block.state_before(r), zt + zg, rtol=1e-10, atol=1e-14)


def test_segment_prediction_equals_filtering_the_segment():
    """Γ1^p of a segment from the block pass equals running the model from its start."""
    t = np.arange(3000) * T
    theta = 0.3 * np.sin(1.3 * t) + 0.2 * minimum_jerk((t - 4.0) / 0.5)
    p = FreeMotionPredictor(free_motion_model(CFG), T)
    block = p.block(theta)
    for r in (0, 3, 700, 2400):
        p.reset(float(theta[r]))
        seg = block.segment(r)
        expected = FreeMotionPredictor(free_motion_model(CFG), T)
        expected.reset(float(theta[r]))
        want = expected.predict_arrays(theta[r:])
        np.testing.assert_allclose(block.predict(seg, r, 3000), want, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(
            block.predict(seg, r + 50, r + 90), want[50:90], rtol=1e-9, atol=1e-12
        )


def test_segments_longer_than_the_precomputed_responses(monkeypatch):
    """Past MAX_BASIS_SAMPLES a segment is predicted by filtering: same outputs."""
    from beaksense.model import free_motion

    monkeypatch.setattr(free_motion, "MAX_BASIS_SAMPLES", 40)
    assert_same(pl.run_streaming(CFG, REC), run_in_blocks(CFG, REC, [333]))
