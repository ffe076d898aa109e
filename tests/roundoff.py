"""Round-off bounds for tests that compare two evaluation orders of the same arithmetic.

Two implementations of one formula (a per-sample kernel and its array or compiled twin)
agree only to round-off, and how far depends on the arithmetic, not on a guess: these
helpers give the bound from the operands, so that a tolerance holds on every CPU (fused
multiply-adds, SIMD ``exp``/``cos`` a few ulp apart, LAPACK's last bits) and still fails
when a formula differs.

The bounds are the standard first-order ones (Higham, *Accuracy and Stability of Numerical
Algorithms*, ch. 3): a sum of n products has an error of at most γ_n·Σ|terms| with
γ_n = n·u/(1 − n·u), u the unit round-off; in a recursive filter each step's local error
is carried on by the filter's own poles, at most ‖h‖₁ times, h the impulse response of
1/A(z).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

#: Unit round-off of float64 (half the machine epsilon).
UNIT_ROUNDOFF = float(np.finfo(np.float64).eps) / 2
#: ulp of error allowed in a libm / SIMD elementary function (NumPy documents ≤ 4 ulp for
#: its SIMD exp/log/sin/cos on float64; CPython's math module is correctly rounded in
#: practice, ≤ 1 ulp).
ELEMENTARY_FUNCTION_ULP = 4


def gamma(n: int) -> float:
    """γ_n = n·u/(1 − n·u): the relative error bound of n floating-point operations."""
    nu = n * UNIT_ROUNDOFF
    return nu / (1.0 - nu)


def impulse_response_l1(a_den: ArrayLike, tail: float = 1e-18, max_samples: int = 10**6) -> float:
    """‖h‖₁ of the all-pole filter 1/A(z), ``a_den`` = (1, a1, …, an), summed until the
    response has decayed below ``tail`` of its peak (a stable filter only)."""
    a = np.asarray(a_den, dtype=float)
    a = a / a[0]
    n = a.size - 1
    if n and np.max(np.abs(np.roots(a))) >= 1.0:  # refused at once, not after max_samples
        raise ValueError("the filter is unstable: a pole on or outside the unit circle")
    state = np.zeros(n)
    total, peak, y = 0.0, 0.0, 1.0
    for k in range(max_samples):
        if k:
            y = -float(np.dot(a[1:], state))
        state = np.roll(state, 1)
        state[0] = y
        total += abs(y)
        peak = max(peak, abs(y))
        if k > 8 * n and np.max(np.abs(state)) < tail * peak:
            return total
    raise ValueError("the filter has not decayed: unstable or too lightly damped")


def recursive_filter_bound(
    b_num: ArrayLike, a_den: ArrayLike, input_max: float, output_max: float
) -> float:
    """Bound on the difference of two evaluation orders of y = B(z)/A(z)·x.

    Each output sample is a sum of ``len(b) + len(a) − 1`` products; its local error is at
    most γ·(Σ|b|·max|x| + Σ|a[1:]|·max|y|), and the filter's poles carry every local error
    on with a gain of at most ‖h‖₁ (:func:`impulse_response_l1`). Both evaluations err, so
    the bound on their difference is twice that.
    """
    b = np.abs(np.asarray(b_num, dtype=float))
    a = np.asarray(a_den, dtype=float)
    b = b / abs(a[0])
    a = a / a[0]
    terms = b.size + a.size - 1
    local = gamma(terms) * (b.sum() * input_max + np.abs(a[1:]).sum() * output_max)
    return 2.0 * impulse_response_l1(a) * local
