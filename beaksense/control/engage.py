"""The engagement ramp: the reference the grasp's force law tracks when it takes over
from the approach (:class:`EngagementRamp`).

At the first usable estimate of a contact the reference starts at the force then and
ramps linearly to the setpoint over :data:`ENGAGE_PERIODS` periods of the first contact
mode at x̂_c; a step of the loop's force rate would ring that lightly damped mode. With a
compliant object that mode is the one with the object's spring, slower than the pinned
one (:func:`beaksense.control.damping.series_frequency_rad_s`), and the loop's speed steps
up when the object's compliance estimate arrives (the plant gain it divides by drops,
9× for 20 N/m at 110 mm with a rigid servo): the controller then restarts the ramp from
the force at that sample, over periods of that mode.
:class:`beaksense.control.grasp.GraspController` asks it at every regulated sample.
Plain Python floats, O(1) state.
"""

from __future__ import annotations

import math

from beaksense.control.damping import interp_clamped, series_frequency_rad_s
from beaksense.control.settings import ControlSettings

#: At the engagement the loop's reference ramps from the force then to the setpoint over
#: this many periods of the first contact mode at x̂_c (:meth:`EngagementRamp.
#: reference_n`; 0: a step).
ENGAGE_PERIODS = 1.0


class EngagementRamp:
    """The shaped reference of one contact's engagement (see the module docstring).

    Parameters
    ----------
    settings : ControlSettings
        Its contact modes (``mode_points_m``, ``mode_frequencies_rad_s``) and sample
        period.

    Attributes
    ----------
    shaped_n : float
        The ramp's reference at the last sample [N]; nan when no ramp is under way.
    ramp_n_per_sample : float
        The ramp's step per sample [N].
    """

    def __init__(self, settings: ControlSettings) -> None:
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        """No ramp under way."""
        self.shaped_n = math.nan
        self.ramp_n_per_sample = 0.0

    def reference_n(
        self,
        first: bool,
        ref: float,
        level: float,
        x: float,
        object_compliance_m_per_n: float = 0.0,
    ) -> float:
        """The reference the force law tracks [N]: at the first usable estimate of a contact
        (``first``; or at a restart) it starts at the force ``level`` then and ramps
        linearly to ``ref`` over one period 2π/ω1 of the first contact mode at ``x``
        (:data:`ENGAGE_PERIODS` of them; ω1 of the beam clamped at the hub and pinned at
        x, or with an object of ``object_compliance_m_per_n`` [m/N] in series), then is
        ``ref``.

        A linear ramp of exactly one period has no component at ω1, so the loop's start
        does not ring that lightly damped mode: a step of the force rate Δr would leave a
        ring of Δr/ω1 (the loop's initial rate ΔF/τ at 100 mm with a rigid servo: ±34 mN on
        a 0.3 N setpoint).
        """
        s = self.settings
        if first:
            ws = s.mode_frequencies_rad_s
            if ws and ENGAGE_PERIODS > 0.0:
                w = interp_clamped(s.mode_points_m, ws, x)
                if object_compliance_m_per_n > 0.0 and s.mode_masses_kg:
                    m = interp_clamped(s.mode_points_m, s.mode_masses_kg, x)
                    w = series_frequency_rad_s(
                        w, s.free_frequency_rad_s, m, object_compliance_m_per_n
                    )
                duration = ENGAGE_PERIODS * 2.0 * math.pi / w
                self.ramp_n_per_sample = (ref - level) * s.sample_period_s / duration
                self.shaped_n = level
            else:
                self.shaped_n = math.nan
        r = self.shaped_n
        if r != r:
            return ref
        r += self.ramp_n_per_sample
        if (self.ramp_n_per_sample >= 0.0 and r >= ref) or (
            self.ramp_n_per_sample < 0.0 and r <= ref
        ):
            self.shaped_n = math.nan  # the ramp is over: the setpoint itself from now on
            return ref
        self.shaped_n = r
        return r
