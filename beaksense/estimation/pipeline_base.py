"""What the two methods' state machines share: the kernels of a configuration, the event
bookkeeping and the plausibility rules of a held contact.

:class:`_PipelineBase` builds the kernels (input conditioning, low-pass filters, the
free-motion model, eqs. 10–12, and for the beaksense method its observer, tracker,
auto-zero and detector), holds the phase and the events, closes an event (its reason, a
flat top, the object's compliance) and judges each valid sample of a held contact
(:meth:`_PipelineBase._plausible_in_contact`). The per-sample state machines are the
methods' own: :mod:`beaksense.estimation.pipeline_paper` and
:mod:`beaksense.estimation.pipeline_beaksense`.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass

from beaksense.config import SensorConfig
from beaksense.estimation.body_motion import BodyMotionObserver, BodyMotionSettings
from beaksense.estimation.compliance import compliance_from_config
from beaksense.estimation.conditioning import InputConditioner
from beaksense.estimation.contact import ContactEstimator, Reason
from beaksense.estimation.detection import (
    ContactPlausibility,
    DetectorSettings,
    ImpactDetector,
)
from beaksense.estimation.events import ContactEvent, Phase
from beaksense.estimation.frequency import FrequencyEstimator
from beaksense.estimation.lowpass import SignalFilters
from beaksense.estimation.observer import FreeMotionObserver
from beaksense.estimation.tracking import (
    DELAY_SAMPLES,
    RING_MEMORY_S,
    ContactTracker,
    GaugeZero,
    TrackerSettings,
)
from beaksense.model.free_motion import FreeMotionPredictor, free_motion_model


@functools.lru_cache(maxsize=8)
def frequency_estimator(cfg: SensorConfig) -> FrequencyEstimator:
    """The contact-mode frequency witness of ``cfg`` (built once per configuration)."""
    return FrequencyEstimator.from_config(cfg)


_AFTER_FINISH = (
    "a sample after finish(): finish() closed the recording and its open event; call "
    "reset() (or make a new pipeline) to start another"
)


# Module-level names of the members for the per-sample path: looking up ``Phase.FREE`` on
# the class costs ~0.2 µs in CPython 3.11, a global ~0.01 µs. The per-sample path compares
# members by identity (each phase and reason is one object).
_NO_DATA, _FREE, _SETTLING, _ESTIMATING, _RELEASED = Phase
_VALID, _NOT_ESTIMATING, _NON_FINITE_INPUT = (
    Reason.VALID,
    Reason.NOT_ESTIMATING,
    Reason.NON_FINITE_INPUT,
)
_NAN = math.nan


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
        # 3√2 EI / x_low [N·m/rad] (:meth:`_closing_step_nm`)
        x_low = cfg.gauges.x2_m - est.grasp_zone_tolerance_m
        self._closing_gain_nm = (
            3.0 * math.sqrt(2.0) * cfg.flexural_rigidity_nm2 / x_low if x_low > 0.0 else math.inf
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

    def _contact_floor(self) -> float:
        """The noise floor of the contact plausibility check [N²·m²]: 2 σ_M² (a change
        holds two samples' noise) and, for the beaksense method, σ_b² (the offsets')."""
        if self.method != "beaksense":
            return self._paper_floor
        zero = self.zero
        noise, offset = zero.noise_std_nm, zero.offset_std_nm
        return 2.0 * noise * noise + offset * offset

    def _closing_step_nm(self, theta_u_rad: float) -> float:
        """The most the closing can add to ‖M‖ in one sample [N·m], from the beam's
        rotation since the last valid sample |Δθ| (the measured closing speed × T): an
        object held at x ≥ x_low (the grasp zone's lower end) deflects the beam there by
        x |Δθ| in a sample at most, the cantilever's 3EI/x³ turns that into a force and
        M1 = F x changes by 3 EI |Δθ| / x ≤ 3 EI |Δθ| / x_low, |ΔM2| ≤ |ΔM1| (√2 on ‖ΔM‖).
        ∞ with no valid sample before or the grasp zone reaching the root."""
        dtheta = abs(theta_u_rad - (self._last_raw[2] + self._last_raw[3]))
        if not math.isfinite(dtheta):
            return math.inf
        return self._closing_gain_nm * dtheta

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
            closing = self._closing_step_nm(tm + tl)
            if ref is None:  # nothing valid before it: it is the reference
                check.start(m1, m2, self._contact_floor(), closing)
                self._add_ring(g1, g2)
                self._last_raw = (g1, g2, tm, tl)
                return True
            # judged against the valid sample before it (the impact's, the last settling
            # one), C at that sample's load
            check.start(ref[0], ref[1], self._contact_floor(), closing)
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
