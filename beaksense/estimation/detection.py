"""Impact detection on the free-motion residue r = Γ1 − Γ1^p: fixed or self-calibrating.

The detector sees one residue per sample (the pipeline's free phase, after the online
gauge-offset estimate is subtracted, so r is zero-mean in free motion) and says whether
the sample is the impact.

Methods
-------
``"fixed"``
    The paper's rule (IV-A): impact at the first valid sample with |r| > γ, γ constant
    (``threshold_nm``).
``"adaptive"``
    Three tests on linear statistics x of the residue, each against a threshold that
    follows the statistic's own recent magnitude; the impact is the first valid sample
    where any fires. Each test is |x_k| > γ_k = min(ceiling, floor + c · E_k) with the
    peak envelope E_k = max(λ E_{k−1}, |x_{k−D}|), λ = exp(−T/τ): E forgets with time
    constant τ and sees the statistic D samples late, so the first D samples of an impact
    cannot raise the threshold they are compared with.

    * level: x = r. It catches the jump of the residue at impact (6–13 mN·m within
      2 samples at 1 rad/s).
    * jump: x = r_k − r_{k−1}. A noise peak just before contact raises the level test's
      threshold for ~τ; the one-sample jump of an impact still stands out.
    * average: x = the moving average of r over one period of the beam's first free mode
      (W samples, ≈ 92 ms). It removes the ringing at that mode and keeps a contact's
      one-signed, growing residue: it catches slow contacts whose jump hides in the noise.

Why these statistics (measurements in ``benchmarks/false-alarms.md``): in free motion the
residue is (i) model error, mostly a lightly damped ringing at the first mode
(≈ 68 rad/s, ζ ≈ 1 %) excited by beak and attitude accelerations, up to ≈ 15 mN·m with
20 rad/s² moves, plus a smooth part; (ii) sensor noise seen through the model: each
encoder count (2.1 mrad) makes the model's own mode ring by ±1.5 mN·m, so with the
``typical`` sensors the residue has ≈ 1 mN·m RMS and ±3 mN·m peaks in motion, correlated
over several samples. Both change amplitude over a ringing period or more, so their recent
peak bounds the next samples, and the ringing averages out over one period. Thresholds
from a running mean of |x| (EWMA) instead of its peak did about as well in the first
sweeps; the peak is kept because it bounds the next samples directly. Innovations w.r.t.
short linear predictions (second differences, a resonator at the first mode) alone
separated impacts from free motion less well, since every encoder count is an innovation
as large as the onset of a tip impact; a CUSUM on |r| − κ with κ from the envelope gave
no shorter delays at the same margin.

At :meth:`ImpactDetector.reset` (start of a free segment, re-arm after a release) the
envelopes start so that the level and jump thresholds equal the fixed γ and the average's
``average_initial_threshold_nm``, and relax with τ: right after a re-arm the beam may still
ring from the release. ``ceiling_nm`` bounds every threshold, so a contact whose residue
keeps growing is detected at the latest when it passes it.

Invalid samples (``ok`` False, or a non-finite residue) never trigger and leave the state
untouched: the statistics run over the valid samples only.

Drivers: :meth:`ImpactDetector.step` takes one sample (plain floats, no NumPy);
:meth:`ImpactDetector.first_impact` is its array twin over a block, continuing from and
advancing the same state, so blocks give the same impact index as stepping each sample
(thresholds agree to rounding).

Configuration keys the pipeline would read (``[estimator]``; absent keys take the module
defaults):

* ``impact_method`` — ``"adaptive"`` or ``"fixed"``;
* ``impact_threshold_nm`` [N·m] — γ of the fixed method, and the adaptive level and jump
  thresholds right after a reset (existing key);
* ``impact_floor_nm`` [N·m], ``impact_scale_factor`` [1], ``impact_envelope_decay_s`` [s],
  ``impact_envelope_delay_s`` [s] — the level test's floor, c, τ and D·T;
* ``impact_jump_floor_nm`` [N·m], ``impact_jump_scale_factor`` [1],
  ``impact_jump_decay_s`` [s], ``impact_jump_delay_s`` [s] — the same for the jump test;
* ``impact_average_window_s`` [s] — the average test's averaging window (default: one period
  of the first free mode of the configured beam);
* ``impact_average_floor_nm`` [N·m], ``impact_average_scale_factor`` [1],
  ``impact_average_decay_s`` [s], ``impact_average_delay_s`` [s],
  ``impact_average_initial_threshold_nm`` [N·m] — the average test's floor, c, τ, D·T and
  threshold right after a reset;
* ``impact_ceiling_nm`` [N·m] — largest adaptive threshold of any test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.errors import ModelError

METHODS: tuple[str, ...] = ("adaptive", "fixed")

#: Default method.
DEFAULT_METHOD = "adaptive"
#: Fixed threshold γ [N·m] when none is given (the configuration's default).
DEFAULT_THRESHOLD_NM = 0.01
#: Sample period T [s] when none is given.
DEFAULT_SAMPLE_PERIOD_S = 0.005
#: Level test: floor [N·m], the threshold of a noise-free residue at rest.
DEFAULT_FLOOR_NM = 2.5e-3
#: Level test: c, an impact is a residue this many times its recent peak (plus the floor).
DEFAULT_SCALE_FACTOR = 2.2
#: Level test: τ [s], how fast the envelope forgets a past peak.
DEFAULT_ENVELOPE_DECAY_S = 0.5
#: Level test: D·T [s], the envelope sees the residue this late.
DEFAULT_ENVELOPE_DELAY_S = 0.010
#: Jump test: floor [N·m].
DEFAULT_JUMP_FLOOR_NM = 3.5e-3
#: Jump test: c.
DEFAULT_JUMP_SCALE_FACTOR = 0.8
#: Jump test: τ [s].
DEFAULT_JUMP_DECAY_S = 0.25
#: Jump test: D·T [s].
DEFAULT_JUMP_DELAY_S = 0.010
#: Average test: window [s], one period 2π/ω1 of the prototype's first free mode.
DEFAULT_AVERAGE_WINDOW_S = 0.092
#: Average test: floor [N·m].
DEFAULT_AVERAGE_FLOOR_NM = 1.0e-3
#: Average test: c.
DEFAULT_AVERAGE_SCALE_FACTOR = 5.3
#: Average test: τ [s].
DEFAULT_AVERAGE_DECAY_S = 1.0
#: Average test: D·T [s].
DEFAULT_AVERAGE_DELAY_S = 0.050
#: Average test: threshold right after a reset [N·m].
DEFAULT_AVERAGE_INITIAL_THRESHOLD_NM = 6.0e-3
#: Largest adaptive threshold of any test [N·m].
DEFAULT_CEILING_NM = 0.03

#: Valid samples the array twin works on at a time (any value gives the same results).
_PIECE = 4096
_INF = math.inf
_NAN = math.nan


@dataclass(frozen=True)
class DetectorSettings:
    """Settings of :class:`ImpactDetector` (see the module docstring for the tests).

    Attributes
    ----------
    method : str
        ``"adaptive"`` or ``"fixed"``.
    threshold_nm : float
        γ of the fixed method [N·m]; also the adaptive level and jump thresholds right
        after a reset unless ``initial_threshold_nm`` is given.
    sample_period_s : float
        T [s].
    floor_nm, scale_factor, envelope_decay_s, envelope_delay_s : float
        Level test: floor [N·m], c [1], τ [s] and delay [s] (rounded to whole samples,
        at least 1).
    jump_floor_nm, jump_scale_factor, jump_decay_s, jump_delay_s : float
        Jump test: the same.
    average_window_s : float
        Average test: window [s] (rounded to whole samples, at least 1).
    average_floor_nm, average_scale_factor, average_decay_s, average_delay_s : float
        Average test: floor [N·m], c [1], τ [s] and delay [s].
    average_initial_threshold_nm : float
        Average threshold right after a reset [N·m].
    ceiling_nm : float
        Largest adaptive threshold [N·m] (``inf`` turns it off).
    initial_threshold_nm : float or None
        Level and jump thresholds right after a reset [N·m]; ``None`` = ``threshold_nm``.
    """

    method: str = DEFAULT_METHOD
    threshold_nm: float = DEFAULT_THRESHOLD_NM
    sample_period_s: float = DEFAULT_SAMPLE_PERIOD_S
    floor_nm: float = DEFAULT_FLOOR_NM
    scale_factor: float = DEFAULT_SCALE_FACTOR
    envelope_decay_s: float = DEFAULT_ENVELOPE_DECAY_S
    envelope_delay_s: float = DEFAULT_ENVELOPE_DELAY_S
    jump_floor_nm: float = DEFAULT_JUMP_FLOOR_NM
    jump_scale_factor: float = DEFAULT_JUMP_SCALE_FACTOR
    jump_decay_s: float = DEFAULT_JUMP_DECAY_S
    jump_delay_s: float = DEFAULT_JUMP_DELAY_S
    average_window_s: float = DEFAULT_AVERAGE_WINDOW_S
    average_floor_nm: float = DEFAULT_AVERAGE_FLOOR_NM
    average_scale_factor: float = DEFAULT_AVERAGE_SCALE_FACTOR
    average_decay_s: float = DEFAULT_AVERAGE_DECAY_S
    average_delay_s: float = DEFAULT_AVERAGE_DELAY_S
    average_initial_threshold_nm: float = DEFAULT_AVERAGE_INITIAL_THRESHOLD_NM
    ceiling_nm: float = DEFAULT_CEILING_NM
    initial_threshold_nm: float | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ModelError(f"impact method {self.method!r} must be one of {METHODS}")
        positive = (
            "threshold_nm",
            "sample_period_s",
            "scale_factor",
            "envelope_decay_s",
            "jump_scale_factor",
            "jump_decay_s",
            "average_window_s",
            "average_scale_factor",
            "average_decay_s",
            "average_initial_threshold_nm",
        )
        for name in positive:
            value = getattr(self, name)
            if name == "threshold_nm" and self.method == "fixed" and value >= 0.0:
                continue  # the fixed rule takes any γ ≥ 0 (∞: it never fires)
            if not (value > 0 and math.isfinite(value)):
                raise ModelError(f"DetectorSettings.{name} = {value!r} must be finite and > 0")
        non_negative = (
            "floor_nm",
            "envelope_delay_s",
            "jump_floor_nm",
            "jump_delay_s",
            "average_floor_nm",
            "average_delay_s",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ModelError(f"DetectorSettings.{name} = {value!r} must be finite and >= 0")
        if not self.ceiling_nm > max(self.floor_nm, self.jump_floor_nm, self.average_floor_nm):
            raise ModelError("DetectorSettings.ceiling_nm must exceed every floor")
        init = self.initial_threshold_nm
        if init is not None and not (init > 0 and math.isfinite(init)):
            raise ModelError(f"DetectorSettings.initial_threshold_nm = {init!r} must be > 0")

    @classmethod
    def from_config(cls, cfg: Any, **overrides: Any) -> DetectorSettings:
        """Settings from ``cfg.estimator``; keys it lacks take the module defaults.

        ``impact_threshold_nm`` and ``sample_period_s`` exist today; the other keys of the
        module docstring are read when present. Without ``impact_average_window_s`` the
        window is one period 2π/ω1 of the configured beam's first free mode.
        ``overrides`` replace fields (e.g. ``method="fixed"``).
        """
        est = cfg.estimator

        def key(name: str, default: Any) -> Any:
            return getattr(est, name, default)

        window = key("impact_average_window_s", None)
        if window is None:
            from beaksense.model.modes import free_cantilever_frequencies

            window = 2.0 * math.pi / float(free_cantilever_frequencies(cfg, 1)[0])
        values: dict[str, Any] = {
            "method": key("impact_method", DEFAULT_METHOD),
            "threshold_nm": float(est.impact_threshold_nm),
            "sample_period_s": float(est.sample_period_s),
            "average_window_s": float(window),
        }
        numbers = {
            "floor_nm": ("impact_floor_nm", DEFAULT_FLOOR_NM),
            "scale_factor": ("impact_scale_factor", DEFAULT_SCALE_FACTOR),
            "envelope_decay_s": ("impact_envelope_decay_s", DEFAULT_ENVELOPE_DECAY_S),
            "envelope_delay_s": ("impact_envelope_delay_s", DEFAULT_ENVELOPE_DELAY_S),
            "jump_floor_nm": ("impact_jump_floor_nm", DEFAULT_JUMP_FLOOR_NM),
            "jump_scale_factor": ("impact_jump_scale_factor", DEFAULT_JUMP_SCALE_FACTOR),
            "jump_decay_s": ("impact_jump_decay_s", DEFAULT_JUMP_DECAY_S),
            "jump_delay_s": ("impact_jump_delay_s", DEFAULT_JUMP_DELAY_S),
            "average_floor_nm": ("impact_average_floor_nm", DEFAULT_AVERAGE_FLOOR_NM),
            "average_scale_factor": (
                "impact_average_scale_factor",
                DEFAULT_AVERAGE_SCALE_FACTOR,
            ),
            "average_decay_s": ("impact_average_decay_s", DEFAULT_AVERAGE_DECAY_S),
            "average_delay_s": ("impact_average_delay_s", DEFAULT_AVERAGE_DELAY_S),
            "average_initial_threshold_nm": (
                "impact_average_initial_threshold_nm",
                DEFAULT_AVERAGE_INITIAL_THRESHOLD_NM,
            ),
            "ceiling_nm": ("impact_ceiling_nm", DEFAULT_CEILING_NM),
        }
        for field_name, (config_key, default) in numbers.items():
            values[field_name] = float(key(config_key, default))
        values.update(overrides)
        return cls(**values)

    def _samples(self, seconds: float) -> int:
        return max(1, round(seconds / self.sample_period_s))

    @property
    def delay_samples(self) -> int:
        """D of the level test [samples]."""
        return self._samples(self.envelope_delay_s)

    @property
    def jump_delay_samples(self) -> int:
        """D of the jump test [samples]."""
        return self._samples(self.jump_delay_s)

    @property
    def average_delay_samples(self) -> int:
        """D of the average test [samples]."""
        return self._samples(self.average_delay_s)

    @property
    def window_samples(self) -> int:
        """W, the average test's window [samples]."""
        return self._samples(self.average_window_s)


@dataclass
class DetectionTrace:
    """Per-sample statistics of a block (:meth:`ImpactDetector.first_impact`).

    Each array has the block's length; an invalid sample holds the values in force (those
    of the last valid sample, or of the state before the block), and samples after the
    impact hold ``nan``. For the fixed method only ``threshold_nm`` is filled.

    Attributes
    ----------
    threshold_nm : ndarray
        Level threshold γ_k [N·m] (|r_k| is compared with it).
    jump_nm, jump_threshold_nm : ndarray
        r_k − r_{k−1} and its threshold [N·m].
    average_nm, average_threshold_nm : ndarray
        Moving average m_k of r and its threshold [N·m].
    """

    threshold_nm: NDArray[np.float64]
    jump_nm: NDArray[np.float64]
    jump_threshold_nm: NDArray[np.float64]
    average_nm: NDArray[np.float64]
    average_threshold_nm: NDArray[np.float64]


#: Names of the per-sample attributes that :class:`DetectionTrace` records, in its order.
_TRACED = ("threshold_nm", "jump_nm", "jump_threshold_nm", "average_nm", "average_threshold_nm")


class ImpactDetector:
    """Impact detector on the residue stream; scalar step and array twin share one state.

    After each call the attributes describe the last valid sample (after a reset: the
    thresholds the first sample will meet), for logging: ``threshold_nm`` (level threshold
    γ_k [N·m]) and ``statistic`` (its envelope E_k [N·m]); ``jump_nm``,
    ``jump_threshold_nm``, ``jump_statistic``; ``average_nm``, ``average_threshold_nm``,
    ``average_statistic``. For the fixed method ``threshold_nm`` is γ and the others are
    ``nan``.

    Parameters
    ----------
    settings : DetectorSettings, optional
        Default: :class:`DetectorSettings` ().
    """

    __slots__ = (
        "_average",
        "_ceil",
        "_inv_w",
        "_jline",
        "_jpos",
        "_jump",
        "_level",
        "_line",
        "_mline",
        "_mpos",
        "_pos",
        "_prev",
        "_sum",
        "_win",
        "_window",
        "_wpos",
        "adaptive",
        "average_nm",
        "average_statistic",
        "average_threshold_nm",
        "jump_nm",
        "jump_statistic",
        "jump_threshold_nm",
        "settings",
        "statistic",
        "threshold_nm",
    )

    def __init__(self, settings: DetectorSettings | None = None) -> None:
        self.settings = s = settings or DetectorSettings()
        self.adaptive = s.method == "adaptive"
        T = s.sample_period_s
        # (floor, c, λ, D) of each test
        self._level = (
            s.floor_nm,
            s.scale_factor,
            math.exp(-T / s.envelope_decay_s),
            s.delay_samples,
        )
        self._jump = (
            s.jump_floor_nm,
            s.jump_scale_factor,
            math.exp(-T / s.jump_decay_s),
            s.jump_delay_samples,
        )
        self._average = (
            s.average_floor_nm,
            s.average_scale_factor,
            math.exp(-T / s.average_decay_s),
            s.average_delay_samples,
        )
        self._ceil = s.ceiling_nm
        self._window = s.window_samples
        self._inv_w = 1.0 / self._window
        self.reset()

    def reset(self) -> None:
        """Start of a free segment: forget the residue's history (re-arm)."""
        s = self.settings
        self._line, self._jline, self._mline, self._win = [], [], [], []
        self._pos = self._jpos = self._mpos = self._wpos = 0
        self._sum = 0.0
        self._prev = _NAN  # r of the last valid sample (none yet)
        self.jump_nm = self.average_nm = _NAN
        if not self.adaptive:
            self.threshold_nm = s.threshold_nm
            self.statistic = self.jump_statistic = self.average_statistic = _NAN
            self.jump_threshold_nm = self.average_threshold_nm = _NAN
            return
        start = s.threshold_nm if s.initial_threshold_nm is None else s.initial_threshold_nm

        def envelope_before(test: tuple[float, float, float, int], threshold: float) -> float:
            # the envelope one sample before the first, which meets exactly ``threshold``
            floor, c, lam, _ = test
            threshold = min(self._ceil, max(floor, threshold))
            return (threshold - floor) / (c * lam)

        self.threshold_nm = min(self._ceil, max(s.floor_nm, start))
        self.jump_threshold_nm = min(self._ceil, max(s.jump_floor_nm, start))
        self.average_threshold_nm = min(
            self._ceil, max(s.average_floor_nm, s.average_initial_threshold_nm)
        )
        self.statistic = envelope_before(self._level, start)
        self.jump_statistic = envelope_before(self._jump, start)
        self.average_statistic = envelope_before(self._average, s.average_initial_threshold_nm)
        self._line = [0.0] * self._level[3]  # |r| of the last D valid samples (a ring)
        self._jline = [0.0] * self._jump[3]  # |jump| of the last D_j valid samples
        self._mline = [0.0] * self._average[3]  # |m| of the last D_m valid samples
        self._win = [0.0] * self._window  # r of the last W valid samples

    def step(self, residue_nm: float, ok: bool = True) -> bool:
        """One sample: True if it is the impact. Invalid samples never are and change nothing.

        Parameters
        ----------
        residue_nm : float
            r = Γ1 − Γ1^p [N·m].
        ok : bool
            The sample is valid.
        """
        if not ok or not -_INF < residue_nm < _INF:
            return False
        r = residue_nm
        a = r if r >= 0.0 else -r
        if not self.adaptive:
            return a > self.threshold_nm
        ceil = self._ceil
        # The three tests share one shape (delay line, decaying peak envelope, threshold)
        # and are written out in line on purpose: a helper call per test would double the
        # per-sample cost in CPython. first_impact is their vectorised twin.
        # level test: |r| against its delayed peak envelope
        floor, c, lam, d = self._level
        line, p = self._line, self._pos
        old = line[p]
        line[p] = a
        p += 1
        self._pos = 0 if p == d else p
        env = self.statistic * lam
        if old > env:
            env = old
        self.statistic = env
        thr = floor + c * env
        if thr > ceil:
            thr = ceil
        self.threshold_nm = thr
        hit = a > thr
        # jump test: the same on r_k − r_{k−1} (nan on the first sample: never fires)
        x = r - self._prev
        self._prev = r
        self.jump_nm = x
        if x < 0.0:
            x = -x
        floor, c, lam, d = self._jump
        line, p = self._jline, self._jpos
        old = line[p]
        line[p] = x
        p += 1
        self._jpos = 0 if p == d else p
        env = self.jump_statistic * lam
        if old > env:
            env = old
        self.jump_statistic = env
        thr = floor + c * env
        if thr > ceil:
            thr = ceil
        self.jump_threshold_nm = thr
        if x > thr:
            hit = True
        # average test: the same on the moving average over W samples
        win, q = self._win, self._wpos
        total = self._sum + r - win[q]
        win[q] = r
        q += 1
        self._wpos = 0 if q == self._window else q
        self._sum = total
        x = total * self._inv_w
        self.average_nm = x
        if x < 0.0:
            x = -x
        floor, c, lam, d = self._average
        line, p = self._mline, self._mpos
        old = line[p]
        line[p] = x
        p += 1
        self._mpos = 0 if p == d else p
        env = self.average_statistic * lam
        if old > env:
            env = old
        self.average_statistic = env
        thr = floor + c * env
        if thr > ceil:
            thr = ceil
        self.average_threshold_nm = thr
        return hit or x > thr

    def first_impact(
        self, residues_nm: ArrayLike, ok: ArrayLike | None = None, *, trace: bool = False
    ) -> int | tuple[int, DetectionTrace]:
        """Array twin of :meth:`step`: the index of the first impact in a block, or ``len``.

        The state advances to the end of the block, or through the impact sample (as if
        each sample up to it had been stepped), so consecutive blocks equal stepping.

        Parameters
        ----------
        residues_nm : array_like
            r of consecutive samples [N·m].
        ok : array_like of bool, optional
            Validity of each sample (default: all valid); non-finite residues count as
            invalid.
        trace : bool
            Also return the per-sample statistics (:class:`DetectionTrace`).

        Returns
        -------
        int or (int, DetectionTrace)
        """
        r = np.asarray(residues_nm, dtype=float)
        n = r.size
        valid = np.isfinite(r)
        if ok is not None:
            valid &= np.asarray(ok, dtype=bool)
        idx = np.flatnonzero(valid)
        before = [getattr(self, name) for name in _TRACED]
        hit, done = n, idx.size
        parts: list[tuple[NDArray[np.float64], ...]] = []
        for lo in range(0, idx.size, _PIECE):
            sel = idx[lo : lo + _PIECE]
            j, cols = self._piece(r[sel])
            if trace:
                parts.append(tuple(col[: j + 1] for col in cols))
            if j < sel.size:
                hit, done = int(sel[j]), lo + j + 1
                break
        if not trace:
            return hit
        end = n if hit == n else hit + 1
        # for each sample, the last valid sample at or before it (−1: none in the block)
        pos = np.searchsorted(idx[:done], np.arange(end), side="right") - 1
        arrays = []
        for c, prior in enumerate(before):
            out = np.full(n, np.nan)
            if done:
                col = np.concatenate([part[c] for part in parts])
                out[:end] = np.where(pos >= 0, col[np.maximum(pos, 0)], prior)
            else:
                out[:end] = prior
            arrays.append(out)
        return hit, DetectionTrace(*arrays)

    def _piece(self, r: NDArray[np.float64]) -> tuple[int, tuple[NDArray[np.float64], ...]]:
        """Residues of consecutive valid samples: (first hit or len, traced columns)."""
        m = r.size
        a = np.abs(r)
        if not self.adaptive:
            thr = np.full(m, self.threshold_nm)
            over = a > thr
            j = int(over.argmax())
            nan = np.full(m, np.nan)
            return (j if over[j] else m), (thr, nan, nan, nan, nan)
        ceil = self._ceil
        level = _Test(self._level, self._line, self._pos, self.statistic, a, ceil)
        jumps = np.diff(r, prepend=self._prev)
        jump = _Test(self._jump, self._jline, self._jpos, self.jump_statistic, np.abs(jumps), ceil)
        # moving average: window sums from the ring (oldest first) and the block
        w = self._window
        ext = np.concatenate((self._win[self._wpos :] + self._win[: self._wpos], r))
        csum = np.cumsum(ext)
        avg = csum[w:] - csum[:m]  # the sum of ext[i + 1 .. i + W]
        avg *= self._inv_w
        average = _Test(
            self._average, self._mline, self._mpos, self.average_statistic, np.abs(avg), ceil
        )
        with np.errstate(invalid="ignore"):
            over = (a > level.thr) | (jump.x > jump.thr) | (average.x > average.thr)
        j = int(over.argmax())
        j = j if over[j] else m
        last = min(j, m - 1)  # the state goes through the impact sample
        self.statistic, self.threshold_nm, self._line = level.state(last)
        self.jump_statistic, self.jump_threshold_nm, self._jline = jump.state(last)
        self.average_statistic, self.average_threshold_nm, self._mline = average.state(last)
        self._pos = self._jpos = self._mpos = 0
        self._prev = float(r[last])
        self.jump_nm = float(jumps[last])
        self.average_nm = float(avg[last])
        self._win, self._wpos = ext[last + 1 : last + 1 + w].tolist(), 0
        self._sum = math.fsum(self._win)
        return j, (level.thr, jumps, jump.thr, avg, average.thr)


class _Test:
    """One test of a block in the array twin: |x| against its delayed peak envelope.

    E_i = max(λ E_{i−1}, src_i) from E_{−1} = ``previous``, with src the ring (the |x| of
    the D samples before the block, oldest first) followed by the block's |x|. Closed form
    E_i = max(λ^(i+1) E_{−1}, max_{j≤i} λ^(i−j) src_j), the running maximum taken in the
    log domain (a piece is at most a few thousand samples, so the exponents stay small).
    ``fmax`` skips the ``nan`` of a first jump.
    """

    __slots__ = ("d", "env", "src", "thr", "x")

    def __init__(
        self,
        test: tuple[float, float, float, int],
        ring: list[float],
        pos: int,
        previous: float,
        x: NDArray[np.float64],
        ceil: float,
    ) -> None:
        floor, c, lam, self.d = test
        m = x.size
        self.x = x
        self.src = np.concatenate((ring[pos:] + ring[:pos], x))
        i = np.arange(m)
        loglam = math.log(lam)
        with np.errstate(divide="ignore", invalid="ignore"):
            logs = np.log(self.src[:m]) - i * loglam
            env = np.exp(np.fmax.accumulate(logs) + i * loglam)
        self.env = np.fmax(env, previous * np.exp((i + 1) * loglam))
        self.thr = np.minimum(floor + c * self.env, ceil)

    def state(self, last: int) -> tuple[float, float, list[float]]:
        """(E, γ, ring) after sample ``last`` of the block."""
        ring = self.src[last + 1 : last + 1 + self.d].tolist()
        return float(self.env[last]), float(self.thr[last]), ring


def impact_index(
    residues_nm: ArrayLike,
    ok: ArrayLike | None = None,
    settings: DetectorSettings | None = None,
) -> int:
    """First impact of a free segment that starts at sample 0 (a fresh detector)."""
    return int(ImpactDetector(settings).first_impact(residues_nm, ok))  # type: ignore[arg-type]


__all__ = [
    "DEFAULT_AVERAGE_DECAY_S",
    "DEFAULT_AVERAGE_DELAY_S",
    "DEFAULT_AVERAGE_FLOOR_NM",
    "DEFAULT_AVERAGE_INITIAL_THRESHOLD_NM",
    "DEFAULT_AVERAGE_SCALE_FACTOR",
    "DEFAULT_AVERAGE_WINDOW_S",
    "DEFAULT_CEILING_NM",
    "DEFAULT_ENVELOPE_DECAY_S",
    "DEFAULT_ENVELOPE_DELAY_S",
    "DEFAULT_FLOOR_NM",
    "DEFAULT_JUMP_DECAY_S",
    "DEFAULT_JUMP_DELAY_S",
    "DEFAULT_JUMP_FLOOR_NM",
    "DEFAULT_JUMP_SCALE_FACTOR",
    "DEFAULT_METHOD",
    "DEFAULT_SAMPLE_PERIOD_S",
    "DEFAULT_SCALE_FACTOR",
    "DEFAULT_THRESHOLD_NM",
    "METHODS",
    "DetectionTrace",
    "DetectorSettings",
    "ImpactDetector",
    "impact_index",
]
