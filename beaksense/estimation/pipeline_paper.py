"""The paper method's per-sample state machine (``[estimator] method = "paper"``, and the
K = 0 baseline of either method): free → settling → estimating → released, one conditioned
sample at a time, shared by the streaming and the batch driver.

* **free**: the impact rule |Γ1 − Γ1^p| > γ (paper IV-A) on the free-motion model's
  prediction, a residue beyond γ held for a sample (a wild reading comes straight back);
* **settling**: ``settle_s`` after the impact, the detector off;
* **estimating**: eqs. 10–12 on the low-pass-filtered signals with the plausibility rules
  of a held contact, until the filtered force falls below ``release_force_n``;
* **released**: ``rearm_s``, then the free-motion model restarts at equilibrium.
"""

from __future__ import annotations

from beaksense.estimation.detection import beyond_threshold
from beaksense.estimation.events import ContactEvent, Phase
from beaksense.estimation.pipeline_base import (
    _ESTIMATING,
    _FREE,
    _NAN,
    _NON_FINITE_INPUT,
    _NOT_ESTIMATING,
    _RELEASED,
    _SETTLING,
    _VALID,
    _PipelineBase,
)
from beaksense.estimation.tracking import DELAY_SAMPLES, window_noise_std


class PaperMethod(_PipelineBase):
    """The paper method's per-sample steps (:meth:`_paper_step`), for both drivers."""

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
                    if ok and beyond_threshold(residue, self.threshold_nm):  # (no hold: an impact)
                        phase = self._paper_impact(k, t_s)
            elif ok and beyond_threshold(residue, self.threshold_nm):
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
