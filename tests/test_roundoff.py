"""The round-off helpers that the twin tests take their tolerances from, against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from tests.roundoff import UNIT_ROUNDOFF, gamma, impulse_response_l1, recursive_filter_bound


@pytest.mark.parametrize("pole", [0.0, 0.5, -0.9, 0.9966])
def test_l1_of_a_first_order_pole_is_the_geometric_sum(pole):
    assert impulse_response_l1([1.0, -pole]) == pytest.approx(1 / (1 - abs(pole)), rel=1e-9)


def test_l1_of_a_resonance_is_at_least_its_dc_gain_and_unstable_filters_are_refused():
    r, w = 0.99, 0.3
    a = [1.0, -2 * r * math.cos(w), r * r]
    assert impulse_response_l1(a) >= abs(1 / sum(a))
    with pytest.raises(ValueError):
        impulse_response_l1([1.0, -1.01])


def test_gamma_is_n_unit_roundoffs_to_first_order():
    assert gamma(5) == pytest.approx(5 * UNIT_ROUNDOFF, rel=1e-12)


def test_bound_covers_two_evaluation_orders_and_is_tight_enough_to_fail():
    """lfilter against a plain-Python DF2T of the same coefficients: inside the bound; a
    coefficient off by one part in 10⁷ is outside it."""
    b, a = signal.butter(4, 0.1)
    x = np.random.default_rng(0).standard_normal(3000)
    y_ref = signal.lfilter(b, a, x)

    def df2t(bb):
        z = [0.0] * 4
        out = []
        for v in x:
            y = bb[0] * v + z[0]
            for k in range(3):
                z[k] = bb[k + 1] * v - a[k + 1] * y + z[k + 1]
            z[3] = bb[4] * v - a[4] * y
            out.append(y)
        return np.array(out)

    bound = recursive_filter_bound(b, a, np.abs(x).max(), np.abs(y_ref).max())
    assert np.max(np.abs(df2t(b) - y_ref)) <= bound
    wrong = b.copy()
    wrong[2] *= 1 + 1e-7
    assert np.max(np.abs(df2t(wrong) - y_ref)) > bound
