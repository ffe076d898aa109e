"""The first-order filter: exact discretisation, streaming == lfilter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from beaksense.estimation.lowpass import LowPass, lowpass_batch, lowpass_coefficients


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
