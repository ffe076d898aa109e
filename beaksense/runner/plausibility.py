"""What a file's run checks, so that nothing is silent: its samples against the
configuration (:class:`PlausibilitySink`) and the pipeline's dropped samples
(:func:`contact_warnings`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError
from beaksense.estimation.conditioning import ANGLE_LIMIT_RAD, FLAT_TOP_SAMPLES, FlatTopDetector
from beaksense.estimation.pipeline import BatchPipeline, PipelineResult, StreamingPipeline
from beaksense.recording import Recording
from beaksense.runner.core import BaseSink

#: Largest relative difference allowed between a log's time step (the median of its
#: first :data:`PERIOD_PROBE` intervals) and ``[estimator] sample_period_s``: 5 %.
PERIOD_TOLERANCE = 0.05
PERIOD_PROBE = 2000


class PlausibilitySink(BaseSink):
    """Checks a file's samples against the configuration, so that nothing is silent.

    * the log's time step (median of the first :data:`PERIOD_PROBE` intervals) must be
      within :data:`PERIOD_TOLERANCE` of ``[estimator] sample_period_s``, else
      :class:`LogFormatError` with both numbers (checked as soon as the intervals are in);
    * samples beyond ``[gauges] range_nm``, angles beyond ±π rad and gauge readings on a
      flat top (:class:`~beaksense.estimation.conditioning.FlatTopDetector`, a clip
      inside the range) are counted (the pipeline flags them invalid), for
      :attr:`warnings`;
    * at :meth:`close`, a run where no sample was usable is a :class:`LogFormatError`.

    Parameters
    ----------
    cfg : SensorConfig
    source : str
        The file, for messages.
    """

    def __init__(self, cfg: SensorConfig, source: str) -> None:
        self.period_s = cfg.estimator.sample_period_s
        self.range_nm = cfg.gauges.range_nm
        self.cfg_source = cfg.source
        self.source = source
        self.n = self.usable = 0
        self.over_range = 0
        self.over_range_t = math.nan
        self.max_moment_nm = 0.0
        self.bad_angles = 0
        self.bad_angles_t = math.nan
        self.max_angle_rad = 0.0
        self.flat_top = FlatTopDetector()
        self.flat_samples = 0  # otherwise usable samples on a flat top
        self.flat_t = math.nan
        self._times: list[float] = []
        self._period_checked = False

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        t, g1, g2, tm, tl = sample[0], sample[1], sample[2], sample[3], sample[4]
        self.n += 1
        r, lim = self.range_nm, ANGLE_LIMIT_RAD
        ok = True
        m = max(abs(g1), abs(g2))
        if m > r:  # False for NaN
            ok = False
            self.over_range += 1
            if self.over_range == 1:
                self.over_range_t = t
            self.max_moment_nm = max(self.max_moment_nm, m)
        a = max(abs(tm), abs(tl))
        if a > lim:
            ok = False
            self.bad_angles += 1
            if self.bad_angles == 1:
                self.bad_angles_t = t
            self.max_angle_rad = max(self.max_angle_rad, a)
        if self.flat_top.step(g1, g2) and ok and m == m and a == a:
            ok = False
            self.flat_samples += 1
            if self.flat_samples == 1:
                self.flat_t = t
        if ok and m == m and a == a:
            self.usable += 1
        if not self._period_checked:
            self._times.append(t)
            if len(self._times) > PERIOD_PROBE:
                self._check_period()

    def on_block(self, block: Recording, result: PipelineResult) -> None:
        g = np.maximum(np.abs(block.gamma1), np.abs(block.gamma2))
        a = np.maximum(np.abs(block.theta_m), np.abs(block.theta_l))
        with np.errstate(invalid="ignore"):
            over = g > self.range_nm
            bad = a > ANGLE_LIMIT_RAD
            usable = ~over & ~bad & np.isfinite(g) & np.isfinite(a)
        flat = self.flat_top.step_arrays(block.gamma1, block.gamma2) & usable
        if flat.any():
            if not self.flat_samples:
                self.flat_t = float(block.t[np.flatnonzero(flat)[0]])
            self.flat_samples += int(flat.sum())
            usable &= ~flat
        self.n += len(block)
        self.usable += int(usable.sum())
        if over.any():
            if not self.over_range:
                self.over_range_t = float(block.t[np.flatnonzero(over)[0]])
            self.over_range += int(over.sum())
            self.max_moment_nm = max(self.max_moment_nm, float(g[over].max()))
        if bad.any():
            if not self.bad_angles:
                self.bad_angles_t = float(block.t[np.flatnonzero(bad)[0]])
            self.bad_angles += int(bad.sum())
            self.max_angle_rad = max(self.max_angle_rad, float(a[bad].max()))
        if not self._period_checked:
            self._times.extend(block.t[: PERIOD_PROBE + 1 - len(self._times)].tolist())
            if len(self._times) > PERIOD_PROBE:
                self._check_period()

    def _check_period(self) -> None:
        self._period_checked = True
        t = np.asarray(self._times, dtype=float)
        self._times = []
        t = t[np.isfinite(t)]
        if t.size < 3:
            return
        # the median by a sort (np.median would import numpy.ma: ≈ 50 ms of start-up)
        d = np.sort(np.diff(t))
        m = d.size // 2
        step = float(d[m]) if d.size % 2 else float((d[m - 1] + d[m]) / 2.0)
        rel = step / self.period_s - 1.0
        if abs(rel) > PERIOD_TOLERANCE:
            raise LogFormatError(
                f"{self.source}: the log's time step is {step:.6g} s (median of its first "
                f"{t.size - 1} intervals) but [estimator] sample_period_s = {self.period_s:g} s "
                f"in {self.cfg_source}: {rel:+.1%}, beyond the {PERIOD_TOLERANCE:.0%} "
                "tolerance; use the sensor's config or set sample_period_s to the log's step"
            )

    def close(self) -> None:
        if not self._period_checked:
            self._check_period()
        if self.n and not self.usable:
            raise LogFormatError(f"{self.source}: no usable sample among {self.n}: {self.why()}")

    def why(self) -> str:
        """Why samples were not usable, in words."""
        parts = []
        nan = self.n - self.usable - self.over_range - self.bad_angles - self.flat_samples
        if nan > 0:
            parts.append("readings NaN or missing")
        if self.over_range:
            parts.append(f"moments beyond [gauges] range_nm = {self.range_nm:g} N·m")
        if self.bad_angles:
            parts.append("angles beyond ±π rad (in degrees? the log wants radians)")
        if self.flat_samples:
            parts.append("gauges on a flat top (saturated inside the range)")
        return "; ".join(parts) or "none"

    @property
    def warnings(self) -> list[str]:
        """One line per kind of flagged sample."""
        out = []
        if self.over_range:
            out.append(
                f"{self.source}: {self.over_range} sample(s) beyond [gauges] range_nm = "
                f"{self.range_nm:g} N·m (first at t = {self.over_range_t:.6g} s, largest "
                f"|Γ| = {self.max_moment_nm:.3g} N·m): flagged invalid, never impacts"
            )
        if self.bad_angles:
            out.append(
                f"{self.source}: {self.bad_angles} sample(s) with |θm| or |θl| beyond π rad "
                f"(first at t = {self.bad_angles_t:.6g} s, largest {self.max_angle_rad:.4g}): "
                "flagged invalid; are the angles in degrees? The log wants radians"
            )
        if self.flat_samples:
            ft = self.flat_top
            gauges = " and ".join(f"gauge {i}" for i, c in ((1, ft.count1), (2, ft.count2)) if c)
            out.append(
                f"{self.source}: {self.flat_samples} sample(s) with {gauges} on a flat top "
                f"inside [gauges] range_nm = {self.range_nm:g} N·m (a reading repeated bit "
                f"for bit for {FLAT_TOP_SAMPLES}+ samples at its extreme while the other "
                f"gauge moved; first at t = {self.flat_t:.6g} s): an amplifier saturating? "
                "Flagged invalid; an event during one keeps no estimate"
            )
        return out


def contact_warnings(pipeline: StreamingPipeline | BatchPipeline, source: str) -> list[str]:
    """A line when samples of held contacts were dropped as wild, and one when motor
    angles jumped farther than the servo moves (both methods)."""
    p = getattr(pipeline, "_stepper", pipeline)  # (the batch driver steps a streaming one)
    out: list[str] = []
    n = getattr(p, "contact_wild_samples", 0)
    if n:
        out.append(
            f"{source}: {n} sample(s) of a held contact dropped as wild "
            f"({p.inconsistent_samples} of them with moments no load on the beam gives): a "
            "one-sample jump beyond what the beam's modes allow, back at the next sample; "
            "flagged non_finite_input, never an event or part of one"
        )
    c = p.conditioner
    if c.motor_jumps:
        lasting = (
            f" ({c.motor_faults} jump(s) lasted: invalid until the angle is back within the "
            "servo's reach; an angle in degrees, an encoder re-zeroed?)"
            if c.motor_faults
            else ""
        )
        out.append(
            f"{source}: {c.motor_jumps} sample(s) with the motor angle farther from the last "
            f"valid one than the servo moves ([control] max_rate_rad_s = {c.max_rate_rad_s:g} "
            f"rad/s): a wild encoder reading{lasting}; flagged non_finite_input, never an "
            "event or part of one"
        )
    return out
