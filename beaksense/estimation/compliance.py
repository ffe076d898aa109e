"""The object's compliance from the motor's travel against the contact force.

With the object held at x_c, a motor angle θm (the encoder's) past the angle θ₀ of first
touch moves the unloaded beam by x_c (θ₀ − θm) at x_c; the beam, the servo and the object
share that push (:func:`beaksense.control.schedule.series_gain_n_per_rad`):

    x_c (θ₀ − θm) = F (x_c³/(3EI) + c x_c² + C_o),

c the servo's compliance (``[estimator] servo_compliance_rad_per_nm``), C_o the object's.
The *indentation* — the motor's travel past contact less the beam's and the servo's own
deflection at x_c — is C_o F. So θm = θ₀ − β F with β = x_c²/(3EI) + c x_c + C_o/x_c:
:class:`ComplianceEstimator` fits that line by least squares over the contact's
quasi-static samples (running sums: O(1) state, plain floats, never raises), and at the
end of the contact turns its slope into C_o = x_c (β − x_c²/(3EI) − c x_c) with the
contact's settled x̂_c. The 1σ combines the slope's (from the fit's residuals) and x̂_c's.

The line is fitted as F̂ against θm, not θm against F̂: the force estimate carries the
noise (σ_F ≈ 4–5 mN a sample at the light end), θm only the encoder's counts. Taken as
the regressor, F̂'s noise flattens the slope by σ_F² / var(F̂) (errors in variables) —
a few % of β, which the subtraction of the servo's c x_c (over half of β near the tip with
the prototype's compliant servo) turned into −2 to −10 mm/N of C_o; fitted against θm it
only scatters the force about the line.

Only quasi-static samples enter: the motor (nearly) still over the last few samples — the
slow approach that goes on after the impact, at a light force, and the hold at the
setpoint, the two ends of the line. While the motor moves fast the beam's inertia loads
the contact on top of the statics (+50 % of the static force in the first samples of the
loop's ramp at 190 mm), which would read as indentation. Estimates of the force with the
point still uncertain count (the fit needs F̂ only; x̂_c comes at the end). The beam's own
deflection is the linear one: samples whose linear tip deflection passes 10 % of L (where
the estimator's exact statics take over) are left out.
"""

from __future__ import annotations

import math

from beaksense.estimation.linear_deflection import (
    DEFLECTION_LIMIT_FRACTION,
    tip_deflection_fraction,
)

#: Fewest samples in the fit.
MIN_SAMPLES = 10
#: Least standard deviation of the force over them [N].
MIN_SPREAD_N = 0.01
#: Least standard deviation of the motor angle over them [rad] (half an encoder count of
#: the prototype, 2.1 mrad): over less the line's slope is set by the encoder's rounding and
#: by a few samples, and one sample more or less decides whether there is a fit at all.
MIN_SPREAD_RAD = 1.0e-3
#: Quasi-static: the motor moved at most this fast over the last QUASI_STATIC_SAMPLES
#: samples [rad/s] (the approach closes at 0.1 rad/s at most).
QUASI_STATIC_RATE_RAD_S = 0.15
QUASI_STATIC_SAMPLES = 4


class ComplianceEstimator:
    """Least-squares object compliance over one contact (module docstring).

    Parameters
    ----------
    flexural_rigidity_nm2 : float
        EI [N·m²].
    servo_compliance_rad_per_nm : float
        c [rad/(N·m)].
    length_m : float
        L [m] (for the linear-validity check).
    sample_period_s : float
        T [s] (for the quasi-static check).
    """

    __slots__ = (
        "_history",
        "_max_step",
        "_n",
        "_sf",
        "_sff",
        "_sft",
        "_st",
        "_stt",
        "_t0",
        "c",
        "ei",
        "length_m",
    )

    def __init__(
        self,
        flexural_rigidity_nm2: float,
        servo_compliance_rad_per_nm: float,
        length_m: float,
        sample_period_s: float,
    ) -> None:
        self.ei = float(flexural_rigidity_nm2)
        self.c = float(servo_compliance_rad_per_nm)
        self.length_m = float(length_m)
        self._max_step = QUASI_STATIC_RATE_RAD_S * QUASI_STATIC_SAMPLES * sample_period_s
        self.reset()

    def reset(self) -> None:
        """Forget the contact (at a new one; the motor's recent motion is kept)."""
        self._n = 0
        if not hasattr(self, "_history"):
            self._history: list[float] = []
        self._t0 = 0.0  # θm of the first sample: the sums are of θm − θ0 (no cancellation)
        self._sf = self._sff = self._st = self._stt = self._sft = 0.0

    @property
    def samples(self) -> int:
        """Samples in the fit."""
        return self._n

    def add(
        self, theta_m_rad: float, force_n: float, contact_point_m: float, usable: bool = True
    ) -> None:
        """One sample of the contact: the encoder's θm [rad], F̂ [N], x̂_c [m] (for the
        linear-validity check; nan: not checked). It enters the fit if ``usable`` (a force
        estimate to trust), quasi-static (θm's motion over the last samples) and within the
        linear statics; a non-finite θm or F̂ is skipped."""
        if theta_m_rad - theta_m_rad != 0.0:
            return
        h = self._history
        h.append(theta_m_rad)
        if len(h) <= QUASI_STATIC_SAMPLES:
            return
        moved = theta_m_rad - h.pop(0)
        f = force_n
        if not (usable and f - f == 0.0) or moved > self._max_step or -moved > self._max_step:
            return
        x = contact_point_m
        if x == x and tip_deflection_fraction(f, x, self.length_m, self.ei) > (
            DEFLECTION_LIMIT_FRACTION
        ):
            return
        if self._n == 0:
            self._t0 = theta_m_rad
        t = theta_m_rad - self._t0
        self._n += 1
        self._sf += f
        self._sff += f * f
        self._st += t
        self._stt += t * t
        self._sft += f * t

    def slope(self) -> tuple[float, float]:
        """(β = −dθm/dF [rad/N], its 1σ), nan while the fit is not determined (under
        :data:`MIN_SAMPLES`, the force's standard deviation under :data:`MIN_SPREAD_N` or the
        motor angle's under :data:`MIN_SPREAD_RAD`).

        The line is fitted as F̂ against θm (module docstring): the motor's angle is the
        variable the loop sets and the encoder reads to its count, the force estimate the
        one with the noise; θm fitted against F̂ would take that noise as spread of the
        regressor and flatten the slope by the ratio σ_F² / var(F)."""
        n = self._n
        if n < MIN_SAMPLES:
            return math.nan, math.nan
        mf, mt = self._sf / n, self._st / n
        vff = self._sff / n - mf * mf
        if not vff >= MIN_SPREAD_N * MIN_SPREAD_N:
            return math.nan, math.nan
        vft = self._sft / n - mf * mt
        vtt = self._stt / n - mt * mt
        if not (vtt >= MIN_SPREAD_RAD * MIN_SPREAD_RAD and vft < 0.0):
            return math.nan, math.nan
        s = vft / vtt  # dF/dθm [N/rad]
        resid = vff - s * vft  # mean squared force residual about the line
        resid = resid if resid > 0.0 else 0.0
        s_std = math.sqrt(resid / ((n - 2) * vtt))
        return -1.0 / s, s_std / (s * s)

    def result(
        self, contact_point_m: float, contact_point_std_m: float = 0.0
    ) -> tuple[float, float]:
        """(C_o [m/N], its 1σ [m/N]) at the contact's settled x̂_c (and its 1σ); nan while
        the fit is not determined or without a contact point."""
        beta, s_beta = self.slope()
        x = contact_point_m
        if beta != beta or not (x == x and x > 0.0):
            return math.nan, math.nan
        c, ei = self.c, self.ei
        compliance = x * (beta - x * x / (3.0 * ei) - c * x)
        d_dx = beta - x * x / ei - 2.0 * c * x  # ∂C_o/∂x_c at fixed β
        sx = contact_point_std_m if contact_point_std_m == contact_point_std_m else 0.0
        return compliance, math.sqrt((x * s_beta) ** 2 + (d_dx * sx) ** 2)


def compliance_from_config(cfg: object) -> ComplianceEstimator:
    """A :class:`ComplianceEstimator` for ``cfg``'s beam, servo and sample period."""
    return ComplianceEstimator(
        cfg.flexural_rigidity_nm2,  # type: ignore[attr-defined]
        cfg.estimator.servo_compliance_rad_per_nm,  # type: ignore[attr-defined]
        cfg.length_m,  # type: ignore[attr-defined]
        cfg.estimator.sample_period_s,  # type: ignore[attr-defined]
    )


__all__ = [
    "MIN_SAMPLES",
    "MIN_SPREAD_N",
    "MIN_SPREAD_RAD",
    "QUASI_STATIC_RATE_RAD_S",
    "QUASI_STATIC_SAMPLES",
    "ComplianceEstimator",
    "compliance_from_config",
]
