"""The beaksense method's per-sample state machine (``[estimator] method = "beaksense"``).

Free motion runs the free-motion observer, the auto-zero of the gauges' offsets and the
CUSUM impact detector; at an impact the offsets go back to the detector's change point
and the contact tracker estimates from the next sample on; a release needs the force
below ``release_force_n`` for ``release_s``; the re-arm time after it holds a one-sample
jump as a contact does. Both drivers run it through the streaming path
(:meth:`BeaksenseMethod._update_tracking`; the batch driver steps a streaming pipeline).
"""

from __future__ import annotations

from collections.abc import Callable

from beaksense.errors import UsageError
from beaksense.estimation.conditioning import Sample
from beaksense.estimation.contact import Reason
from beaksense.estimation.events import ContactEvent, Phase
from beaksense.estimation.pipeline_base import (
    _AFTER_FINISH,
    _ESTIMATING,
    _FREE,
    _NAN,
    _NO_DATA,
    _NON_FINITE_INPUT,
    _NOT_ESTIMATING,
    _RELEASED,
    _SETTLING,
    _VALID,
    _PipelineBase,
)


class BeaksenseMethod(_PipelineBase):
    """The beaksense method's per-sample steps (:meth:`_update_tracking`)."""

    # the kernels' scalar steps, bound once by the streaming driver (StreamingPipeline)
    _condition: Callable[..., Sample | None]
    _filter: Callable[..., tuple[float, float, float, float]]
    _observe: Callable[..., tuple[float, float]]
    _track: Callable[..., tuple[float, float, float, float, Reason]]
    _body_step: Callable[..., float]
    _detect: Callable[..., bool]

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
