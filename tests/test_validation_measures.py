"""The validation's definitions of when a contact can be seen, on signals whose answer is
known in closed form."""

from __future__ import annotations

import math

import numpy as np

from beaksense.report.validation import (
    DETECTABLE_SIGMAS,
    DETECTABLE_WINDOW_S,
    detectable_time_s,
    gauge_seen_time_s,
)

T = 0.005
SIGMA = 2e-4
t = np.arange(400) * T


def _first_sample_at_or_after(time_s: float) -> float:
    return float(t[np.searchsorted(t, time_s - 1e-12)])


def test_a_ramp_is_seen_when_its_window_mean_reaches_the_level():
    # share = r (t − t0) after t0: the mean of the last n samples at t_k is r (t_k − (n−1)T/2
    # − t0) once the window lies inside the ramp; it reaches 5σ at t0 + 5σ/r + (n−1)T/2
    n = round(DETECTABLE_WINDOW_S / T)
    t0, rate = 0.5, 0.02  # N·m/s
    share = np.where(t > t0, rate * (t - t0), 0.0)
    expected = _first_sample_at_or_after(t0 + DETECTABLE_SIGMAS * SIGMA / rate + (n - 1) * T / 2)
    assert gauge_seen_time_s(t, (share, np.zeros_like(t)), SIGMA, T) == expected
    # either gauge, either sign
    assert gauge_seen_time_s(t, (np.zeros_like(t), -share), SIGMA, T) == expected
    assert detectable_time_s(t, share, SIGMA, T) == expected


def test_ringing_that_averages_out_over_the_window_is_not_seen():
    # ±8σ alternating from sample to sample (a mode at the Nyquist frequency): every sample
    # is beyond 5σ, every 10 ms mean (two samples) is 0, and 4σ at its onset
    assert round(DETECTABLE_WINDOW_S / T) == 2
    k = np.arange(t.size)
    share = np.where(k >= 10, 8 * SIGMA * (-1.0) ** k, 0.0)
    assert math.isnan(gauge_seen_time_s(t, (share, share), SIGMA, T))


def test_nothing_below_the_level_is_seen():
    share = np.full_like(t, 0.99 * DETECTABLE_SIGMAS * SIGMA)
    assert math.isnan(gauge_seen_time_s(t, (share, share), SIGMA, T))
