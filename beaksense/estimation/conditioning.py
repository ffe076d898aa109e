"""Input conditioning: hold the last valid reading and repair bad sample times.

A sample is *valid* when Γ1, Γ2 and θu = θm + θl are all finite, both moments are within
the gauges' range (``[gauges] range_nm``: a reading beyond full scale is a fault, never an
impact) and both angles θm, θl are within ±π rad (:data:`ANGLE_LIMIT_RAD`; a log in degrees
fails this) and neither gauge is on a *flat top* (:class:`FlatTopDetector`: an amplifier
saturating inside the ADC's range reads one value bit for bit) and the motor angle θm is
within the servo's reach of the last valid one (:meth:`InputConditioner.motor_reach_rad`:
the servo's top speed times the time since, plus :data:`MOTOR_SLACK_COUNTS` encoder counts;
a faster jump is a wild reading, never a motion; a jump that lasts — two samples in a row
beyond reach: an angle logged in degrees, an encoder re-zeroed — is a fault of the angle,
and every sample stays invalid until θm is back within one sample's reach of the last
valid one). The pipeline never raises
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

#: Shortest run of bit-identical readings of one gauge that is a flat top [samples]
#: (40 ms at 200 Hz). A quantised reading whose noise σ is at least one ADC step repeats
#: from one sample to the next with a probability of at most about 1/(2√π) ≈ 0.28, so
#: 7 repeats in a row happen with a probability below 1.5e-4, and the flat top must also
#: be the extreme of the gauge so far while the other gauge keeps changing: a noisy
#: reading is practically never flagged, and a clip is caught 40 ms after it begins.
FLAT_TOP_SAMPLES = 8

#: Of the last ``FLAT_TOP_SAMPLES − 1`` steps, how many must change the other gauge's
#: reading for a run to be a flat top: at least half. A live beam moves both gauges (a
#: clipped one stays flat while the other still moves); a stalled source, or noise-free
#: data at rest (whose two gauges settle within a few samples of each other), does not.
FLAT_TOP_OTHER_CHANGES = math.ceil((FLAT_TOP_SAMPLES - 1) / 2)

#: Encoder counts a valid θm may move beyond the servo's top speed since the last valid
#: one: one for the quantisation of the two readings (each within a count of the true
#: angle, on the same side), one of jitter of the encoder's edge.
MOTOR_SLACK_COUNTS = 2.0


class _GaugeRun:
    """One gauge's state in :class:`FlatTopDetector`."""

    __slots__ = ("changes", "hi", "latched", "lo", "ring", "run", "value")

    def __init__(self) -> None:
        self.value = math.nan  # the current run's reading (NaN: none yet)
        self.run = 0  # its length [samples]
        self.hi = -math.inf  # largest and smallest reading before the run
        self.lo = math.inf
        self.latched = False  # the run has been found a flat top
        self.ring = [False] * (FLAT_TOP_SAMPLES - 1)  # changes at the last steps
        self.changes = 0  # how many of them are True

    def history(self, k: int) -> list[bool]:
        """The last ``FLAT_TOP_SAMPLES − 1`` change flags, oldest first (``k``: samples
        seen so far)."""
        w = len(self.ring)
        i = k % w
        return self.ring[i:] + self.ring[:i]


class FlatTopDetector:
    """Flags the samples of a *flat top*: a gauge saturating inside the ADC's range.

    A gauge reading on a flat top when, at that sample,

    * it has repeated bit for bit for at least :data:`FLAT_TOP_SAMPLES` samples: with the
      gauges' noise a real reading does not (a quantised one at rest can, for a few
      samples, which the next two conditions exclude);
    * its value is at or beyond the largest, or at or below the smallest, reading of that
      gauge before the run (a clip level is never exceeded), and there was one: the
      first samples' rest value is not a flat top;
    * the other gauge changed at :data:`FLAT_TOP_OTHER_CHANGES` or more of the last
      ``FLAT_TOP_SAMPLES − 1`` steps: the beam is live. Noise-free data at rest, where
      both readings repeat exactly, and a stalled source are not flagged.

    Once found, a flat top stays one until the reading changes (the other gauge may clip
    later). The first ``FLAT_TOP_SAMPLES − 1`` samples of the run cannot be told from a
    reading yet and stay valid. A NaN reading is a change.

    :meth:`step` (plain floats) and :meth:`step_arrays` (NumPy) give identical flags and
    continue from each other's state. ``count1``/``count2`` count the flagged samples of
    each gauge.
    """

    __slots__ = ("count1", "count2", "g1", "g2", "k")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget all readings."""
        self.g1, self.g2 = _GaugeRun(), _GaugeRun()
        self.k = 0
        self.count1 = self.count2 = 0

    def step(self, gamma1_nm: float, gamma2_nm: float) -> bool:
        """One sample: True when either gauge is on a flat top."""
        w = FLAT_TOP_SAMPLES - 1
        i = self.k % w
        self.k += 1
        a, b = self.g1, self.g2
        for g, v in ((a, gamma1_nm), (b, gamma2_nm)):
            if v != g.value:  # a new run: the old one's value joins the extremes before it
                changed = True
                old = g.value
                if old > g.hi:
                    g.hi = old
                if old < g.lo:
                    g.lo = old
                g.value, g.run, g.latched = v, 1, False
            else:
                changed = False
                g.run += 1
            if changed is not g.ring[i]:
                g.changes += 1 if changed else -1
                g.ring[i] = changed
        flat1 = _is_flat(a, b.changes)
        flat2 = _is_flat(b, a.changes)
        self.count1 += flat1
        self.count2 += flat2
        return flat1 or flat2

    def step_arrays(
        self, gamma1_nm: NDArray[np.float64], gamma2_nm: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        """Array twin of :meth:`step` over a block: True where either gauge is flat."""
        g1, g2 = np.asarray(gamma1_nm, float), np.asarray(gamma2_nm, float)
        n = g1.size
        if n == 0:
            return np.zeros(0, dtype=bool)
        k0 = self.k
        d1, d2 = _changes(g1, self.g1.value), _changes(g2, self.g2.value)
        c1, h1 = _window_changes(d1, self.g1.history(k0))
        c2, h2 = _window_changes(d2, self.g2.history(k0))
        flat1 = _flat_arrays(self.g1, g1, d1, c2)
        flat2 = _flat_arrays(self.g2, g2, d2, c1)
        for g, h, c in ((self.g1, h1, c1), (self.g2, h2, c2)):
            w = len(g.ring)
            k = k0 + n
            for j in range(w):  # ring slot of step k − w + j
                g.ring[(k - w + j) % w] = h[j]
            g.changes = int(c[-1])
        self.k = k0 + n
        self.count1 += int(flat1.sum())
        self.count2 += int(flat2.sum())
        return flat1 | flat2


def _is_flat(g: _GaugeRun, other_changes: int) -> bool:
    """The scalar rule for gauge ``g`` at the current sample (latches ``g``)."""
    if g.latched:
        return True
    v = g.value
    if (
        g.run >= FLAT_TOP_SAMPLES
        and other_changes >= FLAT_TOP_OTHER_CHANGES
        and g.hi >= g.lo
        and (v >= g.hi or v <= g.lo)
    ):
        g.latched = True
    return g.latched


def _changes(values: NDArray[np.float64], previous: float) -> NDArray[np.bool_]:
    """True where a reading differs from the one before it (NaN always differs)."""
    d = np.empty(values.size, dtype=bool)
    d[0] = values[0] != previous
    np.not_equal(values[1:], values[:-1], out=d[1:])
    return d


def _window_changes(
    d: NDArray[np.bool_], history: list[bool]
) -> tuple[NDArray[np.intp], list[bool]]:
    """Changes among the last ``FLAT_TOP_SAMPLES − 1`` steps at each sample, and the last
    ``FLAT_TOP_SAMPLES − 1`` flags after the block (oldest first)."""
    w = len(history)
    flags = np.concatenate((np.array(history, dtype=bool), d))
    cs = np.concatenate(([0], np.cumsum(flags)))
    counts = cs[w + 1 :] - cs[1 : d.size + 1]
    return counts, flags[-w:].tolist()


def _flat_arrays(
    g: _GaugeRun,
    values: NDArray[np.float64],
    d: NDArray[np.bool_],
    other_changes: NDArray[np.intp],
) -> NDArray[np.bool_]:
    """The rule of :func:`_is_flat` over a block (updates ``g`` to its end)."""
    n = values.size
    idx = np.arange(n)
    # start of each sample's run (−1: the run began before the block)
    start = np.where(d, idx, -1)
    np.maximum.accumulate(start, out=start)
    run = np.where(start >= 0, idx - start + 1, idx + 1 + g.run)
    # extremes before each run: the state's, the pre-block run's value if that run ended
    # in the block, and the block's readings before the run start
    ended = bool(d.any())
    hi0, lo0 = g.hi, g.lo
    if ended:
        hi0, lo0 = float(np.fmax(hi0, g.value)), float(np.fmin(lo0, g.value))
    before_hi = np.fmax.accumulate(np.concatenate(([hi0], values[:-1])))
    before_lo = np.fmin.accumulate(np.concatenate(([lo0], values[:-1])))
    s = np.maximum(start, 0)
    hi = np.where(start >= 0, before_hi[s], g.hi)
    lo = np.where(start >= 0, before_lo[s], g.lo)
    with np.errstate(invalid="ignore"):
        q = (
            (run >= FLAT_TOP_SAMPLES)
            & (other_changes >= FLAT_TOP_OTHER_CHANGES)
            & (hi >= lo)
            & ((values >= hi) | (values <= lo))
        )
    last_q = np.where(q, idx, -1)
    np.maximum.accumulate(last_q, out=last_q)
    flat = (last_q >= start) & (last_q >= 0)
    if g.latched:
        flat |= start < 0
    # the state at the block's end
    j = n - 1
    g.latched = bool(flat[j])
    g.run = int(run[j])
    if start[j] >= 0:
        g.hi, g.lo = float(hi[j]), float(lo[j])
    g.value = float(values[j])
    return flat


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
    max_rate_rad_s : float
        The servo's top speed [rad/s] (``[control] max_rate_rad_s``): a θm farther from the
        last valid one than the servo can move in the time since is invalid (∞: no check).
    rad_per_count : float
        The encoder's step [rad]; :data:`MOTOR_SLACK_COUNTS` of them are allowed on top.

    Attributes
    ----------
    flat_top : FlatTopDetector
        The flat-top rule; its ``count1``/``count2`` count each gauge's flagged samples.
    flat_spans : list of [int, int]
        First and last stream index of each run of flat-top samples not yet passed by
        :meth:`flat_top_between`.
    motor_jumps : int
        Samples invalid for a θm beyond the servo's reach.
    motor_fault : bool
        A jump of θm lasted (two samples in a row beyond reach): every sample is invalid
        until θm is back within one sample's reach of the last valid one.
    motor_faults : int
        How many times a jump lasted.
    """

    __slots__ = (
        "flat_spans",
        "flat_top",
        "held",
        "max_rate_rad_s",
        "motor_fault",
        "motor_faults",
        "motor_jumps",
        "motor_one_sample_rad",
        "motor_pending",
        "motor_ref",
        "motor_slack_rad",
        "range_nm",
        "sample_period_s",
        "t_last",
    )

    def __init__(
        self,
        sample_period_s: float,
        range_nm: float = math.inf,
        max_rate_rad_s: float = math.inf,
        rad_per_count: float = 0.0,
    ) -> None:
        self.sample_period_s = float(sample_period_s)
        self.range_nm = float(range_nm)
        self.max_rate_rad_s = float(max_rate_rad_s)
        self.motor_slack_rad = MOTOR_SLACK_COUNTS * float(rad_per_count)
        # the reach of one sample (the least any sample has)
        one = self.max_rate_rad_s * self.sample_period_s
        self.motor_one_sample_rad = one + self.motor_slack_rad
        self.flat_top = FlatTopDetector()
        self.reset()

    def motor_reach_rad(self, index: int, t_s: float) -> float:
        """How far θm may be from the last valid sample's at sample ``index``, time ``t_s``
        [rad]: the servo's top speed times the time since (the longer of the samples'
        count times T and the recorded times' difference: a gap in a live stream that was
        not filled sample for sample), plus :data:`MOTOR_SLACK_COUNTS` counts (∞ before a
        valid sample)."""
        ref = self.motor_ref
        if ref is None:
            return math.inf
        if self.motor_fault:  # a lasting jump: back within one sample's reach
            return self.motor_one_sample_rad
        elapsed = (index - ref[1]) * self.sample_period_s
        dt = t_s - ref[2]
        if dt > elapsed:  # (False for a NaN time)
            elapsed = dt
        return self.max_rate_rad_s * elapsed + self.motor_slack_rad

    def reset(self) -> None:
        """Forget the held reading, the last time and the flat-top state."""
        self.flat_top.reset()
        self.flat_spans: list[list[int]] = []
        self.held: tuple[float, float, float, float] | None = None
        self.t_last = -math.inf
        self.motor_ref: tuple[float, int, float] | None = None  # θm, index, raw t: last valid
        self.motor_jumps = 0
        self.motor_pending = False  # the last sample checked was beyond reach
        self.motor_fault = False
        self.motor_faults = 0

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
        flat = self.flat_top.step(gamma1_nm, gamma2_nm)
        if flat:
            spans = self.flat_spans
            if spans and spans[-1][1] == index - 1:
                spans[-1][1] = index
            else:
                spans.append([index, index])
        ok = (
            not flat
            and -r < gamma1_nm < r
            and -r < gamma2_nm < r
            and -ANGLE_LIMIT_RAD <= theta_m_rad <= ANGLE_LIMIT_RAD
            and -ANGLE_LIMIT_RAD <= theta_l_rad <= ANGLE_LIMIT_RAD
        )  # comparisons are False for NaN: a finite, in-range check without calls
        ref = self.motor_ref
        if ok and ref is not None:
            d = theta_m_rad - ref[0]
            one = self.motor_one_sample_rad  # within a sample's reach: within any reach
            if self.motor_pending or self.motor_fault or not (-one <= d <= one):
                ok = self._motor_step(index, t_s, theta_m_rad)
        if ok:
            self.held = (gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad)
            self.motor_ref = (theta_m_rad, index, t_s)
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
        flat = self.flat_top.step_arrays(g1, g2)
        if flat.any():
            self._note_flat_spans(start_index, flat)
            ok &= ~flat
        self._check_motor(start_index, t, tm, ok)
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

    def _motor_step(self, index: int, t_s: float, theta_m_rad: float) -> bool:
        """The servo's reach for one otherwise valid sample (a reference exists): whether
        θm is within it; updates the jump count and the fault state (not the reference)."""
        ref = self.motor_ref
        assert ref is not None
        d = theta_m_rad - ref[0]
        reach = self.motor_reach_rad(index, t_s)
        if d > reach or -d > reach:  # faster than the servo moves: a wild reading
            self.motor_jumps += 1
            if self.motor_pending and not self.motor_fault:  # the second in a row: it lasts
                self.motor_fault = True
                self.motor_faults += 1
            self.motor_pending = True
            return False
        self.motor_pending = self.motor_fault = False
        return True

    def _check_motor(
        self,
        start_index: int,
        t: NDArray[np.float64],
        tm: NDArray[np.float64],
        ok: NDArray[np.bool_],
    ) -> None:
        """The servo's reach over a block (:meth:`motor_reach_rad`, the rule of
        :meth:`condition`): clears ``ok`` where θm jumps beyond it, and carries the last
        valid sample on. Each sample is judged against the last valid one before it: in
        runs up to the next jump at once, then one sample at a time until one is back
        within reach of the last valid one."""
        n = tm.size
        rate, slack, T = self.max_rate_rad_s, self.motor_slack_rad, self.sample_period_s
        pos = 0
        idx = np.arange(n)
        while pos < n:
            ref = self.motor_ref
            if ref is None or not rate < math.inf:  # no reference yet, or no check
                valid = np.flatnonzero(ok[pos:])
                if ref is None and valid.size:  # the first valid sample is the reference
                    j = pos + int(valid[0])
                    self.motor_ref = (float(tm[j]), start_index + j, float(t[j]))
                    pos = j + 1
                    continue
                break
            if not (self.motor_pending or self.motor_fault):
                # each sample of [pos, n) against the last valid one before it (the
                # carried reference before the first): right up to the first jump
                prev = np.where(ok[pos:], idx[pos:], -1)
                np.maximum.accumulate(prev, out=prev)
                prev = np.concatenate(([-1], prev[:-1]))
                has = prev >= 0
                j0 = np.maximum(prev, 0)
                ref_theta = np.where(has, tm[j0], ref[0])
                ref_index = np.where(has, start_index + j0, ref[1])
                ref_t = np.where(has, t[j0], ref[2])
                elapsed = (start_index + idx[pos:] - ref_index) * T
                with np.errstate(invalid="ignore"):
                    elapsed = np.where(t[pos:] - ref_t > elapsed, t[pos:] - ref_t, elapsed)
                    jump = np.abs(tm[pos:] - ref_theta) > rate * elapsed + slack
                jump &= ok[pos:]
                hits = np.flatnonzero(jump)
                stop = pos + int(hits[0]) if hits.size else n
                valid = np.flatnonzero(ok[pos:stop])
                if valid.size:
                    j = pos + int(valid[-1])
                    self.motor_ref = (float(tm[j]), start_index + j, float(t[j]))
                if stop >= n:
                    break
                pos = stop
            # one at a time (the scalar rule) until a sample is within reach again
            k = pos
            while k < n:
                if ok[k]:
                    if self._motor_step(start_index + k, float(t[k]), float(tm[k])):
                        self.motor_ref = (float(tm[k]), start_index + k, float(t[k]))
                        break
                    ok[k] = False
                k += 1
            pos = k + 1

    def _note_flat_spans(self, start_index: int, flat: NDArray[np.bool_]) -> None:
        """Append the block's runs of flat-top samples to :attr:`flat_spans`."""
        edges = np.diff(np.concatenate(([0], flat.view(np.int8), [0])))
        starts = (np.flatnonzero(edges == 1) + start_index).tolist()
        ends = (np.flatnonzero(edges == -1) - 1 + start_index).tolist()
        spans = self.flat_spans
        for a, b in zip(starts, ends, strict=True):
            if spans and spans[-1][1] == a - 1:
                spans[-1][1] = b
            else:
                spans.append([a, b])

    def flat_top_between(self, first_index: int, last_index: int) -> bool:
        """Whether a sample from stream index ``first_index`` to ``last_index`` (both
        included) was on a flat top; forgets the spans that end before ``last_index``
        (call it with increasing ``last_index``, as events close)."""
        spans = self.flat_spans
        hit = any(a <= last_index and b >= first_index for a, b in spans)
        self.flat_spans = [span for span in spans if span[1] >= last_index]
        return hit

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
