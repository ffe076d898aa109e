"""The engagement ramp: the reference the grasp's force law tracks when it takes over
from the approach (:class:`EngagementRamp`).

At the first usable estimate of a contact the reference starts at the force then and
ramps linearly to the setpoint over :data:`ENGAGE_PERIODS` periods of the first contact
mode at x̂_c; a step of the loop's force rate would ring that lightly damped mode.
:class:`beaksense.control.grasp.GraspController` asks it at every regulated sample.
Plain Python floats, O(1) state.
"""

from __future__ import annotations

import math

from beaksense.control.damping import interp_clamped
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

    def reference_n(self, first: bool, ref: float, level: float, x: float) -> float:
        """The reference the force law tracks [N]: at the first usable estimate of a contact
        it starts at the force ``level`` then and ramps linearly to ``ref`` over one period
        2π/ω1 of the first contact mode at ``x`` (:data:`ENGAGE_PERIODS` of them; ω1 of
        the beam clamped at the hub and pinned at x), then is ``ref``.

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
