"""Input conditioning: hold the last valid reading and repair bad sample times.

A sample is *valid* when Γ1, Γ2 and θu = θm + θl are all finite, both moments are within
the gauges' range (``[gauges] range_nm``: a reading beyond full scale is a fault, never an
impact) and both angles θm, θl are within ±π rad (:data:`ANGLE_LIMIT_RAD`; a log in degrees
fails this). The pipeline never raises
on an invalid sample: it flags it and feeds the filters and the free-motion model the last
valid reading instead (*hold last valid*). Before the first valid sample there is nothing
to hold; those samples give no output.

Times: the pipeline counts time in samples of the sample period T; the recording's ``t``
only dates events. A time that is not finite or not greater than the previous usable
time is replaced by that time plus T (``k·T`` for sample k before any usable time), so
event times always increase.

:class:`InputConditioner` holds this state and offers the scalar step
(:meth:`~InputConditioner.condition`, plain floats) and its array twin
(:meth:`~InputConditioner.condition_arrays`, NumPy); the twin continues from the state the
scalar step or a previous block left, so blocks of a file give the same result as one
sample at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Sample = tuple[bool, float, float, float, float, float]

#: Largest |θm| or |θl| a valid sample may have [rad]: half a turn. Beak openings and
#: attitudes are far inside it; angles logged in degrees are mostly outside.
ANGLE_LIMIT_RAD = math.pi


@dataclass
class ConditionedBlock:
    """A block of samples after conditioning.

    Attributes
    ----------
    ok : ndarray of bool
        True where the raw reading was valid.
    first : int
        Index of the first sample that has a reading to use (a valid one or one held from
        before the block); samples before it have no output. ``len`` if none.
    t : ndarray
        Repaired times [s] (raw ones before ``first``).
    gamma1, gamma2, theta_m, theta_l : ndarray
        Readings with invalid samples replaced by the last valid one [N·m, N·m, rad, rad].
    """

    ok: NDArray[np.bool_]
    first: int
    t: NDArray[np.float64]
    gamma1: NDArray[np.float64]
    gamma2: NDArray[np.float64]
    theta_m: NDArray[np.float64]
    theta_l: NDArray[np.float64]

    @property
    def theta_u(self) -> NDArray[np.float64]:
        """θu = θm + θl [rad] of the conditioned readings."""
        return self.theta_m + self.theta_l


class InputConditioner:
    """Hold-last-valid and time repair, per sample or per block, with one state.

    Parameters
    ----------
    sample_period_s : float
        T [s], the step of a repaired time.
    range_nm : float
        Full scale of the gauges [N·m]: a reading with |Γ| ≥ range_nm is invalid (a
        saturated ADC reads its full scale).
    """

    __slots__ = ("held", "range_nm", "sample_period_s", "t_last")

    def __init__(self, sample_period_s: float, range_nm: float = math.inf) -> None:
        self.sample_period_s = float(sample_period_s)
        self.range_nm = float(range_nm)
        self.reset()

    def reset(self) -> None:
        """Forget the held reading and the last time."""
        self.held: tuple[float, float, float, float] | None = None
        self.t_last = -math.inf

    def condition(
        self,
        index: int,
        t_s: float,
        gamma1_nm: float,
        gamma2_nm: float,
        theta_m_rad: float,
        theta_l_rad: float,
    ) -> Sample | None:
        """One sample: ``(ok, t, Γ1, Γ2, θm, θl)`` to use, or ``None`` before any valid one.

        ``index`` is the sample's position k in the stream (for ``k·T`` times).
        """
        r = self.range_nm
        ok = (
            -r < gamma1_nm < r
            and -r < gamma2_nm < r
            and -ANGLE_LIMIT_RAD <= theta_m_rad <= ANGLE_LIMIT_RAD
            and -ANGLE_LIMIT_RAD <= theta_l_rad <= ANGLE_LIMIT_RAD
        )  # comparisons are False for NaN: a finite, in-range check without calls
        if ok:
            self.held = (gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad)
        else:
            held = self.held
            if held is None:  # nothing valid yet: nothing to use, time not consumed
                return None
            gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad = held
        last = self.t_last
        if not (t_s - t_s == 0.0 and t_s > last):
            # no usable time: the previous one plus T (k T before any usable time)
            t_s = last + self.sample_period_s if last > -math.inf else index * self.sample_period_s
        self.t_last = t_s
        return ok, t_s, gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad

    def condition_arrays(
        self,
        start_index: int,
        t_s: NDArray[np.float64],
        gamma1_nm: NDArray[np.float64],
        gamma2_nm: NDArray[np.float64],
        theta_m_rad: NDArray[np.float64],
        theta_l_rad: NDArray[np.float64],
    ) -> ConditionedBlock:
        """Array twin of :meth:`condition` over a block that starts at sample ``start_index``."""
        g1, g2 = np.asarray(gamma1_nm, float), np.asarray(gamma2_nm, float)
        tm, tl = np.asarray(theta_m_rad, float), np.asarray(theta_l_rad, float)
        t = np.asarray(t_s, float)
        n = t.size
        r = self.range_nm
        with np.errstate(invalid="ignore"):
            ok = np.abs(g1) < r
            ok &= np.abs(g2) < r
            ok &= np.abs(tm) <= ANGLE_LIMIT_RAD
            ok &= np.abs(tl) <= ANGLE_LIMIT_RAD
        if ok.all():
            first = 0
            self.held = (
                (float(g1[-1]), float(g2[-1]), float(tm[-1]), float(tl[-1])) if n else self.held
            )
        else:
            valid = np.flatnonzero(ok)
            held = self.held
            first = 0 if held is not None else (int(valid[0]) if valid.size else n)
            g1, g2, tm, tl = (
                _hold_last_valid(v, ok, None if held is None else held[i])
                for i, v in enumerate((g1, g2, tm, tl))
            )
            if valid.size:
                j = int(valid[-1])
                self.held = (float(g1[j]), float(g2[j]), float(tm[j]), float(tl[j]))
        t = self._repair_times(start_index, t, first)
        return ConditionedBlock(ok, first, t, g1, g2, tm, tl)

    def _repair_times(self, start_index: int, t: NDArray[np.float64], first: int) -> NDArray:
        """Repaired copy of ``t`` from ``first`` on (``t`` itself when nothing to repair)."""
        n = t.size
        if first >= n:
            return t
        T = self.sample_period_s
        body = t[first:]
        with np.errstate(invalid="ignore"):
            good = np.empty(body.size, dtype=bool)
            good[0] = math.isfinite(body[0]) and body[0] > self.t_last
            np.greater(body[1:], body[:-1], out=good[1:])
            good[1:] &= np.isfinite(body[1:])
        if good.all():
            self.t_last = float(body[-1])
            return t
        out = t.copy()
        fixed = out[first:]
        bad = np.flatnonzero(~good)
        i = int(bad[0])
        while True:
            if i == 0 and self.t_last == -math.inf:  # no usable time yet: k T
                fixed[0] = (start_index + first) * T
                i = 1
            last = float(fixed[i - 1]) if i > 0 else self.t_last
            # a run of rejected samples from i: each gets the previous time + T, until a
            # sample is later than the time it would get (t_j > last + (j − i) T)
            j = _next_accepted(body, i, last, T)
            fixed[i:j] = np.add.accumulate(np.concatenate(([last], np.full(j - i, T))))[1:]
            if j >= body.size:
                break
            nxt = int(np.searchsorted(bad, j, side="right"))
            if nxt >= bad.size:
                break
            i = int(bad[nxt])
        self.t_last = float(fixed[-1])
        return out


def _hold_last_valid(
    values: NDArray[np.float64], ok: NDArray[np.bool_], held: float | None
) -> NDArray[np.float64]:
    """Invalid entries replaced by the last valid one before them (``held`` before the first)."""
    idx = np.where(ok, np.arange(values.size), -1)
    np.maximum.accumulate(idx, out=idx)
    out = values[np.maximum(idx, 0)]
    if held is not None:
        out[idx < 0] = held
    return out


def _next_accepted(t: NDArray[np.float64], i: int, last: float, T: float) -> int:
    """First j ≥ i with a finite t_j > last + (j − i)·T, or ``len(t)`` if none."""
    n = t.size
    pos, chunk = i, 64
    while pos < n:
        end = min(n, pos + chunk)
        limit = last + np.arange(pos - i, end - i, dtype=float) * T
        part = t[pos:end]
        with np.errstate(invalid="ignore"):
            hits = np.flatnonzero((part > limit) & np.isfinite(part))
        if hits.size:
            return pos + int(hits[0])
        pos, chunk = end, chunk * 4
    return n
