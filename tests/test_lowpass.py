"""The first-order filter: exact discretisation, streaming == lfilter."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest
from scipy import signal

from beaksense.estimation.lowpass import (
    LowPass,
    SignalFilters,
    lowpass_batch,
    lowpass_coefficients,
    lowpass_step,
)
from tests.roundoff import UNIT_ROUNDOFF, recursive_filter_bound


def test_streaming_matches_lfilter_of_same_coefficients():
    rng = np.random.default_rng(0)
    u = rng.normal(size=5000).cumsum()
    b0, a = lowpass_coefficients(15.0, 0.005)
    ref, _ = signal.lfilter([b0], [1, -a], u, zi=[a * u[0]])
    lp = LowPass(15.0, 0.005)
    stream = np.array([lp.update(float(x)) for x in u])
    np.testing.assert_allclose(stream, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lowpass_batch(u, 15.0, 0.005), ref, rtol=0, atol=0)


def test_step_response_is_the_continuous_one_at_the_samples():
    # a unit step held from t = 0: y(kT) = 1 − exp(−ωc k T) exactly
    wc, T = 15.0, 0.005
    u = np.ones(400)
    y = lowpass_batch(u, wc, T, initial=0.0)
    k = np.arange(1, 401)
    np.testing.assert_allclose(y, 1 - np.exp(-wc * k * T), rtol=1e-12)


def test_unit_dc_gain_and_attenuation_at_contact_frequency():
    b0, a = lowpass_coefficients(15.0, 0.005)
    w, h = signal.freqz([b0], [1, -a], worN=[0.0, 116.3 * 0.005])
    assert abs(h[0]) == pytest.approx(1.0, rel=1e-12)
    # continuous |H(j116.3)| = 15/√(15² + 116.3²) ≈ 0.128; the discrete filter is close
    assert abs(h[1]) == pytest.approx(15 / math.hypot(15, 116.3), rel=0.1)


def test_starts_at_steady_state():
    lp = LowPass(15.0, 0.005)
    assert lp.update(0.25) == pytest.approx(0.25, rel=1e-15)


# --------------------------------------------------------------- the recursion's twins
# lowpass_step is the reference of y = a y + (1 − a) u; the other evaluations of it are
# twins kept for speed. Each is compared with it over random inputs and states.

WC, T_S = 15.0, 0.005


def _reference(u: np.ndarray, y0: float, b0: float, a: float) -> np.ndarray:
    """lowpass_step over ``u`` from the previous output ``y0``."""
    out = np.empty(u.size)
    y = y0
    for k, x in enumerate(u.tolist()):
        y = lowpass_step(y, x, b0, a)
        out[k] = y
    return out


def _bound(b0: float, a: float, u: np.ndarray, y: np.ndarray) -> float:
    """Round-off of two evaluation orders of the recursion (tests/roundoff.py: each step
    two products and a sum, carried on by the pole with gain ‖h‖₁ = 1/(1 − a))."""
    return recursive_filter_bound(
        [b0], [1.0, -a], float(np.max(np.abs(u))), float(np.max(np.abs(y)))
    )


def test_lowpass_step_is_the_recursion():
    b0, a = lowpass_coefficients(WC, T_S)
    assert lowpass_step(2.0, 5.0, b0, a) == b0 * 5.0 + a * 2.0
    assert b0 == 1.0 - a and a == math.exp(-WC * T_S)


def test_signal_filters_step_equals_lowpass_step_bit_for_bit():
    # the same products and sum in the same order (CPython does not fuse them): no
    # round-off between the two, so the tolerance is 0
    rng = np.random.default_rng(11)
    u = rng.normal(size=(4, 500)) * np.array([[1e-2], [1e-2], [1.0], [0.3]])
    for attitude in (20.0, 0.0):
        f = SignalFilters(WC, attitude, T_S)
        start = rng.normal(size=4)
        f.start(*start.tolist())
        steps = np.array([f.step(*u[:, k].tolist()) for k in range(u.shape[1])]).T
        b0, a = lowpass_coefficients(WC, T_S)
        bl, al = lowpass_coefficients(attitude, T_S) if attitude > 0 else (1.0, 0.0)
        for ch in range(3):
            np.testing.assert_array_equal(steps[ch], _reference(u[ch], start[ch], b0, a))
        np.testing.assert_array_equal(steps[3], _reference(u[3], start[3], bl, al))


def test_lowpass_class_equals_lowpass_step():
    rng = np.random.default_rng(12)
    u = rng.normal(size=300)
    lp = LowPass(WC, T_S)
    stream = np.array([lp.update(float(x)) for x in u])
    np.testing.assert_array_equal(stream, _reference(u, float(u[0]), lp.b0, lp.a))


def test_lfilter_twins_equal_lowpass_step():
    rng = np.random.default_rng(13)
    b0, a = lowpass_coefficients(WC, T_S)
    for scale in (1e-3, 1.0, 1e3):
        u = rng.normal(size=2000).cumsum() * scale
        y0 = float(rng.normal() * scale)
        ref = _reference(u, y0, b0, a)
        tol = _bound(b0, a, u, ref)
        np.testing.assert_allclose(lowpass_batch(u, WC, T_S, initial=y0), ref, rtol=0, atol=tol)
        f = SignalFilters(WC, 0.0, T_S)
        f.start(y0, y0, y0, 0.0)
        y1, y2, yth, _ = f.filter_arrays(u, u, u, np.zeros(u.size))
        for y in (y1, y2, yth):
            np.testing.assert_allclose(y, ref, rtol=0, atol=tol)
        assert f.y1 == y1[-1]  # the state moved to the block's end
        # a wrong coefficient is far outside the bound (the test can fail)
        assert tol < 1e-9 * float(np.max(np.abs(ref)))


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba is not installed")
def test_compiled_filter_block_equals_lowpass_step():
    from beaksense.estimation import compiled_batch

    rng = np.random.default_rng(14)
    n = 3000
    g1, g2 = rng.normal(size=n).cumsum() * 1e-3, rng.normal(size=n) * 1e-2
    tm, tl = rng.normal(size=n).cumsum() * 1e-2, rng.normal(size=n) * 0.1
    b0, a = lowpass_coefficients(WC, T_S)
    bl, al = lowpass_coefficients(20.0, T_S)
    start = rng.normal(size=4) * np.array([1e-3, 1e-2, 1.0, 0.1])
    state = start.copy()
    out = [np.empty(n) for _ in range(4)]
    compiled_batch.filter_block(g1, g2, tm, tl, *out, state, np.array([b0, a, bl, al]))
    refs = (
        _reference(g1, start[0], b0, a),
        _reference(g2, start[1], b0, a),
        _reference(tm + tl, start[2], b0, a),
        tm + _reference(tl, start[3], bl, al),
    )
    inputs = (g1, g2, tm + tl, tl)
    for k, (got, ref, u) in enumerate(zip(out, refs, inputs, strict=True)):
        tol = _bound(bl, al, u, ref) if k == 3 else _bound(b0, a, u, ref)
        if k == 3:  # θm + y_l: one more rounding of the sum
            tol += 2 * UNIT_ROUNDOFF * float(np.max(np.abs(ref)))
        np.testing.assert_allclose(got, ref, rtol=0, atol=tol, err_msg=str(k))
    # the state goes out as the last outputs (the next block continues from them)
    assert state.tolist()[:3] == [out[0][-1], out[1][-1], out[2][-1]]
