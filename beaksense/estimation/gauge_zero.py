"""The auto-zero: online gauge offsets and noise level from the free-motion residues.

:class:`GaugeZero` learns the offsets that the tracking estimator
(:class:`~beaksense.estimation.tracking.ContactTracker`) removes and the noise level σ_M
that is its prior; :func:`window_noise_std` is the same noise level over one run of
readings (the paper method's noise floor). Plain Python floats, O(1) state per sample.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

_NAN = math.nan


class GaugeZero:
    """Online gauge offsets and noise level from the free-motion residues (auto-zero).

    In free motion the gauges should read the free-motion model's moments Γ1^p and Γ2^p;
    the residues r_i = Γ_i − Γ_i^p are then offset + noise (+ the model's error). The
    offsets b_i are running means of the residues, with weight max(1/n, T/τ) for the n-th
    free sample (a plain mean at first, an exponential memory of τ = ``offset_memory_s``
    later), each innovation clipped to ±:data:`CLIP_SIGMAS` times the innovations' own
    running RMS (at least σ_M) so that the model's rare large errors during fast moves do
    not drag the offsets. (Clipping at the gauge noise alone would clip the residue's other
    part — the IMU's noise through the free-motion model — and its asymmetric tails biased
    the offsets by ~0.1 σ_M.) The noise level σ_M is the running RMS of the readings'
    third differences (var(Δ³r) = 20σ² for white noise), averaged over both gauges.
    Nothing is updated outside free motion (the offsets are frozen during a contact) or on
    invalid samples.

    Parameters
    ----------
    sample_period_s : float
        T [s].
    memory_s : float
        τ [s]; 0 turns the offsets off (they stay 0; the noise level is still estimated).
    noise_std_nm : float
        A fixed noise level [N·m]; 0 estimates it online.
    """

    __slots__ = (
        "_history",
        "_innovation2",
        "_m",
        "_min_weight",
        "_n",
        "_noise2",
        "_pending",
        "_snapshots",
        "enabled",
        "fixed_noise_nm",
        "offset1_nm",
        "offset2_nm",
    )

    def __init__(
        self,
        sample_period_s: float,
        memory_s: float,
        noise_std_nm: float,
        rollback_s: float = 1.0,
    ) -> None:
        self.enabled = memory_s > 0.0
        self._min_weight = sample_period_s / memory_s if memory_s > 0.0 else 0.0
        self.fixed_noise_nm = noise_std_nm
        # the state after each of the last samples, for rollback (at least 2 samples)
        self._snapshots: deque[tuple[float, ...]] = deque(
            maxlen=max(2, round(rollback_s / sample_period_s))
        )
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new sensor)."""
        self.offset1_nm = self.offset2_nm = 0.0
        self._pending: deque[tuple[float, float, float, float]] = deque()
        self._history: deque[tuple[float, float]] = deque()
        self._snapshots.clear()
        self._n = self._m = 0.0
        self._noise2 = self._innovation2 = _NAN

    def restart(self) -> None:
        """A new free-motion segment: the waiting residues are dropped (they held the
        contact) and the next one has no predecessor."""
        self._pending.clear()
        self._history.clear()
        self._snapshots.clear()

    def seed(self, residue1_nm: float, residue2_nm: float) -> None:
        """Start the offsets at one sample's residues (the gauges against the free-motion
        model at rest), if none has been learned yet: a first estimate with one sample's
        noise, refined by :meth:`step`."""
        if self._n == 0.0 and self.enabled:
            self.offset1_nm, self.offset2_nm = residue1_nm, residue2_nm

    def rollback(self, samples: int) -> None:
        """Return the estimates to what they were ``samples`` free samples ago (at most
        ``rollback_s`` back): the impact detector's change point. The samples since — the
        onset of a contact, slow enough to pass the delay of :data:`DELAY_SAMPLES` — never
        reach the offsets the contact is then estimated with."""
        snaps = self._snapshots
        if not snaps:
            return
        k = min(max(samples, 0), len(snaps) - 1)
        (
            self.offset1_nm,
            self.offset2_nm,
            self._n,
            self._m,
            self._noise2,
            self._innovation2,
        ) = snaps[-1 - k]
        self._pending.clear()
        snaps.clear()

    @property
    def noise_std_nm(self) -> float:
        """σ_M [N·m]: the fixed level, the online estimate, or :data:`DEFAULT_NOISE_NM`."""
        if self.fixed_noise_nm > 0.0:
            return self.fixed_noise_nm
        n2 = self._noise2
        return math.sqrt(n2) if n2 == n2 else DEFAULT_NOISE_NM

    @property
    def offset_std_nm(self) -> float:
        """1σ of each offset estimate [N·m]: σ_M √w, w = max(1/n, T/(2τ)) the variance
        factor of the running mean (0 with auto-zero off)."""
        if not self.enabled:
            return 0.0
        n = self._n
        w = 1.0 / n if n > 0.0 else 1.0
        floor = 0.5 * self._min_weight
        return self.noise_std_nm * math.sqrt(w if w > floor else floor)

    def step(
        self, residue1_nm: float, residue2_nm: float, gamma1_nm: float, gamma2_nm: float
    ) -> None:
        """Take one valid free-motion sample: the residues Γ_i − Γ_i^p and the readings
        Γ_i [N·m].

        They enter the estimates :data:`DELAY_SAMPLES` samples later, if the segment is
        still free then: the samples between a first contact and its detection, whose
        residues already carry the contact, never reach the offsets.
        """
        pending = self._pending
        pending.append((residue1_nm, residue2_nm, gamma1_nm, gamma2_nm))
        if len(pending) > DELAY_SAMPLES:
            self._update(*pending.popleft())
        self._snapshots.append(
            (self.offset1_nm, self.offset2_nm, self._n, self._m, self._noise2, self._innovation2)
        )

    def _update(self, r1: float, r2: float, g1: float, g2: float) -> None:
        h = self._history  # the last three readings of each gauge, for Δ³
        h.append((g1, g2))
        self._n = n = self._n + 1.0
        w = running_weight(n, self._min_weight)
        if len(h) == 4:
            v = third_difference_noise2(h[0], h[1], h[2], h[3])
            h.popleft()
            n2 = self._noise2
            self._m += 1.0
            wn = running_weight(self._m, NOISE_MIN_WEIGHT)
            self._noise2 = v if n2 != n2 else n2 + wn * (v - n2)
        if self.enabled:
            level = self.noise_std_nm
            i2 = self._innovation2
            if i2 > level * level:  # (False for nan)
                level = math.sqrt(i2)
            clip = CLIP_SIGMAS * level
            e1 = r1 - self.offset1_nm
            e2 = r2 - self.offset2_nm
            if n > 1.0:
                e1 = clip if e1 > clip else (-clip if e1 < -clip else e1)
                e2 = clip if e2 > clip else (-clip if e2 < -clip else e2)
                # the innovations' mean square: noise and what the free-motion model misses
                v = 0.5 * (e1 * e1 + e2 * e2)
                i2 = self._innovation2
                wi = 1.0 / (n - 1.0)
                if wi < NOISE_MIN_WEIGHT:
                    wi = NOISE_MIN_WEIGHT
                self._innovation2 = v if i2 != i2 else i2 + wi * (v - i2)
            self.offset1_nm += w * e1
            self.offset2_nm += w * e2


def third_difference_noise2(
    a: tuple[float, float], b: tuple[float, float], c: tuple[float, float], d: tuple[float, float]
) -> float:
    """One sample's estimate of the gauges' noise variance σ_M² [N²·m²] from four
    consecutive readings (Γ1, Γ2) of both gauges: (Δ³Γ1² + Δ³Γ2²) / 40 (var(Δ³) = 20 σ²
    for white noise; a slow motion's moments barely reach the third difference)."""
    d1 = d[0] - 3.0 * c[0] + 3.0 * b[0] - a[0]
    d2 = d[1] - 3.0 * c[1] + 3.0 * b[1] - a[1]
    return (d1 * d1 + d2 * d2) / 40.0


def window_noise_std(readings: Sequence[tuple[float, float]]) -> float:
    """σ_M [N·m] of a run of consecutive valid readings (Γ1, Γ2): the RMS over the run of
    :func:`third_difference_noise2`, NaN with fewer than :data:`MIN_NOISE_DIFFERENCES`
    third differences (the paper method's noise floor, measured on the free samples
    before a contact)."""
    n = len(readings) - 3
    if n < MIN_NOISE_DIFFERENCES:
        return math.nan
    total = 0.0
    for j in range(n):
        total += third_difference_noise2(
            readings[j], readings[j + 1], readings[j + 2], readings[j + 3]
        )
    return math.sqrt(total / n)


def running_weight(count: float, min_weight: float) -> float:
    """Weight of the ``count``-th sample (from 1) in a running mean of :class:`GaugeZero`:
    max(1/count, ``min_weight``) — a plain mean at first, an exponential memory later (the
    offsets: ``min_weight`` = T / ``offset_memory_s``; the noise level:
    :data:`NOISE_MIN_WEIGHT`)."""
    w = 1.0 / count
    return w if w > min_weight else min_weight


#: Free-motion samples wait this long before they update the offsets and the noise level.
DELAY_SAMPLES = 8
#: Innovations of the offset estimate are clipped to this many noise levels.
CLIP_SIGMAS = 3.0
#: Noise level [N·m] assumed before any free-motion sample was seen.
DEFAULT_NOISE_NM = 5e-4
#: Smallest weight of a sample in the running noise level (a memory of 200 samples).
NOISE_MIN_WEIGHT = 1.0 / 200.0
#: :func:`window_noise_std` needs at least this many third differences.
MIN_NOISE_DIFFERENCES = 20
