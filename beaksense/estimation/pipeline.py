"""The real-time contact pipeline: filters, impact detector, estimator, event state machine.

State machine (one event per contact)::

    free ──|Γ1 − Γ1^p| > γ──▶ settling ──Δt1 = settle_s──▶ estimating
      ▲                                                       │ filtered F_c,e < release_force_n
      └────────────── rearm_s ──────────── released ◀─────────┘

* **free**: the free-motion model predicts Γ1^p (``beaksense.model.free_motion``); the
  impact instant t_c is the first valid sample with |Γ1^p − Γ1| > γ (paper IV-A).
* **settling**: the beam bounces on the object and rings at its contact frequencies; the
  detector is off, so the bounces of the first tens of milliseconds belong to this event.
* **estimating**: eqs. 10–12 on the low-pass-filtered Γ1, Γ2 and θu, every sample, each
  with a validity reason. The estimator is a steady-state one, so an estimate is valid
  only while the filtered force is steady (``steady_rate_per_s``): this rejects the
  filter's convergence after impact and the unloading before a release, when the
  filtered signals mix contact history with free-motion inertia. The event's settled
  estimate is the last valid one.
* **released**: the filtered force fell below ``release_force_n``; after ``rearm_s`` the
  free-motion model restarts at equilibrium and the detector re-arms.

Timing is counted in samples of ``sample_period_s`` (uniform sampling); times reported in
events come from the recording's ``t``.

The equations live in kernels, each with a scalar step and its array twin side by side:
input conditioning (``conditioning.py``: hold last valid, repair bad times), the low-pass
filters (``lowpass.SignalFilters``), the free-motion model
(``beaksense.model.free_motion.FreeMotionPredictor``) and eqs. 10–12 with their checks
(``contact.ContactEstimator``). This module holds only the phase logic and two drivers
over those kernels, which give the same results:

* :class:`StreamingPipeline` — one sample at a time, plain Python floats, O(1) state, no
  NumPy per sample (the kernels' scalar steps);
* :class:`BatchPipeline` — blocks of samples through the kernels' array twins, carrying the
  same state from block to block, so a file read in blocks equals streaming sample for
  sample in constant memory; :func:`run_batch` runs it over a whole recording. With numba
  installed (the ``fast`` extra), large blocks of the paper method go through compiled
  per-sample loops instead (:mod:`beaksense.estimation.compiled_batch`: the filters, the
  phase walk and eqs. 10–12 in two loops), with the same results (docs/batch.md).

A sample with a non-finite reading never raises: it is flagged ``NON_FINITE_INPUT``, the
filters and the model are fed the last valid reading instead, and estimates resume with
valid samples.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import sys
from collections import deque
from dataclasses import asdict, dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import MissingExtraError, UsageError
from beaksense.estimation.body_motion import BodyMotionObserver, BodyMotionSettings
from beaksense.estimation.compliance import compliance_from_config
from beaksense.estimation.conditioning import InputConditioner
from beaksense.estimation.contact import ContactEstimator, Reason
from beaksense.estimation.detection import (
    ContactPlausibility,
    DetectorSettings,
    ImpactDetector,
)
from beaksense.estimation.frequency import FrequencyEstimator
from beaksense.estimation.lowpass import SignalFilters
from beaksense.estimation.observer import FreeMotionObserver
from beaksense.estimation.tracking import (
    DELAY_SAMPLES,
    RING_MEMORY_S,
    ContactTracker,
    GaugeZero,
    TrackerSettings,
    window_noise_std,
)
from beaksense.model.free_motion import FreeMotionBlock, FreeMotionPredictor, free_motion_model
from beaksense.recording import Recording


@functools.lru_cache(maxsize=8)
def frequency_estimator(cfg: SensorConfig) -> FrequencyEstimator:
    """The contact-mode frequency witness of ``cfg`` (built once per configuration)."""
    return FrequencyEstimator.from_config(cfg)


_AFTER_FINISH = (
    "a sample after finish(): finish() closed the recording and its open event; call "
    "reset() (or make a new pipeline) to start another"
)


class Phase(IntEnum):
    """State of the pipeline after a sample (see the module docstring)."""

    NO_DATA = 0
    FREE = 1
    SETTLING = 2
    ESTIMATING = 3
    RELEASED = 4

    @property
    def label(self) -> str:
        """Lower-case name, for tables and JSON."""
        return self.name.lower()


#: Labels indexed by phase code (``PHASES[Phase.FREE] == "free"``).
PHASES: tuple[str, ...] = tuple(p.label for p in Phase)

# Module-level names of the members for the per-sample path: looking up ``Phase.FREE`` on
# the class costs ~0.2 µs in CPython 3.11, a global ~0.01 µs. The per-sample path compares
# members by identity (each phase and reason is one object).
_NO_DATA, _FREE, _SETTLING, _ESTIMATING, _RELEASED = Phase
_VALID, _NOT_ESTIMATING, _NON_FINITE_INPUT = (
    Reason.VALID,
    Reason.NOT_ESTIMATING,
    Reason.NON_FINITE_INPUT,
)
_OK_LABEL = Reason.VALID.label
_NAN = math.nan


@dataclass
class ContactEvent:
    """One contact, from the detected impact to its release (or the end of the recording).

    ``contact_point_m``/``force_n`` are the settled estimate: the last valid estimate before
    release or the end, taken at ``estimate_time_s``; ``None`` when there was none.
    """

    impact_time_s: float
    impact_index: int
    estimate_time_s: float | None = None
    estimate_index: int | None = None
    contact_point_m: float | None = None
    force_n: float | None = None
    valid: bool = False
    release_time_s: float | None = None
    release_index: int | None = None
    n_valid_estimates: int = 0
    reason: str = "no_estimate"
    contact_point_std_m: float | None = None
    force_std_n: float | None = None
    contact_frequency_rad_s: float | None = None
    frequency_points_m: list[float] | None = None
    frequency_consistent: bool | None = None
    object_compliance_m_per_n: float | None = None
    object_compliance_std_m_per_n: float | None = None
    reason_counts: dict[int, int] = field(default_factory=dict, repr=False)
    witness: Any = field(default=None, repr=False)

    def to_json(self) -> dict[str, Any]:
        """The event as a JSON object (SI units, ``null`` where none; docs/log-format.md)."""
        out = asdict(self)
        del out["reason_counts"], out["witness"]
        return out

    def settle(
        self,
        index: int,
        time_s: float,
        point_m: float,
        force_n: float,
        point_std_m: float | None = None,
        force_std_n: float | None = None,
    ) -> None:
        """Record a valid estimate as the event's settled one."""
        self.estimate_index, self.estimate_time_s = index, time_s
        self.contact_point_m, self.force_n = point_m, force_n
        self.contact_point_std_m, self.force_std_n = point_std_m, force_std_n
        self.valid, self.reason = True, _OK_LABEL

    def count_reason(self, reason: int, n: int = 1) -> None:
        """Count ``n`` estimating samples that carried ``reason``."""
        counts = self.reason_counts
        counts[reason] = counts.get(reason, 0) + n

    def name_reason(self) -> None:
        """At the event's end: an event without a valid estimate names the reason that held
        most of the time, and the frequency witness is checked against the settled point."""
        if not self.valid and self.reason_counts:
            top = max(sorted(self.reason_counts), key=self.reason_counts.__getitem__)
            self.reason = Reason(top).label
        w = self.witness
        if w is not None:
            if self.valid and self.contact_point_m is not None:
                w = w.checked(self.contact_point_m, self.contact_point_std_m or 0.0)
            if w.omega_rad_s == w.omega_rad_s:
                self.contact_frequency_rad_s = w.omega_rad_s
                self.frequency_points_m = list(w.candidates_m)
            self.frequency_consistent = w.consistent


@dataclass(frozen=True)
class PipelineSettings:
    """The phase logic's settings, as plain numbers."""

    threshold_nm: float
    settle_samples: int
    rearm_samples: int
    release_force_n: float
    sample_period_s: float

    @classmethod
    def from_config(cls, cfg: SensorConfig, threshold_nm: float | None = None) -> PipelineSettings:
        """Settings of ``cfg``; ``threshold_nm`` overrides its impact threshold γ."""
        est = cfg.estimator
        T = est.sample_period_s
        return cls(
            threshold_nm=est.impact_threshold_nm if threshold_nm is None else float(threshold_nm),
            settle_samples=1 if est.method == "beaksense" else max(1, round(est.settle_s / T)),
            rearm_samples=max(1, round(est.rearm_s / est.sample_period_s)),
            release_force_n=est.release_force_n,
            sample_period_s=est.sample_period_s,
        )


class _PipelineBase:
    """Kernels and event bookkeeping shared by the streaming and the batch driver."""

    index: int  # set by the drivers

    def __init__(
        self,
        cfg: SensorConfig,
        gravity_compensation: bool = True,
        threshold_nm: float | None = None,
    ) -> None:
        est = cfg.estimator
        self._cfg = cfg
        self.settings = PipelineSettings.from_config(cfg, threshold_nm)
        self.threshold_nm = self.settings.threshold_nm
        self.estimator = ContactEstimator.from_config(cfg, gravity_compensation)
        self.conditioner = InputConditioner(
            est.sample_period_s,
            cfg.gauges.range_nm,
            cfg.control.max_rate_rad_s,
            cfg.calibration.rad_per_count,
        )
        self.compliance = compliance_from_config(cfg)  # the object's, per contact
        self.filters = SignalFilters(
            est.cutoff_rad_s, est.attitude_filter_rad_s, est.sample_period_s
        )
        self.predictor = FreeMotionPredictor(free_motion_model(cfg), est.sample_period_s)
        # the K = 0 baseline is the paper's estimator
        self.method = est.method if gravity_compensation else "paper"
        if self.method == "beaksense":
            self.observer = FreeMotionObserver(cfg)
            self.tracker = ContactTracker(TrackerSettings.from_config(cfg, with_statics=True))
            self.body = BodyMotionObserver(BodyMotionSettings.from_config(cfg))
            self.zero = GaugeZero(est.sample_period_s, est.offset_memory_s, est.gauge_noise_std_nm)
            self.release_samples = max(1, round(est.release_s / est.sample_period_s))
            self.light_samples = max(1, round(est.light_contact_s / est.sample_period_s))
            self.warmup_samples = max(1, round(WARMUP_S / est.sample_period_s))
            self.frequency = frequency_estimator(cfg)
            # γ = ∞ (residues only) or 0: the fixed rule, which takes any γ ≥ 0
            never = not (0.0 < self.threshold_nm < math.inf)
            self.detector = ImpactDetector(
                DetectorSettings.from_config(
                    cfg,
                    threshold_nm=self.threshold_nm,
                    **({"method": "fixed"} if never else {}),
                )
            )
        # a sample of a held contact that the beam cannot produce (docs/theory.md §5.4):
        # at the beaksense detector's alarm level from rest, h + κ
        self.contact_check = ContactPlausibility(
            cfg.gauges.x2_m,
            cfg.length_m,
            est.grasp_zone_tolerance_m,
            est.sample_period_s,
            RING_MEMORY_S,
            est.impact_alarm_sigmas + est.impact_drift_sigmas,
        )
        # the paper method's noise floor of that check: 2 σ² of the gauges' noise, σ the
        # configured one, else measured on the free samples before each contact (the last
        # PAPER_NOISE_WINDOW_S of them, less the DELAY_SAMPLES before the impact that may
        # hold its onset: tracking.window_noise_std), else, with too few of them, γ/6 (γ is
        # 1.5 × the largest free-motion residue, paper IV-A, about 4σ of a calibration
        # recording's noise: σ ≈ γ/6)
        self._fixed_noise_nm = est.gauge_noise_std_nm
        sigma = est.gauge_noise_std_nm or self.threshold_nm * PAPER_NOISE_PER_THRESHOLD
        self._paper_default_floor = 2.0 * sigma * sigma
        self._free_window = max(1, round(PAPER_NOISE_WINDOW_S / est.sample_period_s))
        # the paper's impact rule |Γ1 − Γ1^p| > γ, with its one-sample jump test
        self._impact_rule = ImpactDetector(
            DetectorSettings(
                method="fixed", threshold_nm=self.threshold_nm, sample_period_s=est.sample_period_s
            )
        )
        self.reset()

    @property
    def cfg(self) -> SensorConfig:
        """The sensor configuration the pipeline runs with."""
        return self._cfg

    def reset(self) -> None:
        """Forget all state, as a new pipeline."""
        raise NotImplementedError

    def _reset_state(self) -> None:
        self.phase = Phase.NO_DATA
        self._finished = False  # finish() closed the recording: reset() before more samples
        self.events: list[ContactEvent] = []
        self.current_event: ContactEvent | None = None
        self._phase_until = 0
        self._handed_out = 0
        self.conditioner.reset()
        self.filters.start(math.nan, math.nan, math.nan, math.nan)
        self.predictor.reset(0.0)
        self.wild_samples = 0  # one-sample jumps that came straight back (dropped)
        self.contact_wild_samples = 0  # of those, in a held contact
        self.inconsistent_samples = 0  # of those, no load on the beam gives
        self.contact_holds = 0  # contact samples held for a jump or no load (wild or not)
        # a contact sample held: (M1, M2, Γ1, Γ2, θm, θl, θ̈l, no load gives it)
        self._held_contact: tuple[float, float, float, float, float, float, float, bool] | None = (
            None
        )
        self._held_filters = (_NAN, _NAN, _NAN, _NAN)  # paper: the filters before it
        self._held_gap = 0  # paper: invalid samples since it
        # (M1, M2) of the valid sample before a contact's first estimating one, its reference
        self._contact_ref: tuple[float, float] | None = None
        # paper: the valid free samples' (Γ1, Γ2) of this free segment, for its noise floor
        self._free_gauges: deque[tuple[float, float]] = deque(
            maxlen=self._free_window + DELAY_SAMPLES
        )
        self._paper_floor = self._paper_default_floor
        # paper: a free sample held for its jump: (k, t, Γ1, Γ2, θm, θl, the filters before)
        self._held_impact: tuple[int, float, float, float, float, float, tuple] | None = None
        self._last_raw = (_NAN, _NAN, _NAN, _NAN)  # Γ1, Γ2, θm, θl the fit last took
        self._persistent = False  # a confirmed inconsistency that goes on
        self._ring1: list[float] | None = None  # raw Γ1, Γ2 after the impact
        self._ring2: list[float] = []
        self._force = math.nan  # F_c,e of the previous sample while estimating (paper)
        self._body_acc = 0.0  # θ̈l of the current sample (body-motion observer; beaksense)
        if self.method == "beaksense":
            self.observer.reset(0.0)
            self.detector.reset()
            self.tracker.start()
            self.body.reset(0.0)
            self.zero.reset()
            self._below = 0  # valid samples in a row with the force below release
            self._engaged = False  # the event's force has reached release_force_n
            self._warm_until = 0  # the detector arms at this sample
            # a free-motion sample held for its jump: (k, t, Γ1, Γ2, ν1, ν2, σ_offset)
            self._held_jump: tuple[int, float, float, float, float, float, float] | None = None
            self._confirmed = False  # the re-arm time's held sample was real
            self._held_observer: tuple = ()  # the observer's state before it
            self._fed = False  # the tracker has its first sample (a confirmed jump's next)

    def _impact(self, index: int, time_s: float, gamma1_nm: float, gamma2_nm: float) -> Phase:
        """Open the event of an impact at sample ``index`` (beaksense method): settling
        from there, the auto-zero rolled back to the contact's onset."""
        self._phase_until = index + self.settings.settle_samples
        self.current_event = ContactEvent(impact_time_s=time_s, impact_index=index)
        self._ring1, self._ring2 = [gamma1_nm], [gamma2_nm]
        self.zero.rollback(self.detector.change_samples)
        self.compliance.reset()
        return _SETTLING

    def _start_estimating(self, index: int) -> Phase:
        """The first estimating sample of an event (beaksense method)."""
        self.tracker.start()
        self.contact_check.started = False
        self._held_contact = None
        self._persistent = False  # a confirmed inconsistency that goes on
        self._below = 0
        self._engaged = False
        self._light_until = index + self.light_samples
        return _ESTIMATING

    def _start_paper_contact(self) -> Phase:
        """The paper method's first estimating sample: the steady check's previous force
        from the filters' state, and the contact plausibility check afresh."""
        f = self.filters
        self._force = self.estimator.evaluate(f.y1, f.y2, f.yth)[1]
        lg1, lg2, ltm, ltl = self._last_raw  # the last valid settling sample
        self._contact_ref = self._contact_moments(lg1, lg2, ltm + ltl) if lg1 == lg1 else None
        self.contact_check.started = False
        self._held_contact = None
        self._persistent = False
        return _ESTIMATING

    def _paper_step(
        self, k: int, ok: bool, t_s: float, g1: float, g2: float, tm: float, tl: float
    ) -> Phase:
        """One conditioned sample of the paper method (both drivers); the phase after it."""
        phase = self.phase
        if phase is _SETTLING and k >= self._phase_until:
            phase = self._start_paper_contact()
        if phase is _ESTIMATING:
            return self._paper_contact(k, ok, t_s, g1, g2, tm, tl)
        f = self.filters
        before = (f.y1, f.y2, f.yth, f.yl)
        y1, y2, yth, ytl = f.step(g1, g2, tm + tl, tl)
        theta_model = tm + ytl  # θm + low-passed θl (IMU) for the free-motion model
        self.residue_nm = self.contact_point_m = self.force_n = _NAN
        self.reason = _NOT_ESTIMATING
        if phase is _RELEASED and k >= self._phase_until:
            phase = _FREE
            self.predictor.reset(theta_model)
            self._free_gauges.clear()
        if phase is _FREE:
            residue = g1 - self.predictor.step(theta_model)
            self.residue_nm = residue
            rule = self._impact_rule
            held = self._held_impact
            if held is not None:  # the sample after an impact-sized jump decides it
                self._held_impact = None
                hk, ht, hg1, hg2, htm, htl, hstate = held
                if ok and rule.confirms_jump(residue, 0.0):
                    # the change goes on: the held sample was the contact's first (the
                    # impact dated there), and the filters take it again
                    f.y1, f.y2, f.yth, f.yl = hstate
                    f.step(hg1, hg2, htm + htl, htl)
                    y1, y2, yth, _ = f.step(g1, g2, tm + tl, tl)
                    phase = self._paper_impact(hk, ht)
                else:  # a wild reading: as if its gauges had read the last valid sample's
                    self.wild_samples += 1
                    gamma = self.threshold_nm
                    if ok and (residue > gamma or residue < -gamma):  # (no hold: an impact)
                        phase = self._paper_impact(k, t_s)
            elif ok and (residue > self.threshold_nm or residue < -self.threshold_nm):
                # a residue beyond γ (paper IV-A) is held for a sample: the beam's strain
                # cannot jump and come straight back, a wild reading does; the filters take
                # the last valid sample's gauges meanwhile
                self._held_impact = (k, t_s, g1, g2, tm, tl, before)
                lg1, lg2 = self._last_raw[0], self._last_raw[1]
                if lg1 == lg1:  # (none before the first valid sample: its own)
                    f.y1, f.y2, f.yth, f.yl = before
                    y1, y2, yth, _ = f.step(lg1, lg2, tm + tl, tl)
                ok = False
            if ok:
                self._last_raw = (g1, g2, tm, tl)
                if phase is _FREE:
                    self._free_gauges.append((g1, g2))
        elif ok:
            self._last_raw = (g1, g2, tm, tl)
        self.gamma1_filtered_nm, self.gamma2_filtered_nm, self.theta_u_filtered_rad = y1, y2, yth
        if not ok:
            self.reason = _NON_FINITE_INPUT
        self.phase = phase
        return phase

    def _paper_impact(self, k: int, t_s: float) -> Phase:
        """Open the event of an impact at sample ``k`` (paper method), with the noise
        floor of its plausibility check (``_PipelineBase.__init__``)."""
        self._phase_until = k + self.settings.settle_samples
        self._paper_floor = self._paper_default_floor
        if not self._fixed_noise_nm > 0.0:
            free = list(self._free_gauges)[:-DELAY_SAMPLES]
            sigma = window_noise_std(free)
            if sigma == sigma:
                self._paper_floor = 2.0 * sigma * sigma
        self.current_event = ContactEvent(impact_time_s=t_s, impact_index=k)
        return _SETTLING

    def _paper_contact(
        self, k: int, ok: bool, t_s: float, g1: float, g2: float, tm: float, tl: float
    ) -> Phase:
        """One estimating sample of the paper method (both drivers): the plausibility
        rules of a held contact (:meth:`_plausible_in_contact`), the filters, eqs. 10–12
        with their checks and the release test. A sample the beam cannot produce is
        invalid: the filters take the last sample the fit took instead, and it can never
        release the contact."""
        if ok:
            ok = self._plausible_in_contact(g1, g2, tm, tl)
        elif self._held_contact is not None:
            self._held_gap += 1
        if not ok and self._last_raw[0] == self._last_raw[0]:  # hold the last one taken
            g1, g2, tm, tl = self._last_raw
        y1, y2, yth, _ = self.filters.step(g1, g2, tm + tl, tl)
        self.gamma1_filtered_nm, self.gamma2_filtered_nm, self.theta_u_filtered_rad = y1, y2, yth
        self.residue_nm = _NAN
        point, force, reason = self.estimator.evaluate(y1, y2, yth, self._force, ok)
        self._force = force
        if ok and force < self.settings.release_force_n:
            self._close_event(k, t_s)
            self._phase_until = k + self.settings.rearm_samples
            self.contact_point_m = self.force_n = _NAN
            self.reason = _NOT_ESTIMATING
            self.phase = _RELEASED
            return _RELEASED
        self.contact_point_m, self.force_n, self.reason = point, force, reason
        event = self.current_event
        assert event is not None
        if reason is _VALID:
            event.settle(k, t_s, point, force)
            event.n_valid_estimates += 1
        else:
            event.count_reason(reason)
        self.phase = _ESTIMATING
        return _ESTIMATING

    def _contact_floor(self) -> float:
        """The noise floor of the contact plausibility check [N²·m²]: 2 σ_M² (a change
        holds two samples' noise) and, for the beaksense method, σ_b² (the offsets')."""
        if self.method != "beaksense":
            return self._paper_floor
        zero = self.zero
        noise, offset = zero.noise_std_nm, zero.offset_std_nm
        return 2.0 * noise * noise + offset * offset

    def _contact_moments(self, g1: float, g2: float, theta_u: float) -> tuple[float, float]:
        """The moments (M1, M2) of the contact loads alone [N·m]: the tracker's (less the
        offsets, the beam's weight and inertia) or eqs. 10–11's (the paper method)."""
        if self.method != "beaksense":
            return self.estimator.contact_moments(g1, g2, theta_u)
        zero = self.zero
        m1, m2, _ = self.tracker.moments(
            g1 - zero.offset1_nm, g2 - zero.offset2_nm, theta_u, self._body_acc
        )
        return m1, m2

    def _add_ring(self, g1: float, g2: float) -> None:
        """One sample of the contact-mode ring for the frequency witness (raw Γ1, Γ2)."""
        ring = self._ring1
        if ring is None:
            return
        ring.append(g1)
        self._ring2.append(g2)
        if len(ring) >= self.frequency.buffer_samples:
            event = self.current_event
            assert event is not None
            event.witness = self.frequency.witness(ring, self._ring2)
            self._ring1 = None

    def _count_light(self, force_n: float) -> None:
        """A valid contact sample's force towards a release: the samples in a row below
        ``release_force_n``, and whether the event has reached it."""
        light = force_n < self.settings.release_force_n
        self._below = self._below + 1 if light else 0
        if not light:
            self._engaged = True

    def _plausible_in_contact(self, g1: float, g2: float, tm: float, tl: float) -> bool:
        """Whether a valid reading of a held contact enters the fit now
        (:class:`~beaksense.estimation.detection.ContactPlausibility`), both methods. A
        sample that jumps, or that no load on the beam gives, is held for a sample
        (flagged), and the next valid one decides: back where the contact was (the held one
        was wild: dropped, counted in ``wild_samples``, and in ``inconsistent_samples`` if no
        load gives it), or the change goes on (the held sample enters the fit first, as it
        would have: the tracker takes it, or the paper method's filters take it again from
        their state before it)."""
        check = self.contact_check
        m1, m2 = self._contact_moments(g1, g2, tm + tl)
        if not check.started:  # the event's first estimating sample
            ref = self._contact_ref
            self._contact_ref = None
            if ref is None:  # nothing valid before it: it is the reference
                check.start(m1, m2, self._contact_floor())
                self._add_ring(g1, g2)
                self._last_raw = (g1, g2, tm, tl)
                return True
            # judged against the valid sample before it (the impact's, the last settling
            # one), C at that sample's load
            check.start(ref[0], ref[1], self._contact_floor())
        held = self._held_contact
        if held is not None:
            self._held_contact = None
            hm1, hm2, hg1, hg2, htm, htl, hacc, inconsistent = held
            if check.comes_back(m1, m2):  # a wild reading: as if it never came
                self.wild_samples += 1
                self.contact_wild_samples += 1
                self.inconsistent_samples += inconsistent
                self._add_ring(*self._last_raw[:2])
            else:  # the change goes on: the held sample was real, and enters the fit
                # (an inconsistency that lasts is the beam's, a load or a motion the
                # tracker does not model: judged again once the samples are consistent)
                self._persistent = inconsistent
                check.accept(hm1, hm2)
                self._add_ring(hg1, hg2)
                self._take_held(hg1, hg2, htm, htl, hacc)
        else:
            inconsistent = check.inconsistent(m1, m2)
            if self._persistent:
                self._persistent = inconsistent
                inconsistent = False
            if inconsistent or check.jump(m1, m2):
                self._held_contact = (m1, m2, g1, g2, tm, tl, self._body_acc, inconsistent)
                f = self.filters
                self._held_filters = (f.y1, f.y2, f.yth, f.yl)
                self._held_gap = 0
                self.contact_holds += 1
                return False
        check.accept(m1, m2)
        self._add_ring(g1, g2)
        self._last_raw = (g1, g2, tm, tl)
        return True

    def _take_held(self, g1: float, g2: float, tm: float, tl: float, acc: float) -> None:
        """A held contact sample found real: the fit takes it, late (the tracker, or the
        paper method's filters from their state before it, then through the invalid
        samples since, which held it)."""
        if self.method != "beaksense":
            f = self.filters
            f.y1, f.y2, f.yth, f.yl = self._held_filters
            for _ in range(1 + self._held_gap):
                y1, y2, yth, _ = f.step(g1, g2, tm + tl, tl)
            self._force = self.estimator.evaluate(y1, y2, yth)[1]
            return
        zero = self.zero
        force = self.tracker.step(
            g1 - zero.offset1_nm,
            g2 - zero.offset2_nm,
            tm + tl,
            zero.noise_std_nm,
            True,
            zero.offset_std_nm,
            acc,
        )[1]
        self._count_light(force)

    def _close_event(self, index: int, time_s: float) -> None:
        event = self.current_event
        assert event is not None
        event.release_time_s, event.release_index = time_s, index
        event.name_reason()
        self._spoil_if_flat_top(event, index)
        self._note_compliance(event)
        self.events.append(event)
        self.current_event = None

    def _spoil_if_flat_top(self, event: ContactEvent, index: int) -> None:
        """An event during which a gauge sat on a flat top (a clip inside the range,
        ``conditioning.FlatTopDetector``) keeps no estimate: the clip began up to
        ``FLAT_TOP_SAMPLES − 1`` samples before it could be told from a reading."""
        if self.conditioner.flat_top_between(event.impact_index, index):
            event.valid, event.reason = False, Reason.NON_FINITE_INPUT.label
            event.contact_point_m = event.force_n = event.estimate_time_s = None
            event.estimate_index = event.contact_point_std_m = event.force_std_n = None

    def _note_compliance(self, event: ContactEvent) -> None:
        """The event's object compliance and its 1σ (beaksense.estimation.compliance)."""
        x = event.contact_point_m
        c, std = self.compliance.result(
            math.nan if x is None else x, event.contact_point_std_m or 0.0
        )
        if c == c:
            event.object_compliance_m_per_n, event.object_compliance_std_m_per_n = c, std

    def take_closed_events(self) -> list[ContactEvent]:
        """Events closed (released) since the last call, oldest first."""
        new = self.events[self._handed_out :]
        self._handed_out = len(self.events)
        return new

    def finish(self) -> list[ContactEvent]:
        """Close the open event (end of recording) and return all events."""
        self._finished = True
        if self.current_event is not None:
            self.current_event.name_reason()
            self._spoil_if_flat_top(self.current_event, self.index)
            self._note_compliance(self.current_event)
            self.events.append(self.current_event)
            self.current_event = None
        return self.events


class StreamingPipeline(_PipelineBase):
    """Sample-by-sample pipeline with O(1) state and plain floats.

    After each :meth:`update`, the attributes ``phase``, ``residue_nm``,
    ``gamma1_filtered_nm``, ``gamma2_filtered_nm``, ``theta_u_filtered_rad``,
    ``contact_point_m``, ``force_n`` and ``reason`` describe that sample; closed events are
    in ``events`` (and handed out once each by :meth:`take_closed_events`); the open one, if
    any, is ``current_event``.

    Parameters
    ----------
    cfg : SensorConfig
    gravity_compensation : bool
        ``False`` gives the paper's K = 0 baseline estimator.
    threshold_nm : float, optional
        Impact threshold γ overriding ``cfg.estimator.impact_threshold_nm``.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        gravity_compensation: bool = True,
        threshold_nm: float | None = None,
    ) -> None:
        super().__init__(cfg, gravity_compensation, threshold_nm)
        self._condition = self.conditioner.condition
        self._filter = self.filters.step
        if self.method == "beaksense":
            self._observe = self.observer.step
            self._track = self.tracker.step
            self._body_step = self.body.step
            self._detect = self.detector.step
            self.update = self._update_tracking  # type: ignore[method-assign]

    def reset(self) -> None:
        """Forget all state, as a new pipeline."""
        self._reset_state()
        self.index = -1
        self.residue_nm = math.nan
        self.gamma1_filtered_nm = self.gamma2_filtered_nm = math.nan
        self.theta_u_filtered_rad = math.nan
        self.contact_point_m = self.force_n = math.nan
        self.contact_point_std_m = self.force_std_n = math.nan
        self.detection_threshold_nm = self.threshold_nm
        self.reason = Reason.NOT_ESTIMATING

    def update(
        self,
        t_s: float,
        gamma1_nm: float,
        gamma2_nm: float,
        theta_m_rad: float,
        theta_l_rad: float = 0.0,
    ) -> Phase:
        """Process one sample; return the phase after it (a :class:`Phase`).

        Never raises on bad numbers: a non-finite reading is flagged and replaced by the
        last valid one for the filters and the free-motion model.

        Raises
        ------
        beaksense.errors.UsageError
            A sample after :meth:`finish` (which closed the recording; :meth:`reset` starts
            a new one).
        """
        if self._finished:
            raise UsageError(_AFTER_FINISH)
        self.index = k = self.index + 1
        sample = self._condition(k, t_s, gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad)
        if sample is None:  # nothing valid yet
            self.reason = _NON_FINITE_INPUT
            return _NO_DATA
        ok, t_s, g1, g2, tm, tl = sample
        if self.phase is _NO_DATA:
            theta_u = tm + tl
            self.filters.start(g1, g2, theta_u, tl)
            self.predictor.reset(theta_u)
            self.phase = _FREE
        return self._paper_step(k, ok, t_s, g1, g2, tm, tl)

    def _plausible_released(self, g1: float, g2: float, tm: float, tl: float) -> bool:
        """Whether a valid reading of the re-arm time after a release (beaksense method)
        enters the observer: the contact's rule of a one-sample jump
        (:class:`~beaksense.estimation.detection.ContactPlausibility`, its covariance of
        the one-sample changes learned on through the ring after the release; no load
        test, the beam is free). A jump is held for a sample (the observer runs open loop
        through it) and the next valid one decides: back where the beam was, it was wild
        (dropped, counted in ``wild_samples``); else the change goes on."""
        check = self.contact_check
        m1, m2 = self._contact_moments(g1, g2, tm + tl)
        held = self._held_contact
        self._confirmed = False
        if held is not None:  # the sample after a jump decides what it was
            self._held_contact = None
            if check.comes_back(m1, m2):
                self.wild_samples += 1
            else:
                check.accept(held[0], held[1])
                self._confirmed = True
        elif check.jump(m1, m2):
            self._held_contact = (m1, m2, g1, g2, tm, tl, self._body_acc, False)
            return False
        check.accept(m1, m2)
        return True

    def _update_tracking(
        self,
        t_s: float,
        gamma1_nm: float,
        gamma2_nm: float,
        theta_m_rad: float,
        theta_l_rad: float = 0.0,
    ) -> Phase:
        """:meth:`update` of the beaksense method (``[estimator] method = "beaksense"``).

        In free motion the free-motion observer
        (:class:`~beaksense.estimation.observer.FreeMotionObserver`, both gauges, the servo's
        dynamics, driven by the command θt = θm + θl) gives the innovations of the
        offset-free moments; the impact detector
        (:class:`~beaksense.estimation.detection.ImpactDetector`) runs a CUSUM on them and
        the auto-zero (:class:`~beaksense.estimation.tracking.GaugeZero`) learns the offsets
        from them (M⁻¹ ν, M the observer's DC gain). At an impact the offsets go back to the
        detector's change point; estimating starts at the next sample, on the unfiltered
        moments less the offsets (:class:`~beaksense.estimation.tracking.ContactTracker`);
        a release needs the force below ``release_force_n`` for ``release_s``. After a
        release the observer restarts at rest and runs through the re-arm time.
        """
        if self._finished:
            raise UsageError(_AFTER_FINISH)
        self.index = k = self.index + 1
        sample = self._condition(k, t_s, gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad)
        if sample is None:  # nothing valid yet
            self.reason = _NON_FINITE_INPUT
            return _NO_DATA
        ok, t_s, g1, g2, tm, tl = sample
        theta_u = tm + tl
        phase = self.phase
        zero = self.zero
        self._body_acc = acc = self._body_step(tl, ok)
        if phase is _SETTLING and k >= self._phase_until:
            if self._fed:  # the settling sample was the fit's first
                self._fed = False
                phase = _ESTIMATING
            else:
                phase = self._start_estimating(k)
        elif phase is _NO_DATA:
            self.filters.start(g1, g2, theta_u, tl)
        y1, y2, yth, _ = self._filter(g1, g2, theta_u, tl)
        if phase is _NO_DATA:
            obs = self.observer
            obs.reset(theta_u, tl)
            self.detector.reset()
            zero.restart()
            # the first sample against the model at rest: the offsets' first estimate
            p1, p2 = obs.static_prediction(theta_u, tl)
            zero.seed(g1 - p1, g2 - p2)
            self._warm_until = k + self.warmup_samples
            obs.track_open_loop(True)
            phase = _FREE
        self.gamma1_filtered_nm, self.gamma2_filtered_nm, self.theta_u_filtered_rad = y1, y2, yth
        self.residue_nm = self.contact_point_m = self.force_n = _NAN
        self.contact_point_std_m = self.force_std_n = _NAN
        self.reason = _NOT_ESTIMATING

        if phase is _RELEASED:
            # the observer converges on the free beam while the detector waits; a jump is
            # held for a sample as in a contact, so that a wild reading does not throw the
            # observer off just before the detector re-arms
            obs = self.observer
            held = self._held_contact
            if ok and self.contact_check.started:
                ok = self._plausible_released(g1, g2, tm, tl)
                if held is not None and self._confirmed:  # the held sample was real:
                    # the observer takes it again, from its state before it
                    obs.x, obs.correction, obs.open_loop_nm = self._held_observer
                    hg1, hg2, htm, htl = held[2:6]
                    self._observe(
                        htm + htl, hg1 - zero.offset1_nm, hg2 - zero.offset2_nm, True, htl
                    )
                elif not ok:  # held: the observer's state before it
                    xc = obs.correction
                    self._held_observer = (
                        list(obs.x),
                        None if xc is None else list(xc),
                        obs.open_loop_nm,
                    )
            self._observe(theta_u, g1 - zero.offset1_nm, g2 - zero.offset2_nm, ok, tl)
            if k >= self._phase_until:
                phase = _FREE
                self.detector.reset()
                zero.restart()
                self.observer.track_open_loop(True)
        elif phase is _FREE and k < self._warm_until:
            # start-up: the auto-zero learns before the detector arms
            b1, b2 = zero.offset1_nm, zero.offset2_nm
            obs = self.observer
            nu1, nu2 = self._observe(theta_u, g1 - b1, g2 - b2, ok, tl)
            self.residue_nm = nu1
            if ok:
                r1, r2 = obs.open_loop_nm
                zero.step(b1 + r1, b2 + r2, g1, g2)
                self.detector.learn(nu1, nu2)
            self.compliance.add(tm, _NAN, _NAN, False)

        elif phase is _FREE:
            b1, b2 = zero.offset1_nm, zero.offset2_nm
            obs = self.observer
            p1, p2 = obs.predict(theta_u, tl)
            nu1, nu2 = g1 - b1 - p1, g2 - b2 - p2
            self.residue_nm = nu1
            detector = self.detector
            if self._held_contact is not None and ok:  # held on the re-arm sample: decided
                self._plausible_released(g1, g2, tm, tl)  # (the observer skipped it)
            jump = self._held_jump
            taken = False  # this sample was handled with the held one
            if jump is not None:  # the sample after a jump decides what the jump was
                self._held_jump = None
                if detector.confirms_jump(nu1, nu2):
                    # the change goes on: the held sample was a contact's first, taken now
                    # (the impact dated there; this sample is the event's next one)
                    hk, ht, hg1, hg2, hn1, hn2, hb = jump
                    if self._detect(hn1, hn2, True, hb):
                        phase = self._impact(hk, ht, hg1, hg2)
                        # this sample is the event's settling one (every event shows one)
                        # and already the fit's first, as it would be without the hold
                        self._phase_until = k + 1
                        self._start_estimating(k)
                        self._fed = True
                        self._ring1.append(g1)  # type: ignore[union-attr]
                        self._ring2.append(g2)
                        self._last_raw = (g1, g2, tm, tl)
                        m1, m2, _ = self.tracker.moments(
                            g1 - zero.offset1_nm, g2 - zero.offset2_nm, theta_u, acc
                        )
                        self.contact_check.start(m1, m2, self._contact_floor())
                        self._track(
                            g1 - zero.offset1_nm,
                            g2 - zero.offset2_nm,
                            theta_u,
                            zero.noise_std_nm,
                            ok,
                            zero.offset_std_nm,
                            acc,
                        )
                        taken = True
                else:
                    self.wild_samples += 1  # a wild reading: as if it never came
            if taken:
                pass
            elif ok and jump is None and detector.jump(nu1, nu2):
                # a jump that alone passes the alarm level is held for a sample: the beam's
                # strain cannot jump and come straight back, a wild reading does
                self._held_jump = (k, t_s, g1, g2, nu1, nu2, zero.offset_std_nm)
                obs.advance(nu1, nu2, False)
                ok = False
            elif self._detect(nu1, nu2, ok, zero.offset_std_nm):  # impact
                obs.advance(nu1, nu2, ok)
                phase = self._impact(k, t_s, g1, g2)
                # the impact sample: what the contact's first estimating sample is judged
                # against (the offsets rolled back to the contact's onset)
                self._contact_ref = self._contact_moments(g1, g2, theta_u)
                self._last_raw = (g1, g2, tm, tl)
            else:
                obs.advance(nu1, nu2, ok)
                if ok:
                    r1, r2 = obs.open_loop_nm
                    zero.step(b1 + r1, b2 + r2, g1, g2)
            self.detection_threshold_nm = detector.threshold_nm
            self.compliance.add(tm, _NAN, _NAN, False)  # the motor's motion up to the impact
        elif phase is _ESTIMATING:
            if ok:  # a sample the beam cannot produce is flagged and stays out of the fit
                ok = self._plausible_in_contact(g1, g2, tm, tl)
            elif self._ring1 is not None:  # held: the last valid reading for the witness
                self._add_ring(*self._last_raw[:2])
            point, force, point_std, force_std, reason = self._track(
                g1 - zero.offset1_nm,
                g2 - zero.offset2_nm,
                theta_u,
                zero.noise_std_nm,
                ok,
                zero.offset_std_nm,
                acc,
            )
            if ok:
                # a release is a force that drops below release_force_n after reaching it:
                # a contact found early (a slow closing, a soft object) is still rising; one
                # that never reaches it within light_contact_s is closed as too light
                self._count_light(force)
                if self._below >= self.release_samples and (
                    self._engaged or k >= self._light_until
                ):
                    self._close_event(k, t_s)
                    self._phase_until = k + self.settings.rearm_samples
                    self.phase = _RELEASED
                    self.observer.reset(theta_u, tl)
                    return _RELEASED
            self.contact_point_m, self.force_n, self.reason = point, force, reason
            self.contact_point_std_m, self.force_std_n = point_std, force_std
            event = self.current_event
            assert event is not None
            self.compliance.add(tm, force, point, reason is _VALID or reason is Reason.UNCERTAIN)
            if reason is _VALID:  # settled force: averaged over the fit's memory
                tr = self.tracker
                event.settle(k, t_s, point, tr.mean_force_n, point_std, tr.mean_force_std_n)
                event.n_valid_estimates += 1
            else:
                event.count_reason(reason)
            self.phase = phase
            return phase
        if not ok:
            self.reason = _NON_FINITE_INPUT
        self.phase = phase
        return phase


#: Paper method: σ of the gauges' noise per unit impact threshold γ, when
#: ``gauge_noise_std_nm`` is 0 (the contact plausibility check's floor; see
#: ``_PipelineBase.__init__``).
PAPER_NOISE_PER_THRESHOLD = 1.0 / 6.0

#: Paper method: the gauges' noise for the contact plausibility check's floor is measured
#: on this much of free motion before each contact [s] (when ``gauge_noise_std_nm`` is 0).
PAPER_NOISE_WINDOW_S = 1.0

#: beaksense method: the impact detector arms this long after the first sample [s]; until
#: then the open-loop free-motion model teaches the auto-zero the gauges' offsets.
WARMUP_S = 0.2

#: Unit of each per-sample output column (``PipelineResult.to_dataframe``,
#: ``estimate --samples``); ``phase`` and ``reason`` are labels.
SAMPLE_UNITS: dict[str, str] = {
    "t": "s",
    "phase": "",
    "reason": "",
    "contact_point_m": "m",
    "force_n": "N",
    "contact_point_std_m": "m",
    "force_std_n": "N",
    "gamma1_filtered_nm": "N·m",
    "gamma2_filtered_nm": "N·m",
    "theta_u_filtered_rad": "rad",
    "residue_nm": "N·m",
    "threshold_nm": "N·m",
}


@dataclass
class PipelineResult:
    """Per-sample outputs and events of a pipeline run (streaming or batch)."""

    t: NDArray[np.float64]
    phase: NDArray[np.int8]
    residue_nm: NDArray[np.float64]
    gamma1_filtered_nm: NDArray[np.float64]
    gamma2_filtered_nm: NDArray[np.float64]
    theta_u_filtered_rad: NDArray[np.float64]
    contact_point_m: NDArray[np.float64]
    force_n: NDArray[np.float64]
    reason: NDArray[np.int8]
    events: list[ContactEvent] = field(default_factory=list)
    threshold_nm: float = math.nan
    contact_point_std_m: NDArray[np.float64] | None = None
    force_std_n: NDArray[np.float64] | None = None
    detection_threshold_nm: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        n = self.t.size
        if self.contact_point_std_m is None:
            self.contact_point_std_m = np.full(n, np.nan)
        if self.force_std_n is None:
            self.force_std_n = np.full(n, np.nan)
        if self.detection_threshold_nm is None:  # the impact threshold each sample met
            self.detection_threshold_nm = np.full(n, self.threshold_nm)

    @classmethod
    def empty(
        cls, t: NDArray[np.float64], threshold_nm: float, tracking: bool = True
    ) -> PipelineResult:
        """Outputs for the samples at times ``t`` before anything is computed.

        With ``tracking=False`` (the paper method, which has no uncertainty and a fixed
        threshold) the uncertainty columns are read-only NaN views and the threshold column
        a read-only constant view: no memory, no time.
        """
        n = t.size
        nan = np.full(n, np.nan)
        extra: dict[str, Any] = {}
        if not tracking:
            none = np.broadcast_to(np.float64(np.nan), (n,))
            extra = {
                "contact_point_std_m": none,
                "force_std_n": none,
                "detection_threshold_nm": np.broadcast_to(np.float64(threshold_nm), (n,)),
            }
        return cls(
            t=np.asarray(t, dtype=float),
            phase=np.zeros(n, dtype=np.int8),
            residue_nm=nan,
            gamma1_filtered_nm=nan.copy(),
            gamma2_filtered_nm=nan.copy(),
            theta_u_filtered_rad=nan.copy(),
            contact_point_m=nan.copy(),
            force_n=nan.copy(),
            reason=np.full(n, Reason.NOT_ESTIMATING, dtype=np.int8),
            threshold_nm=threshold_nm,
            **extra,
        )

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def valid(self) -> NDArray[np.bool_]:
        """True where the sample carries a valid estimate."""
        return self.reason == Reason.VALID

    def to_json(self) -> dict[str, Any]:
        """``{"events": [...]}``, the events JSON of docs/log-format.md."""
        return {"events": [e.to_json() for e in self.events]}

    def to_dataframe(self) -> Any:
        """The per-sample outputs as a :class:`pandas.DataFrame`, one row per sample.

        The columns of ``estimate --samples`` (docs/log-format.md): ``t``, ``phase`` and
        ``reason`` as categorical labels (``estimating``, ``ok``), then the estimates, their
        1σ, the filtered signals, the residue and the threshold. ``df.attrs["units"]`` maps
        each column to its unit and ``df.attrs["events"]`` holds the events JSON.

        Raises
        ------
        beaksense.errors.MissingExtraError
            pandas is not installed (``pip install 'beaksense[pandas]'``).
        """
        from beaksense.estimation.contact import REASONS
        from beaksense.extras import require

        pd = require("pandas", "a DataFrame")
        phases = pd.Categorical.from_codes(self.phase.astype(np.intp), categories=list(PHASES))
        reasons = pd.Categorical.from_codes(self.reason.astype(np.intp), categories=list(REASONS))
        columns = {
            "t": self.t,
            "phase": phases,
            "reason": reasons,
            "contact_point_m": self.contact_point_m,
            "force_n": self.force_n,
            "contact_point_std_m": self.contact_point_std_m,
            "force_std_n": self.force_std_n,
            "gamma1_filtered_nm": self.gamma1_filtered_nm,
            "gamma2_filtered_nm": self.gamma2_filtered_nm,
            "theta_u_filtered_rad": self.theta_u_filtered_rad,
            "residue_nm": self.residue_nm,
            "threshold_nm": self.detection_threshold_nm,
        }
        df = pd.DataFrame(columns)
        df.attrs["units"] = dict(SAMPLE_UNITS)
        df.attrs["events"] = [e.to_json() for e in self.events]
        return df

    def events_dataframe(self) -> Any:
        """The contact events as a :class:`pandas.DataFrame`, one row per event (the fields
        of the events JSON, docs/log-format.md)."""
        from beaksense.extras import require

        pd = require("pandas", "a DataFrame")
        rows = [e.to_json() for e in self.events]
        return pd.DataFrame(rows, columns=list(rows[0]) if rows else None)


def step_samples(
    p: StreamingPipeline, t: NDArray[np.float64], columns: list[NDArray[np.float64]]
) -> PipelineResult:
    """Feed samples (times ``t`` and the columns Γ1, Γ2, θm, θl) one by one through ``p``;
    the per-sample outputs, in the pipeline's state after the last (no events set)."""
    out = PipelineResult.empty(t, p.threshold_nm)
    phase, reason = out.phase, out.reason
    res, f1, f2, fth = (
        out.residue_nm,
        out.gamma1_filtered_nm,
        out.gamma2_filtered_nm,
        out.theta_u_filtered_rad,
    )
    xc, fc = out.contact_point_m, out.force_n
    xs, fs, thr = out.contact_point_std_m, out.force_std_n, out.detection_threshold_nm
    assert xs is not None and fs is not None and thr is not None  # set by __post_init__
    tracking = p.method == "beaksense"
    rows = zip(t.tolist(), *(c.tolist() for c in columns), strict=True)
    update = p.update
    for i, (ti, g1, g2, tm, tl) in enumerate(rows):
        ph = update(ti, g1, g2, tm, tl)
        phase[i] = ph
        reason[i] = p.reason
        if ph is not _NO_DATA:  # (a NumPy scalar compared with a member would be slow)
            res[i] = p.residue_nm
            f1[i], f2[i], fth[i] = (
                p.gamma1_filtered_nm,
                p.gamma2_filtered_nm,
                p.theta_u_filtered_rad,
            )
            xc[i], fc[i] = p.contact_point_m, p.force_n
            if tracking:
                xs[i], fs[i] = p.contact_point_std_m, p.force_std_n
                thr[i] = p.detection_threshold_nm
    return out


def _warn_if_another_sensor(cfg: SensorConfig, recording: Recording) -> None:
    """A :class:`ConfigWarning` when the recording's own configuration is another sensor."""
    recorded = getattr(recording, "config", None)
    if recorded is None:
        return
    diff = cfg.sensor_differences(recorded)
    if diff:
        import warnings

        from beaksense.errors import ConfigWarning

        shown = "; ".join(diff[:4]) + ("; …" if len(diff) > 4 else "")
        warnings.warn(
            f"{recording.source}: estimated with a configuration of another sensor than the "
            f"recording's own (given vs recorded: {shown}); pass recording.config to use "
            "the recorded sensor",
            ConfigWarning,
            stacklevel=3,
        )


def run_streaming(
    cfg: SensorConfig,
    recording: Recording,
    gravity_compensation: bool = True,
    threshold_nm: float | None = None,
) -> PipelineResult:
    """Feed a recording sample by sample through :class:`StreamingPipeline`.

    ``cfg`` is used as given; if the recording carries another sensor's configuration
    (``recording.config``, read from its file) a :class:`~beaksense.errors.ConfigWarning`
    names the differences (pass ``recording.config`` to use the recorded sensor).
    """
    _warn_if_another_sensor(cfg, recording)
    p = StreamingPipeline(cfg, gravity_compensation, threshold_nm)
    r = recording
    out = step_samples(p, r.t, [r.gamma1, r.gamma2, r.theta_m, r.theta_l])
    out.events = p.finish()
    return out


#: Samples the batch pipeline works on at a time (any value gives the same results).
WORK_SAMPLES = 1 << 16

#: Samples of the first run through the array kernels after a contact (the paper method's
#: batch driver; each run without one is four times longer; any value gives the same
#: results).
RUN_SAMPLES = 4096

#: Per-sample loops of the batch pipeline (``BatchPipeline(kernel=...)``).
BATCH_KERNELS = ("auto", "compiled", "numpy")

#: Samples of one block from which ``kernel="auto"`` loads the compiled loops when numba
#: is installed but not yet imported: below it, numba's one-off start-up in a fresh process
#: (importing it, loading the cached machine code: ≈ 0.3 s) costs more than the compiled
#: loops save over the NumPy ones (≈ 60–80 ns/sample); measured 4.1e6–4.7e6 samples on the
#: development machine (``benchmarks/bench_files.py --batch`` reports both costs).
COMPILED_BREAK_EVEN_SAMPLES = 5_000_000

_COMPILED_MODULE = "beaksense.estimation.compiled_batch"


@functools.lru_cache(maxsize=1)
def _numba_installed() -> bool:
    return importlib.util.find_spec("numba") is not None


def compiled_batch_kernels() -> Any:
    """The module of compiled loops (:mod:`beaksense.estimation.compiled_batch`), or the
    reason it cannot be had (a str). Imports numba the first time."""
    if not _numba_installed():
        return "numba is not installed (pip install 'beaksense[fast]')"
    try:
        from beaksense.estimation import compiled_batch
    except ImportError as exc:  # numba present but unusable (e.g. an unsupported NumPy)
        return f"numba cannot be imported: {exc}"
    return compiled_batch


def uses_compiled_kernels(block_samples: int, kernel: str = "auto") -> bool:
    """Whether a block of ``block_samples`` goes through the compiled loops.

    ``"numpy"``: never; ``"compiled"``: always; ``"auto"``: when numba is installed and
    either already loaded by this module (its start-up is paid) or the block has at least
    :data:`COMPILED_BREAK_EVEN_SAMPLES` samples (it repays it). Does not import numba.
    """
    if kernel == "numpy":
        return False
    if kernel == "compiled" or _COMPILED_MODULE in sys.modules:
        return True
    return block_samples >= COMPILED_BREAK_EVEN_SAMPLES and _numba_installed()


def _batch_outputs(t: NDArray[np.float64], threshold_nm: float) -> PipelineResult:
    """The paper method's outputs for a block: the float columns uninitialised (each piece
    fills them), no uncertainty, a constant threshold (read-only views)."""
    n = t.size
    none = np.broadcast_to(np.float64(np.nan), (n,))
    return PipelineResult(
        t=t,
        phase=np.zeros(n, dtype=np.int8),
        residue_nm=np.empty(n),
        gamma1_filtered_nm=np.empty(n),
        gamma2_filtered_nm=np.empty(n),
        theta_u_filtered_rad=np.empty(n),
        contact_point_m=np.empty(n),
        force_n=np.empty(n),
        reason=np.full(n, Reason.NOT_ESTIMATING, dtype=np.int8),
        threshold_nm=threshold_nm,
        contact_point_std_m=none,
        force_std_n=none,
        detection_threshold_nm=np.broadcast_to(np.float64(threshold_nm), (n,)),
    )


class BatchPipeline(_PipelineBase):
    """The pipeline over blocks of samples, through the kernels' array twins.

    Each :meth:`process` call takes the next block of a recording and returns its
    per-sample outputs; the state (filters, free-motion model, phase, open event) carries
    over to the next block, so any split of a recording into blocks gives the outputs of
    :class:`StreamingPipeline` on it. Memory is O(block size).

    Parameters are those of :class:`StreamingPipeline`, and

    kernel : {"auto", "compiled", "numpy"}
        The paper method's per-sample recurrences (the low-pass filters and the phase
        walk: free-motion residue, impact, settle, release, re-arm): vectorised NumPy
        (``lfilter``, a residue search per free segment), or loops compiled with numba
        (:mod:`beaksense.estimation.compiled_batch`, the ``fast`` extra). ``"auto"``
        chooses per block (:func:`uses_compiled_kernels`). Both give the same results.

    Raises
    ------
    beaksense.errors.UsageError
        An unknown ``kernel``.
    beaksense.errors.MissingExtraError
        ``kernel="compiled"`` without a usable numba.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        gravity_compensation: bool = True,
        threshold_nm: float | None = None,
        kernel: str = "auto",
    ) -> None:
        if kernel not in BATCH_KERNELS:
            raise UsageError(f"kernel = {kernel!r} must be one of {', '.join(BATCH_KERNELS)}")
        self.kernel = kernel
        super().__init__(cfg, gravity_compensation, threshold_nm)
        self._compiled: Any = None  # the compiled loops' module, for the current block
        self._coef: NDArray[np.float64] | None = None  # their constants (built once)
        if kernel == "compiled":  # fail now, not at the first block, without numba
            reason = compiled_batch_kernels()
            if isinstance(reason, str):
                raise MissingExtraError(f"kernel = 'compiled' is unavailable: {reason}")

    def reset(self) -> None:
        """Forget all state, as a new pipeline."""
        self._reset_state()
        self.index = 0  # index of the next sample
        self._chunk = 512
        self._run = RUN_SAMPLES  # samples of the next run through the array kernels
        if self.method == "beaksense":
            self._stepper = StreamingPipeline(self._cfg, True, self.threshold_nm)
            self.events = self._stepper.events

    def finish(self) -> list[ContactEvent]:
        """Close the open event (end of recording) and return all events."""
        if self.method == "beaksense":
            self._finished = True
            self.current_event = None
            return self._stepper.finish()
        return super().finish()

    def _process_stepwise(
        self, t: NDArray[np.float64], cols: list[NDArray[np.float64]]
    ) -> PipelineResult:
        """The beaksense method's block: its scalar kernels, sample by sample (the same
        code as :class:`StreamingPipeline`, so the same results)."""
        p = self._stepper
        closed_before = len(self.events)
        out = step_samples(p, t, cols)
        self.index += t.size
        self.phase, self.current_event = p.phase, p.current_event
        out.events = self.events[closed_before:]
        return out

    def process(
        self,
        t_s: NDArray[np.float64],
        gamma1_nm: NDArray[np.float64],
        gamma2_nm: NDArray[np.float64],
        theta_m_rad: NDArray[np.float64],
        theta_l_rad: NDArray[np.float64] | None = None,
    ) -> PipelineResult:
        """Run the next block of samples; return its outputs and the events it closed.

        Long blocks are worked through in pieces of ``WORK_SAMPLES`` (same results): the
        temporaries stay small and in cache.
        """
        if self._finished:
            raise UsageError(_AFTER_FINISH)
        t = np.asarray(t_s, dtype=float)
        cols = [np.asarray(c, dtype=float) for c in (gamma1_nm, gamma2_nm, theta_m_rad)]
        cols.append(np.zeros(t.size) if theta_l_rad is None else np.asarray(theta_l_rad, float))
        if self.method == "beaksense":
            return self._process_stepwise(t, cols)
        self._compiled = None
        if uses_compiled_kernels(t.size, self.kernel):
            module = compiled_batch_kernels()
            self._compiled = None if isinstance(module, str) else module
        out = _batch_outputs(t, self.threshold_nm)
        closed_before = len(self.events)
        for a in range(0, t.size, WORK_SAMPLES):
            b = min(t.size, a + WORK_SAMPLES)
            self._process_piece(out, a, b, t[a:b], *(c[a:b] for c in cols))
        out.events = self.events[closed_before:]
        return out

    def _process_piece(
        self,
        out: PipelineResult,
        a: int,
        b: int,
        t: NDArray[np.float64],
        g1: NDArray[np.float64],
        g2: NDArray[np.float64],
        tm: NDArray[np.float64],
        tl: NDArray[np.float64],
    ) -> None:
        """Samples [a, b) of ``out``'s block."""
        k0, n = self.index, b - a
        self.index += n
        cb = self.conditioner.condition_arrays(k0, t, g1, g2, tm, tl)
        std_x, std_f, thr = out.contact_point_std_m, out.force_std_n, out.detection_threshold_nm
        assert std_x is not None and std_f is not None and thr is not None  # __post_init__
        piece = PipelineResult(
            t=out.t[a:b],
            phase=out.phase[a:b],
            residue_nm=out.residue_nm[a:b],
            gamma1_filtered_nm=out.gamma1_filtered_nm[a:b],
            gamma2_filtered_nm=out.gamma2_filtered_nm[a:b],
            theta_u_filtered_rad=out.theta_u_filtered_rad[a:b],
            contact_point_m=out.contact_point_m[a:b],
            force_n=out.force_n[a:b],
            reason=out.reason[a:b],
            contact_point_std_m=std_x[a:b],
            force_std_n=std_f[a:b],
            detection_threshold_nm=thr[a:b],
        )
        # the columns were allocated uninitialised: NaN where nothing is written (here, in
        # the piece, so that the memory is touched once and while it is in cache; the
        # compiled walk and the contact's steps write the residue of the samples they take)
        first = cb.first
        piece.residue_nm[: first if self._compiled is not None else n] = _NAN
        piece.contact_point_m[:] = _NAN
        piece.force_n[:] = _NAN
        for column in (
            piece.gamma1_filtered_nm,
            piece.gamma2_filtered_nm,
            piece.theta_u_filtered_rad,
        ):
            column[:first] = _NAN
        if first < n:
            self._process_valid(piece, cb, k0 + first, slice(first, n))
        bad = ~cb.ok
        if bad.any():
            piece.reason[bad & (piece.phase != _ESTIMATING)] = Reason.NON_FINITE_INPUT

    def _process_valid(self, out: PipelineResult, cb: Any, kb: int, s: slice) -> None:
        """Everything from the first usable sample ``s.start`` (stream index ``kb``) on:
        the free, settling and released samples in runs through the array kernels (NumPy
        or compiled), each run up to the next contact's first estimating sample; a
        contact's samples one at a time (:meth:`_step_contact`, the streaming path's
        own logic, with the plausibility rules of a held contact)."""
        if self.phase == _NO_DATA:
            i = s.start
            tl0 = float(cb.theta_l[i])
            theta_u0 = float(cb.theta_m[i]) + tl0
            self.filters.start(float(cb.gamma1[i]), float(cb.gamma2[i]), theta_u0, tl0)
            self.predictor.reset(theta_u0)
            self.phase = _FREE
        pos, stop, run = s.start, s.stop, self._run
        step = False  # the next sample is the per-sample code's
        while pos < stop:
            k = kb + pos - s.start
            if (
                step
                or self.phase == _ESTIMATING
                or self._held_impact is not None
                or (self.phase == _SETTLING and k >= self._phase_until)
            ):
                pos = self._step_samples(out, cb, k, pos, stop)
                run, step = RUN_SAMPLES, False
            else:
                end = min(stop, pos + run)
                reached = self._process_run(out, cb, k, slice(pos, end))
                step = reached < end
                run = run if step else run * 4
                pos = reached
        self._run = run

    def _step_samples(self, out: PipelineResult, cb: Any, k: int, pos: int, stop: int) -> int:
        """Samples from ``pos`` (stream index ``k``) one at a time with the streaming
        path's code (:meth:`_PipelineBase._paper_step`): an impact's candidate and the
        sample that decides it, a contact up to its release; up to ``stop``. The index
        after the last one."""
        ok, t = cb.ok, cb.t
        g1, g2, tm, tl = cb.gamma1, cb.gamma2, cb.theta_m, cb.theta_l
        phase, residue, reason = out.phase, out.residue_nm, out.reason
        f1, f2, fth = out.gamma1_filtered_nm, out.gamma2_filtered_nm, out.theta_u_filtered_rad
        xc, fc = out.contact_point_m, out.force_n
        step = self._paper_step
        for i in range(pos, stop):
            ph = step(
                k, bool(ok[i]), float(t[i]), float(g1[i]), float(g2[i]), float(tm[i]), float(tl[i])
            )
            phase[i] = ph
            reason[i] = self.reason
            residue[i] = self.residue_nm
            f1[i], f2[i], fth[i] = (
                self.gamma1_filtered_nm,
                self.gamma2_filtered_nm,
                self.theta_u_filtered_rad,
            )
            xc[i], fc[i] = self.contact_point_m, self.force_n
            k += 1
            if self._held_impact is None and (
                ph is _FREE or ph is _RELEASED or (ph is _SETTLING and k < self._phase_until)
            ):
                return i + 1
        return stop

    def _process_run(self, out: PipelineResult, cb: Any, kb: int, s: slice) -> int:
        """Free, settling and released samples from ``s.start`` (stream index ``kb``)
        through the array kernels, up to the first that needs the per-sample code (a free
        sample beyond the impact threshold, a contact's first estimating sample: its
        index) or ``s.stop``; the filters are left at the state after the last sample
        taken."""
        g1, g2, tm, tl = cb.gamma1[s], cb.gamma2[s], cb.theta_m[s], cb.theta_l[s]
        ok, t = cb.ok[s], cb.t[s]
        f1, f2, fth = (
            out.gamma1_filtered_nm[s],
            out.gamma2_filtered_nm[s],
            out.theta_u_filtered_rad[s],
        )
        f = self.filters
        before = (f.y1, f.y2, f.yth, f.yl)
        released_before = self.phase == _RELEASED
        compiled = self._compiled
        if compiled is not None:
            theta_model = np.empty(f1.size)
            self._filter_compiled(compiled, g1, g2, tm, tl, f1, f2, fth, theta_model)
            taken = self._walk_compiled(compiled, out, s, theta_model, g1, ok, t, kb)
        else:
            y1, y2, yth, ytl = f.filter_arrays(g1, g2, tm + tl, tl)
            f1[:], f2[:], fth[:] = y1, y2, yth
            theta_model = tm + ytl  # θm + low-passed θl (IMU) for the free-motion model
            free = self.predictor.block(theta_model, g1)
            taken = self._walk_phases(out.phase[s], out.residue_nm[s], free, ok, t, kb)
        if taken:  # the last valid sample taken: what a held one's gauges read instead
            seen = ok[:taken]
            j = taken - 1 - int(seen[::-1].argmax())
            if seen[j]:
                self._last_raw = (float(g1[j]), float(g2[j]), float(tm[j]), float(tl[j]))
            self._note_free(out.phase[s][:taken], seen, g1, g2, released_before)
        if taken < f1.size:  # stopped: the filters' state after the last sample taken
            f.y1, f.y2, f.yth, f.yl = before
            if taken:
                part = slice(0, taken)
                if compiled is not None:
                    scratch = [np.empty(taken) for _ in range(4)]
                    self._filter_compiled(
                        compiled, g1[part], g2[part], tm[part], tl[part], *scratch
                    )
                else:
                    f.filter_arrays(g1[part], g2[part], tm[part] + tl[part], tl[part])
        return s.start + taken

    def _note_free(
        self,
        phase: NDArray[Any],
        ok: NDArray[np.bool_],
        g1: NDArray[np.float64],
        g2: NDArray[np.float64],
        released_before: bool,
    ) -> None:
        """The valid free samples of a run into the window of the paper method's noise
        floor, as :meth:`_PipelineBase._paper_step` takes them one at a time: the window
        starts afresh at the first free sample after a release (``released_before``: the
        sample before the run was a released one)."""
        released = np.flatnonzero(phase == _RELEASED)
        start = 0
        if released.size or released_before:
            self._free_gauges.clear()
            start = int(released[-1]) + 1 if released.size else 0
        keep = np.flatnonzero((phase[start:] == _FREE) & ok[start : phase.size]) + start
        keep = keep[-self._free_gauges.maxlen :]  # type: ignore[operator]
        self._free_gauges.extend(zip(g1[keep].tolist(), g2[keep].tolist(), strict=True))

    def _filter_compiled(
        self,
        compiled: Any,
        g1: NDArray[np.float64],
        g2: NDArray[np.float64],
        tm: NDArray[np.float64],
        tl: NDArray[np.float64],
        f1: NDArray[np.float64],
        f2: NDArray[np.float64],
        fth: NDArray[np.float64],
        theta_model: NDArray[np.float64],
    ) -> None:
        """:meth:`SignalFilters.filter_arrays` by the compiled loop, into the outputs."""
        f = self.filters
        state = np.array([f.y1, f.y2, f.yth, f.yl])
        coef = np.array([f.b0, f.a, f.bl, f.al])
        c = np.ascontiguousarray
        compiled.filter_block(c(g1), c(g2), c(tm), c(tl), f1, f2, fth, theta_model, state, coef)
        f.y1, f.y2, f.yth, f.yl = state.tolist()

    def _walk_compiled(
        self,
        compiled: Any,
        out: PipelineResult,
        s: slice,
        theta_model: NDArray[np.float64],
        g1: NDArray[np.float64],
        ok: NDArray[np.bool_],
        t: NDArray[np.float64],
        kb: int,
    ) -> int:
        """:meth:`_walk_phases` by the compiled loop (the same phases and residues); the
        samples it walked."""
        p = self.predictor
        phase = out.phase[s]
        istate = np.array([int(self.phase), self._phase_until - kb, phase.size], dtype=np.int64)
        fstate = np.array([p.theta0_rad, p.ug0, p.static_nm, p.z0, p.z1, p.z2, p.z3])
        compiled.walk_block(
            phase,
            out.residue_nm[s],
            theta_model,
            np.cos(theta_model),
            np.ascontiguousarray(g1),
            np.ascontiguousarray(ok),
            istate,
            fstate,
            self._walk_coefficients(compiled),
        )
        (p.theta0_rad, p.ug0, p.static_nm, p.z0, p.z1, p.z2, p.z3) = fstate.tolist()
        self.phase = Phase(int(istate[0]))
        self._phase_until = kb + int(istate[1])
        return int(istate[2])

    def _walk_coefficients(self, compiled: Any) -> NDArray[np.float64]:
        """The compiled walk's ``coef``: the free-motion filters and the constants of the
        impact test (``compiled.WALK_CONSTANTS``)."""
        coef = self._coef
        if coef is None:
            p = self.predictor
            values = {
                "threshold_nm": self.threshold_nm,
                "gravity_m_s2": p.gravity_m_s2,
                "gravity_arm_kg": p.gravity_arm_kg,
            }
            coef = self._coef = np.array(
                [
                    *p.b_theta,
                    *p.b_gravity,
                    *p.a_den[1:],
                    *(values[name] for name in compiled.WALK_CONSTANTS),
                ],
                dtype=np.float64,
            )
        return coef

    def _walk_phases(
        self,
        phase: NDArray[np.int8],
        residue: NDArray[np.float64],
        free: FreeMotionBlock,
        ok: NDArray[np.bool_],
        t: NDArray[np.float64],
        kb: int,
    ) -> int:
        """Fill the phases of a run of free, settling and released samples, up to the
        first free one beyond the impact threshold or a contact's first estimating sample;
        return how many it filled (the free-motion model's state is that before the
        next)."""
        m = phase.size
        ph, pos = self.phase, 0
        while pos < m:
            if ph in (_RELEASED, _SETTLING):
                end = max(pos, self._phase_until - kb)
                if end >= m:
                    phase[pos:] = ph
                    pos = m
                    break
                phase[pos:end] = ph
                pos = end
                if ph == _SETTLING:  # the contact's first estimating sample: stepped
                    break
                ph = _FREE
                self.predictor.reset(float(free.theta[pos]))
            else:  # FREE until the first valid sample with |Γ1 − Γ1^p| > γ: the per-sample
                # code's (a held jump or an impact, decided by the sample after it)
                j = self._find_impact(pos, free, ok, residue)
                phase[pos:j] = _FREE
                self.predictor.predict_arrays(free.theta[pos:j])  # the model's state on
                pos = j
                break
        self.phase = ph
        return pos

    def _find_impact(
        self,
        start: int,
        free: FreeMotionBlock,
        ok: NDArray[np.bool_],
        residue: NDArray[np.float64],
    ) -> int:
        """Residues of the free segment from ``start``, chunk by chunk; the impact index
        (first valid sample with |Γ1 − Γ1^p| > γ, paper IV-A), or ``len`` if none."""
        m = residue.size
        gamma = self.threshold_nm
        segment = free.segment(start)
        coeffs = segment[1]
        # the segment's correction to the block pass (basis rows from the segment's start);
        # past the precomputed basis, or without Γ1, the block computes the residue itself
        basis = self.predictor.segment_basis(m - start)
        measured = free.gamma1_less_y
        pos, chunk = start, self._chunk
        while pos < m:
            end = min(m, pos + chunk)
            if basis is None or measured is None:
                r = free.residue(segment, pos, end)
            else:  # Γ1 − Y − basis @ coefficients (FreeMotionBlock.residue, inlined)
                r = basis[pos - start : end - start] @ coeffs
                np.subtract(measured[pos:end], r, out=r)
            residue[pos:end] = r
            np.abs(r, out=r)
            over = r > gamma
            h = int(over.argmax())
            if over[h]:
                if not ok[pos + h]:  # the first crossing is a held sample: look further
                    hits = np.flatnonzero(over & ok[pos:end])
                    h = int(hits[0]) if hits.size else -1
                if h >= 0:
                    residue[pos + h + 1 : end] = np.nan
                    self._chunk = max(64, pos + h + 1 - start)
                    return pos + h
            pos, chunk = end, chunk * 4
        return m


def run_batch(
    cfg: SensorConfig,
    recording: Recording,
    gravity_compensation: bool = True,
    threshold_nm: float | None = None,
    kernel: str = "auto",
) -> PipelineResult:
    """Whole-array pipeline (:class:`BatchPipeline` in one block, its ``kernel``); same
    results as :func:`run_streaming` (and the same warning when ``recording.config``
    describes another sensor than ``cfg``)."""
    _warn_if_another_sensor(cfg, recording)
    p = BatchPipeline(cfg, gravity_compensation, threshold_nm, kernel)
    out = p.process(
        recording.t, recording.gamma1, recording.gamma2, recording.theta_m, recording.theta_l
    )
    out.events = p.finish()
    return out
