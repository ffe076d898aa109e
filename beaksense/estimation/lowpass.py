"""First-order low-pass filter ωc / (s + ωc), discretised exactly (paper IV-B, V).

Discretisation: the exact response of the continuous filter over one sample period T to an
input held at its new value u_k over (t_{k−1}, t_k] is

    y_k = a y_{k−1} + (1 − a) u_k,     a = exp(−ωc T),

i.e. ``lfilter(b=[1 − a], a=[1, −a])``. It has unit DC gain, no added sample of delay and
is stable for every ωc T > 0. The filter starts at steady state on its first input
(y_0 = u_0), so a recording that begins at rest produces no start-up transient.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal


def lowpass_coefficients(cutoff_rad_s: float, sample_period_s: float) -> tuple[float, float]:
    """(b0, a) of y_k = a y_{k−1} + b0 u_k with a = exp(−ωc T), b0 = 1 − a."""
    if cutoff_rad_s <= 0 or sample_period_s <= 0:
        raise ValueError("cutoff_rad_s and sample_period_s must be > 0")
    a = math.exp(-cutoff_rad_s * sample_period_s)
    return 1.0 - a, a


def lowpass_batch(
    u: ArrayLike, cutoff_rad_s: float, sample_period_s: float, initial: float | None = None
) -> NDArray[np.float64]:
    """Filter a whole signal with ``scipy.signal.lfilter``, starting at steady state.

    Parameters
    ----------
    u : array_like
        Input samples.
    cutoff_rad_s, sample_period_s : float
        ωc [rad/s] and T [s].
    initial : float, optional
        Steady-state value to start from (default: ``u[0]``).
    """
    x = np.asarray(u, dtype=float)
    if x.size == 0:
        return x.copy()
    b0, a = lowpass_coefficients(cutoff_rad_s, sample_period_s)
    start = float(x[0]) if initial is None else float(initial)
    y, _ = signal.lfilter([b0], [1.0, -a], x, zi=[a * start])
    return y


class LowPass:
    """Streaming form of :func:`lowpass_batch`: one float in, one float out."""

    __slots__ = ("a", "b0", "y")

    def __init__(self, cutoff_rad_s: float, sample_period_s: float) -> None:
        self.b0, self.a = lowpass_coefficients(cutoff_rad_s, sample_period_s)
        self.y: float | None = None

    def update(self, u: float) -> float:
        """y = a y + (1 − a) u; the first call starts at steady state on ``u``."""
        y = self.y
        if y is None:
            y = u
        y = self.b0 * u + self.a * y
        self.y = y
        return y
