"""The grasp controller: approach, impact, force regulation, release — one sample at a time.

Fed by the streaming pipeline's estimates (:class:`beaksense.estimation.pipeline.
StreamingPipeline`) and the board-reported motor-side angle θm, it returns the
motor-angle command θ_cmd for the next sample. Plain Python floats, no NumPy, O(1) state,
and it never raises on a bad sample.

Modes (:class:`ControlMode`)::

    idle ──start()──▶ approach ──impact detected──▶ contact ──release() / lost contact /
        ▲          (at the approach rate)       (force loop)    a fault──▶ release (opens
        └──────────────────────────────────────────────── at the release rate) ──┘

Force law (contact mode), in velocity form, every sample with a usable estimate:

    θ_cmd ← θ_cmd − (T/τ) (F_ref − F̄) / G(x̂_c),    1/G = x_c²/(3EI) + c x_c + C_o/x_c

F̄ the low-passed force estimate, c the configured servo compliance, C_o the object's
(estimated during the grasp, :class:`beaksense.estimation.compliance.ComplianceEstimator`):
the same first-order integral loop of time constant τ (``loop_time_constant_s``) wherever
the object is, slower once settled; the engagement's ramp (:mod:`beaksense.control.engage`),
the contact-mode damper near the hub (:class:`beaksense.control.damping.ModeDamper`), the
tuning constants (:mod:`beaksense.control.tuning`) and the safety layer
(:mod:`beaksense.control.safety`: held commands on invalid estimates, the soft landing,
the guard, the setpoint caps of :mod:`beaksense.control.caps`, the range, rate and lead of
every command, a motor that does not follow as a link fault) are described in
docs/control.md. Anti-windup: the law's integrator *is* the command, so whatever limit
clips the command clips the integrator with it.
"""

from __future__ import annotations

import math
from typing import Any

from beaksense.control.caps import (
    CAP_FORCE_LIMIT,
    CAP_FULL_SCALE,
    CAP_MOTOR_TRAVEL,
    CAP_REASONS,
    CAP_VALIDITY,
    DEFLECTION_SETPOINT_FRACTION,
    MOMENT_RANGE_FRACTION,
    MOTOR_RANGE_FRACTION,
    SETPOINT_FRACTION,
    setpoint_cap_at,
)
from beaksense.control.damping import MAX_CONTACT_POINT_M, ModeDamper, interp_clamped
from beaksense.control.engage import ENGAGE_PERIODS, EngagementRamp
from beaksense.control.modes import (
    _ESTIMATING,
    _REASON_NON_FINITE,
    _REASON_UNCERTAIN,
    _REASON_VALID,
    _RELEASED,
    _SETTLING,
    ControlMode,
)
from beaksense.control.safety import (
    ESTIMATE_IMPLAUSIBLE,
    ESTIMATE_OVER_LIMIT,
    MOTOR_NOT_FOLLOWING,
    TRACKING_WINDOW,
    MotorTracker,
    clamp_angle,
    estimate_fault,
    force_bound_n,
    implausible_jump,
    limit_command,
)
from beaksense.control.schedule import plant_gain_n_per_rad, series_gain_n_per_rad
from beaksense.control.settings import (
    APPROACH_FLOOR_COUNTS,
    APPROACH_FORCE_RATE_N_PER_S,
    APPROACH_RATE_PER_N,
    ControlSettings,
    approach_rate_rad_s,
    pipeline_config,
)
from beaksense.control.tuning import (
    APPROACH_RAMP_S,
    COMPLIANCE_SIGMAS,
    CONFIRM_FORCE_N,
    CONFIRM_S,
    CONFIRM_SETPOINT_FRACTION,
    FAST_BAND,
    FAST_SIGMAS,
    GUARD_FRACTION,
    HOLD_BAND,
    HOLD_SAMPLES,
    HOLD_SIGMAS,
    HOLD_SLOWDOWN,
    LIGHT_FORCE_N,
    REENGAGE_GAIN_RATIO,
    SOFT_LANDING_FORCE_N,
    SOFT_LANDING_SIGMAS,
    UNUSABLE_STD_FLOOR_N,
    UNUSABLE_STD_FRACTION,
)
from beaksense.estimation.compliance import ComplianceEstimator

_IDLE, _APPROACH, _CONTACT, _RELEASE = ControlMode


class GraspController:
    """Per-sample grasp force controller (see the module docstring).

    Parameters
    ----------
    settings : ControlSettings
    command_rad : float
        The initial motor-angle command (normally the current θm; kept within
        [``min_angle_rad``, ``open_angle_rad``]).

    Attributes (after each :meth:`step`)
    ------------------------------------
    mode : ControlMode
    command_rad : float
        The command just returned [rad].
    setpoint_n : float
        The setpoint in force after the caps [N] (nan outside contact).
    cap_n, cap_reason : float, str
        In contact: the largest setpoint at x̂_c and what sets it (:data:`CAP_REASONS`);
        ``cap_reason`` is "" while the setpoint is under it.
    fault : str
        Why the last release happened ("" = on request or none yet): ``"lost_contact"``,
        ``"invalid_estimates"``, ``"no_contact"`` (the approach reached ``min_angle_rad``),
        ``"estimate_over_limit"``, ``"estimate_implausible"``, ``"motor_not_following"``,
        or a link fault named by :meth:`link_fault` (``"board_reset"``, ``"board_stalled"``).
    resyncs : int
        Resynchronisations on the board-reported angle so far.
    """

    def __init__(self, settings: ControlSettings, command_rad: float) -> None:
        self.settings = s = settings
        T = s.sample_period_s
        self._alpha = T / s.loop_time_constant_s
        self._alpha_hold = self._alpha / HOLD_SLOWDOWN
        self._fast_band = FAST_BAND
        self._inside = 0
        self._max_step = s.max_rate_rad_s * T
        self._close_step = min(approach_rate_rad_s(s, s.force_n) * T, self._max_step)
        self._open_step = min(s.release_rate_rad_s * T, self._max_step)
        self._invalid_limit = max(1, round(s.invalid_hold_s / T))
        self._confirm_samples = max(1, round(CONFIRM_S / T))
        self._ramp_per_sample = T / APPROACH_RAMP_S
        g = self._filter_gain = 1.0 - math.exp(-s.force_filter_rad_s * T)
        self._filter_noise = math.sqrt(g / (2.0 - g))  # σ_F̄ / σ_F for white noise
        self._mean_gain = 1.0 / HOLD_SAMPLES
        self.reference_n = s.force_n
        self._tracker = MotorTracker(s.tracking_tolerance_rad)
        self._catch_up = 0  # samples left at the approach's step after the motor lagged
        self._damper: ModeDamper | None = None
        if s.mode_damping_gain > 0.0 and s.mode_phases_rad:
            self._damper = ModeDamper(
                s.mode_points_m,
                s.mode_frequencies_rad_s,
                s.mode_phases_rad,
                s.mode_damping_gain,
                T,
            )
        self._ramp = EngagementRamp(s)
        self.resyncs = 0
        self._compliance = ComplianceEstimator(
            s.flexural_rigidity_nm2, s.compliance_rad_per_nm, s.length_m, T
        )
        self.reset(command_rad)

    def reset(self, command_rad: float) -> None:
        """Idle, holding ``command_rad`` (within the command range; a non-finite one is
        taken as the open angle)."""
        s = self.settings
        c = float(command_rad) if command_rad - command_rad == 0.0 else s.open_angle_rad
        self.mode = _IDLE
        self.command_rad = clamp_angle(c, s.min_angle_rad, s.open_angle_rad)
        self._catch_up = 0
        self.setpoint_n = math.nan
        self.cap_n = math.nan
        self.cap_reason = ""
        self.last_contact_point_m = math.nan
        self.fault = ""
        self._invalid = 0
        self._approach_samples = 0
        self._force_filtered = math.nan
        self._error_mean = 0.0
        self._engaged = False
        self._reengaged = False
        self._ramp.reset()
        self._release_samples = 0
        self._damping_rad = 0.0
        self._impact_command_rad = math.nan
        self._bound_ref_n = math.nan
        self._theta_m = self._theta_m_prev = math.nan
        self._last_force_n = self._last_force_std_n = self._last_theta_m = math.nan
        self._last_gain = 0.0
        self._object_compliance = 0.0
        self._compliance.reset()
        self._tracker.reset(self.command_rad)
        if self._damper is not None:
            self._damper.reset()

    # --- requests -----------------------------------------------------------------
    def start(self) -> None:
        """Begin the approach (from idle; ignored otherwise)."""
        if self.mode is _IDLE:
            self.mode = _APPROACH
            self.fault = ""
            self._approach_samples = 0
            self._invalid = 0

    def set_force(self, force_n: float) -> None:
        """Change the setpoint F_ref [N] (takes effect at the next sample; capped, see
        the module docstring)."""
        if force_n > 0.0 and force_n == force_n:
            if force_n != self.reference_n:
                self._inside = 0  # converge fast again
            self.reference_n = float(force_n)

    def release(self, fault: str = "") -> None:
        """Open (speeding up to the release rate over ``APPROACH_RAMP_S``) to
        ``open_angle_rad``, then idle."""
        if self.mode is not _IDLE:
            if self.mode is not _RELEASE:
                self._release_samples = 0
            self.mode = _RELEASE
            self.fault = fault
            self.setpoint_n = math.nan

    def link_fault(self, kind: str) -> None:
        """The link failed (``kind``: a board reset, a stalled board): resynchronise on the
        last board-reported angle and open from there."""
        self._resync()
        if self.mode is not _IDLE:
            self.release(kind)

    def command_missed(self) -> float:
        """The last command missed the board's read (a late reply: the board takes it with
        the next one, and only the newer counts), so the motor stood still a period: the
        next command makes up only the share cos(ω1 T) of that missed closing step (none
        beyond a quarter period of the first contact mode at x̂_c; none in the approach),
        and steps from there. Stood still then made up in one period, the motor's motion
        deviates by −1 step then +r: the contact mode rings as |1 − r e^(−iω1T)|, least at
        r = cos ω1T — near the hub, where the mode is slow, making it up at once rings it
        least; towards the tip, where it is fast, not making it up at all. Only in the
        approach and in contact, and only for a command that closed (an opening one
        stands). Returns the share of the step taken back (0 when nothing changed)."""
        last = self._tracker.last_two()
        if self.mode not in (_APPROACH, _CONTACT) or last is None or not last[0] > last[1]:
            return 0.0
        before, latest = last
        s = self.settings
        back = 1.0
        x = self.last_contact_point_m
        if self.mode is _CONTACT and x == x and s.mode_frequencies_rad_s:
            w = interp_clamped(s.mode_points_m, s.mode_frequencies_rad_s, x)
            r = math.cos(w * s.sample_period_s)
            back = 1.0 - r if r > 0.0 else 1.0
        # the board kept the command before at that read: so does the tracker's record of
        # what the motor was asked for; the command steps back by the share not made up
        self.command_rad = latest + back * (before - latest)
        self._tracker.replace_last(before)
        return back

    def _resync(self) -> None:
        """The command from the board-reported angle: θm, moved on by the motor's own
        opening over the two samples θm lags behind (a reported angle is two samples old),
        and never below the last command — a resynchronisation never closes."""
        s = self.settings
        tm = self._theta_m
        if tm == tm:
            prev = self._theta_m_prev
            rate = tm - prev if prev == prev and tm > prev else 0.0
            target = tm + 2.0 * rate
            if target > self.command_rad:
                self.command_rad = clamp_angle(target, s.min_angle_rad, s.open_angle_rad)
        self._tracker.reset(self.command_rad)
        self._release_samples = 0  # the release speeds up from rest again
        self.resyncs += 1

    # --- the caps -----------------------------------------------------------------
    def capped_setpoint_n(self, contact_point_m: float) -> float:
        """F_ref after the caps at ``contact_point_m`` (:meth:`setpoint_cap`)."""
        cap = self.setpoint_cap_n(contact_point_m)
        ref = self.reference_n
        return ref if ref < cap else cap

    def setpoint_cap_n(
        self, contact_point_m: float, impact_command_rad: float | None = None
    ) -> float:
        """The largest setpoint [N] the controller regulates at ``contact_point_m``
        (:meth:`setpoint_cap`)."""
        return self.setpoint_cap(contact_point_m, impact_command_rad)[0]

    def setpoint_cap(
        self, contact_point_m: float, impact_command_rad: float | None = None
    ) -> tuple[float, str]:
        """The largest setpoint [N] at ``contact_point_m`` and what sets it
        (:data:`CAP_REASONS`): ≤ 80 % of the force limit, ≤ 90 % of the force whose linear
        tip deflection reaches the estimator's validity limit (``deflection_limit_fraction``
        of L), F x_c ≤ 90 % of the gauges' range, and ≤ 95 % of what the motor's travel
        from ``impact_command_rad`` (default: this grasp's impact; none before one) to
        ``min_angle_rad`` can push."""
        start = self._impact_command_rad if impact_command_rad is None else impact_command_rad
        return setpoint_cap_at(
            self.settings, contact_point_m, start, self.object_compliance_m_per_n
        )

    @property
    def object_compliance_m_per_n(self) -> float:
        """The object's compliance the gain schedule uses [m/N]: the lower 2σ bound of the
        online estimate (:class:`beaksense.estimation.compliance.ComplianceEstimator` on
        this contact's quasi-static samples), 0 until there is one — a compliance taken
        too small leaves G too large, so the loop's steps too small: slower, not less
        stable."""
        return self._object_compliance

    def force_bound_n(self) -> float:
        """The largest true force this grasp may reach now [N] (:func:`beaksense.control.
        safety.force_bound_n` of the setpoint; after a step down, of the old one until the
        loop has settled on the new)."""
        ref = self.setpoint_n if self.setpoint_n == self.setpoint_n else self.reference_n
        b = self._bound_ref_n
        return force_bound_n(b if b == b and b > ref else ref, self.settings.force_limit_n)

    # --- the sample ---------------------------------------------------------------
    def step(
        self,
        phase: int,
        reason: int,
        force_n: float,
        contact_point_m: float,
        contact_point_std_m: float,
        force_std_n: float,
        theta_m_rad: float,
    ) -> float:
        """One sample: the pipeline's phase and estimate, the encoder's θm → θ_cmd [rad].

        Parameters
        ----------
        phase : int
            The pipeline's phase after this sample (``Phase``).
        reason : int
            The estimate's reason code (``Reason``): 0 = valid; 8 (``UNCERTAIN``, only x̂_c
            is too uncertain) is regulated with the gain at x̂_c − 2σ_x (a larger gain:
            smaller, safe steps); any other reason holds the command.
        force_n, contact_point_m, contact_point_std_m, force_std_n : float
            F̂ [N], x̂_c [m], 1σ of x̂_c [m], 1σ of F̂ [N] (nan when not estimating).
        theta_m_rad : float
            The measured (board-reported) motor-side angle θm at this sample [rad].
        """
        s = self.settings
        prev = self.command_rad
        tm_ok = theta_m_rad - theta_m_rad == 0.0
        if tm_ok:
            self._theta_m_prev = self._theta_m
            self._theta_m = theta_m_rad
            if self.mode is not _CONTACT:  # the motor's motion up to the contact
                self._compliance.add(theta_m_rad, math.nan, math.nan, False)
        if self.mode is not _IDLE and tm_ok and self._tracker.lost(theta_m_rad):
            # the motor left the span of the last commands: a link fault; resynchronise
            # on the reported angle and open from there (a release already under way goes
            # on from there)
            was = self.mode
            self._resync()
            if was is not _RELEASE:
                self.release(MOTOR_NOT_FOLLOWING)
            self._tracker.push(self.command_rad)
            return self.command_rad
        new = self._advance(
            phase, reason, force_n, contact_point_m, contact_point_std_m, force_std_n, theta_m_rad
        )
        behind = self.mode is not _IDLE and self._tracker.behind(theta_m_rad)
        if behind:
            self._catch_up = TRACKING_WINDOW
        elif self._catch_up > 0:
            # the motor lagged its commands (a slow link, late replies) and the command
            # held: it resumes at the approach's step for a window of commands, not with
            # the error that piled up meanwhile — a link still slow would take those steps
            # late and at once, and a release while they are on their way opens the motor
            # in one jump that rings the beam back into the object
            self._catch_up -= 1
            if new < prev - self._close_step:
                new = prev - self._close_step
        new = limit_command(
            new,
            prev,
            theta_m_rad,
            self._close_allowed,
            self._max_step,
            s.min_angle_rad,
            s.open_angle_rad,
            s.tracking_tolerance_rad,
            behind,
        )
        self.command_rad = new
        self._tracker.push(new)
        if self.mode is _RELEASE and new >= s.open_angle_rad:
            self.mode = _IDLE
        return new

    def _advance(
        self,
        phase: int,
        reason: int,
        force_n: float,
        contact_point_m: float,
        contact_point_std_m: float,
        force_std_n: float,
        theta_m_rad: float,
    ) -> float:
        """The mode's new command (before :func:`limit_command`); sets ``_close_allowed``,
        the closing step the lead limit allows."""
        mode = self.mode
        s = self.settings
        cmd = self.command_rad
        self._close_allowed = 0.0
        if mode is _APPROACH:
            if phase in (_SETTLING, _ESTIMATING):
                mode = self.mode = _CONTACT
                self._impact_command_rad = cmd
                self._invalid = 0
                self._inside = 0
                self._engaged = False
                self._reengaged = False
                self._force_filtered = math.nan
                self._error_mean = 0.0
                self._damping_rad = 0.0
                self._bound_ref_n = math.nan
                self._last_force_n = math.nan
                self._object_compliance = 0.0
                self._compliance.reset()
                if self._damper is not None:
                    self._damper.reset()
            elif reason == _REASON_NON_FINITE:
                # the pipeline's inputs are invalid (saturated, non-finite): the impact
                # detector cannot see, so the approach pauses (and speeds up from rest
                # again after); after invalid_hold_s of it, release
                self._approach_samples = 0
                self._invalid += 1
                if self._invalid >= self._invalid_limit:
                    self.release("invalid_estimates")
                    mode = _RELEASE
                else:
                    return cmd
            else:
                self._invalid = 0
                n = self._approach_samples = self._approach_samples + 1
                ramp = n * self._ramp_per_sample
                step = self._close_step * (ramp if ramp < 1.0 else 1.0)
                self._close_allowed = step
                cmd -= step
                if cmd <= s.min_angle_rad:
                    cmd = s.min_angle_rad
                    self.release("no_contact")
                return cmd
        if mode is _CONTACT:
            self._close_allowed = self._close_step
            usable = reason in (_REASON_VALID, _REASON_UNCERTAIN) and force_n - force_n == 0.0
            self._compliance.add(theta_m_rad, force_n, contact_point_m, usable)
            fault = ""
            if phase == _RELEASED or phase < _SETTLING:  # the pipeline lost the contact
                fault = "lost_contact"
            elif usable and force_n > s.force_limit_n:  # beyond the limit, whatever its σ
                fault = ESTIMATE_OVER_LIMIT
            elif not (
                reason in (_REASON_VALID, _REASON_UNCERTAIN)
                and force_n - force_n == 0.0  # finite (nan and ±inf fail)
                and theta_m_rad - theta_m_rad == 0.0
                and contact_point_m - contact_point_m == 0.0
                and not force_std_n > self._usable_std_n()  # (a nan σ passes)
            ):
                self._invalid += 1
                if self._invalid < self._invalid_limit:
                    if (
                        (
                            not self._engaged
                            or (self._ramp.shaped_n == self._ramp.shaped_n and not self._reengaged)
                        )
                        and force_n == force_n
                        and force_n < self._confirm_force_n()
                        and self._invalid <= self._confirm_samples
                    ):
                        # the impact is detected but not yet confirmed by an estimate (or
                        # the loop is still in its engagement ramp, which has not pushed
                        # past the approach): the approach goes on at its rate while the
                        # force is below the confirmation level (the pipeline would take a
                        # contact that stays under its release force for a lost one);
                        # nothing closes faster than the approach did
                        return cmd - self._close_step
                    return cmd  # hold: never push blind
                fault = "invalid_estimates"
            else:
                fault = estimate_fault(
                    force_n,
                    force_std_n,
                    contact_point_m,
                    self.force_bound_n(),
                    s.force_limit_n,
                    s.length_m,
                )
                prev_f = self._last_force_n
                if (
                    not fault
                    and self._inside >= HOLD_SAMPLES
                    and prev_f == prev_f
                    and implausible_jump(
                        force_n,
                        prev_f,
                        force_std_n,
                        self._last_force_std_n,
                        self._last_gain * abs(theta_m_rad - self._last_theta_m),
                        self.setpoint_n,
                    )
                ):
                    fault = ESTIMATE_IMPLAUSIBLE
                self._last_force_n, self._last_force_std_n = force_n, force_std_n
                self._last_theta_m = theta_m_rad
                if not fault:
                    return self._regulate(
                        reason,
                        force_n,
                        contact_point_m,
                        contact_point_std_m,
                        force_std_n,
                        theta_m_rad,
                    )
            self.release(fault)
            mode = _RELEASE
        if mode is _RELEASE:
            if cmd < s.open_angle_rad:
                n = self._release_samples = self._release_samples + 1
                ramp = n * self._ramp_per_sample  # a rate step would jolt the held object
                cmd += self._open_step * (ramp if ramp < 1.0 else 1.0)
            return cmd
        return cmd

    def _usable_std_n(self) -> float:
        """An estimate whose own 1σ is above this [N] is held on like an invalid one."""
        f = UNUSABLE_STD_FRACTION * self.reference_n
        return f if f > UNUSABLE_STD_FLOOR_N else UNUSABLE_STD_FLOOR_N

    def _confirm_force_n(self) -> float:
        """Until the first usable estimate the approach goes on below this force [N]."""
        f = CONFIRM_SETPOINT_FRACTION * self.reference_n
        return f if f < CONFIRM_FORCE_N else CONFIRM_FORCE_N

    def _regulate(
        self,
        reason: int,
        force_n: float,
        contact_point_m: float,
        contact_point_std_m: float,
        force_std_n: float,
        theta_m_rad: float,
    ) -> float:
        """The force law on a usable estimate (contact mode)."""
        s = self.settings
        cmd = self.command_rad
        self._invalid = 0
        first = not self._engaged
        self._engaged = True
        x = contact_point_m
        if reason == _REASON_UNCERTAIN:  # schedule on the high-gain end of ±2σ
            sx = contact_point_std_m
            x = x - 2.0 * sx if sx == sx else s.x2_m
        x = s.x2_m if x < s.x2_m else (s.length_m if x > s.length_m else x)
        self.last_contact_point_m = x
        c_o, c_std = self._compliance.result(contact_point_m, contact_point_std_m)
        if c_o == c_o:
            lower = c_o - COMPLIANCE_SIGMAS * c_std
            self._object_compliance = lower if lower > 0.0 else 0.0
        gain = self._last_gain = self.plant_gain(x)
        if (
            not first
            and not self._reengaged
            and self._object_compliance > 0.0
            and gain * REENGAGE_GAIN_RATIO
            < series_gain_n_per_rad(x, s.flexural_rigidity_nm2, s.compliance_rad_per_nm)
        ):
            first = True  # the loop speeds up: ramp the reference again (engage.py)
            self._reengaged = True  # (not an engagement: no approach on invalid estimates)
        ref, why = self.setpoint_cap(x)
        self.cap_n = ref
        if self.reference_n < ref:
            ref, why = self.reference_n, ""
        self.cap_reason = why
        if self.setpoint_n == self.setpoint_n and ref < self.setpoint_n:
            b = self._bound_ref_n  # a step down: the bound keeps the old setpoint for now
            self._bound_ref_n = self.setpoint_n if not (b == b and b > self.setpoint_n) else b
        self.setpoint_n = ref
        sigma = force_std_n if force_std_n == force_std_n else 0.0
        damper = self._damper
        y = self._force_filtered
        y = force_n if y != y else y + self._filter_gain * (force_n - y)
        self._force_filtered = y
        err = ref - y
        m = self._max_step
        # two speeds: τ while converging, HOLD_SLOWDOWN·τ once the mean error over
        # ~HOLD_SAMPLES has stayed within the hold band for HOLD_SAMPLES (the share of the
        # noise of F̂ in the force, ∝ √(T/τ), halves); back to τ once that mean leaves the
        # fast band. Both bands are relative to F_ref but at least HOLD_SIGMAS / FAST_SIGMAS
        # of the filtered estimate's own noise, so that the noise alone neither holds a real
        # error nor speeds the loop up.
        noise = self._filter_noise * sigma
        e_mean = self._error_mean + self._mean_gain * (err - self._error_mean)
        self._error_mean = e_mean
        fast = self._fast_band * ref
        fast = fast if fast > FAST_SIGMAS * noise else FAST_SIGMAS * noise
        hold = HOLD_BAND * ref
        hold = hold if hold > HOLD_SIGMAS * noise else HOLD_SIGMAS * noise
        if e_mean > fast or -e_mean > fast:
            self._inside = 0
        elif e_mean < hold and -e_mean < hold:
            self._inside += 1
        if self._inside >= HOLD_SAMPLES:
            self._bound_ref_n = math.nan  # settled on the setpoint: its own bound applies
        alpha = self._alpha if self._inside < HOLD_SAMPLES else self._alpha_hold
        if x <= MAX_CONTACT_POINT_M and ref < LIGHT_FORCE_N:
            # near the hub the impact's ring is large against a light setpoint, and the
            # less of the compliance the servo (and its damper) carries, the less damped
            # it is: a slower loop does not push the mean up into the ring's peaks
            w = gain / plant_gain_n_per_rad(x, s.flexural_rigidity_nm2, 0.0)
            alpha /= 1.0 + w * (LIGHT_FORCE_N / ref - 1.0)

        # the law tracks the shaped reference (the setpoint once the engagement's ramp is
        # over); the hold and fast bands above stay on the error to the setpoint itself
        r = self._ramp.reference_n(first, ref, y, x, self._object_compliance)
        step = -alpha * (r - y) / gain
        if damper is not None:  # the contact-mode damper's term, not integrated
            d = damper.step(force_n, sigma, x, gain)
            step += d - self._damping_rad
            self._damping_rad = d
        # soft landing: the command closes at most at the rate limit scaled by F / F_soft
        # (and never slower than the approach), F a lower bound of the force: the smaller
        # of F̂ and its low-pass F̄, less 2σ_F. Right after the impact, or when the beam
        # bounces off the object (F̂ drops, or jumps for a sample while F̄ has not risen),
        # it cannot rush in and hit it again at speed
        f_soft = (force_n if force_n < y else y) - SOFT_LANDING_SIGMAS * sigma
        close = m * f_soft / SOFT_LANDING_FORCE_N if f_soft < SOFT_LANDING_FORCE_N else m
        close = close if close > self._close_step else self._close_step
        self._close_allowed = close
        step = m if step > m else (-close if step < -close else step)
        new = cmd + step
        # guard: the force predicted at the new command stays under the grasp's bound
        guard = GUARD_FRACTION * self.force_bound_n()
        floor = theta_m_rad - (guard - force_n - 2.0 * sigma) / gain
        if new < floor:
            new = floor if floor < cmd + m else cmd + m  # back off, rate-limited
        return new

    def plant_gain(self, contact_point_m: float) -> float:
        """G [N/rad] at x_c: the beam, the servo and the object in series."""
        s = self.settings
        return series_gain_n_per_rad(
            contact_point_m,
            s.flexural_rigidity_nm2,
            s.compliance_rad_per_nm,
            self.object_compliance_m_per_n,
        )

    def step_pipeline(self, pipeline: Any, theta_m_rad: float) -> float:
        """:meth:`step` with the estimate read from a ``StreamingPipeline`` after its update."""
        return self.step(
            int(pipeline.phase),
            int(pipeline.reason),
            pipeline.force_n,
            pipeline.contact_point_m,
            pipeline.contact_point_std_m,
            pipeline.force_std_n,
            theta_m_rad,
        )


__all__ = [
    "APPROACH_FLOOR_COUNTS",
    "APPROACH_FORCE_RATE_N_PER_S",
    "APPROACH_RATE_PER_N",
    "CAP_FORCE_LIMIT",
    "CAP_FULL_SCALE",
    "CAP_MOTOR_TRAVEL",
    "CAP_REASONS",
    "CAP_VALIDITY",
    "DEFLECTION_SETPOINT_FRACTION",
    "ENGAGE_PERIODS",
    "MOMENT_RANGE_FRACTION",
    "MOTOR_RANGE_FRACTION",
    "SETPOINT_FRACTION",
    "ControlMode",
    "ControlSettings",
    "GraspController",
    "approach_rate_rad_s",
    "pipeline_config",
]
