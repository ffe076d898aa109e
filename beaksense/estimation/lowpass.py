"""First-order low-pass filter ωc / (s + ωc), discretised exactly (paper IV-B, V).

Discretisation: the exact response of the continuous filter over one sample period T to an
input held at its new value u_k over (t_{k−1}, t_k] is

    y_k = a y_{k−1} + (1 − a) u_k,     a = exp(−ωc T),

i.e. ``lfilter(b=[1 − a], a=[1, −a])``. It has unit DC gain, no added sample of delay and
is stable for every ωc T > 0. The filter starts at steady state on its first input
(y_0 = u_0), so a recording that begins at rest produces no start-up transient.

The array twins import ``scipy.signal`` on their first call: the streaming filters (and a
small ``beaksense estimate``) never need it, and SciPy is a large import.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.errors import ModelError


def lowpass_coefficients(cutoff_rad_s: float, sample_period_s: float) -> tuple[float, float]:
    """(b0, a) of y_k = a y_{k−1} + b0 u_k with a = exp(−ωc T), b0 = 1 − a.

    Raises
    ------
    ModelError
        ``cutoff_rad_s`` or ``sample_period_s`` is not > 0.
    """
    if cutoff_rad_s <= 0 or sample_period_s <= 0:
        raise ModelError("cutoff_rad_s and sample_period_s must be > 0")
    a = math.exp(-cutoff_rad_s * sample_period_s)
    return 1.0 - a, a


def lowpass_step(y: float, u: float, b0: float, a: float) -> float:
    """y_k = a y_{k−1} + (1 − a) u_k with ``b0`` = 1 − a: one step of the filter.

    The reference of the recursion: :class:`LowPass` steps with it; the per-sample
    :meth:`SignalFilters.step` (four channels inline), the ``lfilter`` twins and the
    compiled loop of :mod:`beaksense.estimation.compiled_batch` are checked against it
    (``tests/test_lowpass.py``).
    """
    return b0 * u + a * y


def steady_noise_fraction(a: float) -> float:
    """(1 − a)/(1 + a): the share of a white input's variance left at the output of
    y_k = a y_{k−1} + (1 − a) u_k in steady state (Σ_k ((1 − a) a^k)² = (1 − a)²/(1 − a²));
    ``a`` from :func:`lowpass_coefficients` (or the pole of an exponential memory)."""
    return (1.0 - a) / (1.0 + a)


def _lfilter_from(
    num: NDArray[np.float64], den: NDArray[np.float64], a: float, y_prev: float, u: NDArray
) -> NDArray[np.float64]:
    """``lfilter`` of y = a y + b0 u over ``u`` continuing from the output ``y_prev`` (its
    state is a·y_prev): the array twin of :func:`lowpass_step`."""
    from scipy.signal import lfilter  # the array twin only (start-up: module doc)

    return lfilter(num, den, u, zi=np.array([a * y_prev]))[0]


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
    return _lfilter_from(np.array([b0]), np.array([1.0, -a]), a, start, x)


class LowPass:
    """Streaming form of :func:`lowpass_batch`: one float in, one float out."""

    __slots__ = ("a", "b0", "y")

    def __init__(self, cutoff_rad_s: float, sample_period_s: float) -> None:
        self.b0, self.a = lowpass_coefficients(cutoff_rad_s, sample_period_s)
        self.y: float | None = None

    def update(self, u: float) -> float:
        """y = a y + (1 − a) u; the first call starts at steady state on ``u``."""
        y = self.y
        y = self.y = lowpass_step(u if y is None else y, u, self.b0, self.a)
        return y


class SignalFilters:
    """The pipeline's four low-pass filters, stepped together, with one state.

    Γ1, Γ2 and θu go through the estimator's filter (cut-off ωc, ``cutoff_rad_s``); θl (the
    IMU) goes through the attitude filter before the free-motion model
    (``attitude_filter_rad_s``; 0 passes it through unfiltered). Each channel is
    y = a y + (1 − a) u, started at steady state on its first input.

    :meth:`step` takes one sample (plain floats); :meth:`filter_arrays` is its array twin
    (``scipy.signal.lfilter``) and continues from the same state, so blocks of a recording
    give the same outputs as one sample at a time.

    Parameters
    ----------
    cutoff_rad_s : float
        ωc of the Γ1, Γ2 and θu filters [rad/s].
    attitude_cutoff_rad_s : float
        Cut-off of the θl filter [rad/s]; 0 turns it off.
    sample_period_s : float
        T [s].
    """

    __slots__ = ("_den", "_den_l", "_num", "_num_l", "a", "al", "b0", "bl", "y1", "y2", "yl", "yth")

    def __init__(
        self, cutoff_rad_s: float, attitude_cutoff_rad_s: float, sample_period_s: float
    ) -> None:
        self.b0, self.a = lowpass_coefficients(cutoff_rad_s, sample_period_s)
        if attitude_cutoff_rad_s > 0:
            self.bl, self.al = lowpass_coefficients(attitude_cutoff_rad_s, sample_period_s)
        else:
            self.bl, self.al = 1.0, 0.0
        # lfilter's coefficients as arrays (lists cost it a conversion per call)
        self._num, self._den = np.array([self.b0]), np.array([1.0, -self.a])
        self._num_l, self._den_l = np.array([self.bl]), np.array([1.0, -self.al])
        self.y1 = self.y2 = self.yth = self.yl = math.nan

    def start(self, gamma1: float, gamma2: float, theta_u: float, theta_l: float) -> None:
        """Put every filter at steady state on these inputs."""
        self.y1, self.y2, self.yth, self.yl = gamma1, gamma2, theta_u, theta_l

    def step(
        self, gamma1: float, gamma2: float, theta_u: float, theta_l: float
    ) -> tuple[float, float, float, float]:
        """Filter one sample; return the filtered (Γ1, Γ2, θu, θl).

        :func:`lowpass_step` per channel, written out (the per-sample path: four calls
        would cost more than the arithmetic); ``tests/test_lowpass.py`` checks the two
        agree bit for bit."""
        b0, a = self.b0, self.a
        y1 = self.y1 = b0 * gamma1 + a * self.y1
        y2 = self.y2 = b0 * gamma2 + a * self.y2
        yth = self.yth = b0 * theta_u + a * self.yth
        yl = self.yl = self.bl * theta_l + self.al * self.yl
        return y1, y2, yth, yl

    def filter_arrays(
        self,
        gamma1: NDArray[np.float64],
        gamma2: NDArray[np.float64],
        theta_u: NDArray[np.float64],
        theta_l: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], ...]:
        """Array twin of :meth:`step` over a block; the state moves to the block's end."""
        if gamma1.size == 0:
            return gamma1, gamma2, theta_u, theta_l
        b, den, a = self._num, self._den, self.a
        y1 = _lfilter_from(b, den, a, self.y1, gamma1)
        y2 = _lfilter_from(b, den, a, self.y2, gamma2)
        yth = _lfilter_from(b, den, a, self.yth, theta_u)
        if self.al == 0.0 or (theta_l[0] == self.yl and (theta_l == self.yl).all()):
            yl = theta_l
        else:
            yl = _lfilter_from(self._num_l, self._den_l, self.al, self.yl, theta_l)
        self.y1, self.y2, self.yth, self.yl = (float(v[-1]) for v in (y1, y2, yth, yl))
        return y1, y2, yth, yl
