"""The pipeline: streaming == batch, one event per contact, bad samples flagged."""

from __future__ import annotations

import dis
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from beaksense.estimation import pipeline as pl
from beaksense.estimation.contact import Reason
from beaksense.recording import Recording
from beaksense.synthetic import minimum_jerk, synthetic_grasp, synthetic_recording

NON_FINITE_INPUT, VALID = Reason.NON_FINITE_INPUT, Reason.VALID

FIELDS = (
    "residue_nm",
    "gamma1_filtered_nm",
    "gamma2_filtered_nm",
    "theta_u_filtered_rad",
    "contact_point_m",
    "force_n",
)


def assert_same(a: pl.PipelineResult, b: pl.PipelineResult) -> None:
    np.testing.assert_array_equal(a.phase, b.phase)
    np.testing.assert_array_equal(a.reason, b.reason)
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        scale = np.nanmax(np.abs(x), initial=0.0) or 1.0
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-9 * scale, err_msg=name)
    assert len(a.events) == len(b.events)
    for ea, eb in zip(a.events, b.events, strict=True):
        da, db = ea.to_json(), eb.to_json()
        for key in da:
            if isinstance(da[key], float):
                assert da[key] == pytest.approx(db[key], rel=1e-9), key
            else:
                assert da[key] == db[key], key


PUSH_3DEG = math.radians(3)


def two_grasps(cfg, xc=0.2, push=PUSH_3DEG, noise=0.0, seed=0) -> Recording:
    """Close, push, hold, open, rest, close again, hold."""
    dt = cfg.estimator.sample_period_s
    t = np.arange(round(5.0 / dt)) * dt
    open_angle = math.radians(15)
    travel = open_angle + push
    th = open_angle - travel * minimum_jerk((t - 0.3) / 0.5)
    th = th + travel * minimum_jerk((t - 2.0) / 0.5)  # opens again
    th = th - travel * minimum_jerk((t - 3.2) / 0.5)  # second grasp
    return synthetic_recording(cfg, t, th, 0.0, xc, noise_nm=noise, seed=seed)


@pytest.mark.parametrize("xc", [0.1, 0.18, 0.24, 0.3])
@pytest.mark.parametrize("theta_l_deg", [0.0, 40.0])
def test_streaming_equals_batch_on_grasps(cfg, xc, theta_l_deg):
    g = synthetic_grasp(cfg, xc, theta_l_rad=math.radians(theta_l_deg), noise_nm=2e-4, seed=5)
    assert_same(pl.run_streaming(cfg, g.recording), pl.run_batch(cfg, g.recording))


def test_grasp_gives_one_event_with_exact_settled_estimate(cfg):
    g = synthetic_grasp(cfg, 0.24)
    res = pl.run_streaming(cfg, g.recording)
    assert len(res.events) == 1
    e = res.events[0]
    assert e.valid and e.release_time_s is None
    assert e.contact_point_m == pytest.approx(0.24, rel=1e-6)
    assert e.force_n == pytest.approx(g.final_force_n, rel=1e-6)
    dt = cfg.estimator.sample_period_s
    assert 0 <= e.impact_time_s - g.contact_time_s <= 2 * dt
    assert e.estimate_time_s == pytest.approx(g.recording.t[-1])


def test_release_and_second_contact_give_two_events(cfg):
    rec = two_grasps(cfg, noise=1e-4, seed=2)
    s, b = pl.run_streaming(cfg, rec), pl.run_batch(cfg, rec)
    assert_same(s, b)
    assert len(s.events) == 2
    first, second = s.events
    assert first.release_time_s is not None and second.release_time_s is None
    assert first.release_time_s < second.impact_time_s
    for e in s.events:
        assert e.valid and e.contact_point_m == pytest.approx(0.2, abs=2e-3)


def test_bounces_after_impact_belong_to_one_event(cfg):
    # the beam leaves and re-touches the object 8 times in the first 60 ms
    dt = cfg.estimator.sample_period_s
    t = np.arange(round(2.5 / dt)) * dt
    push = math.radians(3)
    th = math.radians(10) - (math.radians(10) + push) * minimum_jerk((t - 0.2) / 0.6)
    contact = np.flatnonzero(th < 0)[0]
    lifted = th.copy()
    off = contact + 1 + 2 * np.arange(6)  # every other sample for 60 ms: off the object
    lifted[off] = 0.002
    rec = synthetic_recording(cfg, t, lifted, 0.0, 0.22)
    touches = np.diff(rec.extras["true_contact"]).clip(min=0).sum()
    assert touches >= 4
    s = pl.run_streaming(cfg, rec)
    assert_same(s, pl.run_batch(cfg, rec))
    assert len(s.events) == 1
    assert s.events[0].contact_point_m == pytest.approx(0.22, rel=1e-4)


def test_nan_and_inf_samples_are_flagged_and_estimates_resume(cfg):
    g = synthetic_grasp(cfg, 0.2)
    rec = g.recording
    g1 = rec.gamma1.copy()
    g2 = rec.gamma2.copy()
    th = rec.theta_m.copy()
    bad = [3, 200, 201, 202, 350, 351, 420]
    g1[[3, 200, 350]] = np.nan
    g2[[201, 351]] = np.inf
    th[[202, 420]] = -np.inf
    broken = Recording.from_arrays(rec.t, g1, g2, th, rec.theta_l)
    p = pl.StreamingPipeline(cfg)
    for row in zip(broken.t, g1, g2, th, broken.theta_l, strict=True):
        p.update(*map(float, row))  # never raises
    s = pl.run_streaming(cfg, broken)
    assert_same(s, pl.run_batch(cfg, broken))
    assert np.all(s.reason[bad] == NON_FINITE_INPUT)
    assert np.all(np.isfinite(s.gamma1_filtered_nm))
    assert s.reason[-1] == VALID and s.reason[421] == VALID
    assert len(s.events) == 1 and s.events[0].valid
    assert s.events[0].contact_point_m == pytest.approx(0.2, rel=1e-3)


def test_leading_and_all_invalid_samples(cfg):
    g = synthetic_grasp(cfg, 0.25).recording
    g1 = g.gamma1.copy()
    g1[:10] = np.nan
    rec = Recording.from_arrays(g.t, g1, g.gamma2, g.theta_m, g.theta_l)
    s = pl.run_streaming(cfg, rec)
    assert_same(s, pl.run_batch(cfg, rec))
    assert np.all(s.phase[:10] == pl.Phase.NO_DATA) and s.phase[10] == pl.Phase.FREE
    dead = Recording.from_arrays(g.t[:50], np.full(50, np.nan), g.gamma2[:50], g.theta_m[:50])
    s = pl.run_streaming(cfg, dead)
    assert_same(s, pl.run_batch(cfg, dead))
    assert s.events == [] and np.all(s.reason == NON_FINITE_INPUT)


def test_bad_times_do_not_break_the_pipeline(cfg):
    g = synthetic_grasp(cfg, 0.25).recording
    t = g.t.copy()
    t[100] = np.nan
    t[101] = t[99]  # repeated
    t[300] = t[250]  # goes back
    rec = Recording.from_arrays(t, g.gamma1, g.gamma2, g.theta_m, g.theta_l)
    s = pl.run_streaming(cfg, rec)
    assert_same(s, pl.run_batch(cfg, rec))
    assert len(s.events) == 1


def test_k0_baseline_runs_in_both_paths(cfg):
    g = synthetic_grasp(cfg, 0.27)
    s = pl.run_streaming(cfg, g.recording, gravity_compensation=False)
    assert_same(s, pl.run_batch(cfg, g.recording, gravity_compensation=False))
    # the paper's bias: without gravity the contact point comes out far too long
    assert (
        s.events[0].contact_point_m is None
        or s.events[0].contact_point_m > 0.3
        or not s.events[0].valid
    )


def test_per_sample_path_uses_no_numpy():
    from beaksense.estimation.conditioning import FlatTopDetector, InputConditioner, _is_flat
    from beaksense.estimation.contact import ContactEstimator
    from beaksense.estimation.lowpass import SignalFilters
    from beaksense.model.free_motion import FreeMotionPredictor

    names = set()
    for fn in (
        pl.StreamingPipeline.update,
        pl.StreamingPipeline._close_event,
        pl.ContactEvent.settle,
        InputConditioner.condition,
        FlatTopDetector.step,
        _is_flat,
        SignalFilters.start,
        SignalFilters.step,
        FreeMotionPredictor.reset,
        FreeMotionPredictor.step,
        ContactEstimator.evaluate,
    ):
        names |= {
            ins.argval
            for ins in dis.get_instructions(fn)
            if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME")
        }
    assert not names & {"np", "numpy", "scipy", "signal"}


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(
        st.tuples(
            st.floats(allow_nan=True, allow_infinity=True),
            st.floats(allow_nan=True, allow_infinity=True, width=32),
            st.floats(allow_nan=True, allow_infinity=True, width=32),
            st.floats(-4, 4) | st.just(math.nan),
            st.floats(allow_nan=True, allow_infinity=True),
        ),
        max_size=60,
    )
)
def test_streaming_never_raises_and_outputs_are_finite_or_flagged(cfg, rows):
    p = pl.StreamingPipeline(cfg)
    for row in rows:
        phase = p.update(*row)
        assert phase in range(len(pl.PHASES))
        if p.reason == VALID:
            assert math.isfinite(p.contact_point_m) and math.isfinite(p.force_n)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    xc=st.floats(0.09, 0.3),
    seed=st.integers(0, 10_000),
    holes=st.lists(st.integers(0, 480), max_size=30),
    value=st.sampled_from([math.nan, math.inf, -math.inf]),
    column=st.sampled_from(["gamma1", "gamma2", "theta_m", "theta_l"]),
)
def test_streaming_equals_batch_on_damaged_grasps(cfg, xc, seed, holes, value, column):
    rec = synthetic_grasp(cfg, xc, noise_nm=3e-4, seed=seed).recording
    cols = {
        k: v.copy()
        for k, v in rec.columns().items()
        if k in ("gamma1", "gamma2", "theta_m", "theta_l")
    }
    cols[column][holes] = value
    damaged = Recording.from_arrays(rec.t, **cols)
    assert_same(pl.run_streaming(cfg, damaged), pl.run_batch(cfg, damaged))


def _with_imu_noise(rec: Recording, sigma_rad: float, seed: int) -> Recording:
    rng = np.random.default_rng(seed)
    theta_l = rec.theta_l + rng.normal(0.0, sigma_rad, len(rec))
    return Recording.from_arrays(rec.t, rec.gamma1, rec.gamma2, rec.theta_m, theta_l)


def test_streaming_equals_batch_with_imu_noise_and_holes(cfg):
    rec = _with_imu_noise(
        synthetic_grasp(cfg, 0.23, theta_l_rad=0.3, noise_nm=2e-4).recording, 1e-3, 4
    )
    tl = rec.theta_l.copy()
    tl[[50, 51, 300]] = np.nan
    rec = Recording.from_arrays(rec.t, rec.gamma1, rec.gamma2, rec.theta_m, tl)
    assert_same(pl.run_streaming(cfg, rec), pl.run_batch(cfg, rec))
    off = cfg.with_values(estimator__attitude_filter_rad_s=0.0)
    assert_same(pl.run_streaming(off, rec), pl.run_batch(off, rec))


def test_attitude_filter_cuts_imu_noise_in_the_free_residue(cfg):
    from beaksense.synthetic import synthetic_free_motion

    rec = _with_imu_noise(synthetic_free_motion(cfg), math.radians(0.05), 9)
    off = cfg.with_values(estimator__attitude_filter_rad_s=0.0)
    worst_on = np.nanmax(np.abs(pl.run_batch(cfg, rec, threshold_nm=math.inf).residue_nm))
    worst_off = np.nanmax(np.abs(pl.run_batch(off, rec, threshold_nm=math.inf).residue_nm))
    assert worst_on < 0.5 * worst_off


@pytest.mark.parametrize("method", ["paper", "beaksense"])
def test_a_sample_after_finish_is_a_usage_error_and_reset_starts_again(cfg, method):
    from beaksense.errors import UsageError

    c = cfg.with_values(estimator__method=method)
    g = synthetic_grasp(c, 0.2)
    rec = g.recording
    p = pl.StreamingPipeline(c)
    for row in zip(rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l, strict=True):
        p.update(*row)
    assert len(p.finish()) == 1
    with pytest.raises(UsageError, match="after finish"):
        p.update(*(float(a[-1]) for a in (rec.t, rec.gamma1, rec.gamma2, rec.theta_m)))
    b = pl.BatchPipeline(c)
    b.process(rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)
    b.finish()
    with pytest.raises(UsageError, match="after finish"):
        b.process(rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)
    p.reset()
    for row in zip(rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l, strict=True):
        p.update(*row)
    assert len(p.finish()) == 1
