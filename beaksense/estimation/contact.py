"""Contact point and force from the two gauge moments (paper IV-B, eqs. 9–12).

With Γ1, Γ2 the (filtered) moments at x1 = 0 and x2 and K = ρ g cos θu / EI:

    Γ_c,e = Γ1 + K EI L² / 2                                  (eq. 10)
    F_c,e = (Γ1 − Γ2 + K EI x2 (L − x2/2)) / x2                (eq. 11)
    x_c,e = Γ_c,e / F_c,e                                      (eq. 12)

K EI = ρ g cos θu, so only ρ g, L and x2 enter; EI only enters the deflection check. The
gravity-free baseline of the paper's Table I is the same with K = 0.

Each estimate carries a :class:`Reason`. The checks, in order: the sample's readings were
valid and the loads are finite; F_c,e > 0; x2 ≤ x_c,e ≤ L (the grasp zone, where eq. 8
holds at both gauges); the tip deflection for that force and point stays within 10 % of L
(paper hypothesis 1); and, in the pipeline, the filtered force is steady (it changed by at
most a set fraction since the previous sample), because eqs. 10–12 are steady-state ones.

:class:`ContactEstimator` holds the constants and runs the whole sequence:
:meth:`~ContactEstimator.evaluate` for one sample (plain floats) and
:meth:`~ContactEstimator.evaluate_arrays`, its array twin, side by side.

Limitation: a contact *before* the second gauge (x_c < x2) leaves Γ2 with gravity only,
so eqs. 10–12 return x_c,e = x2 exactly (F_c,e = F_c x_c / x2). Such contacts cannot be
told from a contact at x2; the grasp zone starts at x2 for that reason (paper IV-B).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.config import SensorConfig
from beaksense.estimation.linear_deflection import DEFLECTION_LIMIT_FRACTION


class Reason(IntEnum):
    """Why a sample carries (``VALID``) or does not carry a valid estimate."""

    VALID = 0
    NOT_ESTIMATING = 1
    NON_FINITE_INPUT = 2
    FORCE_NOT_POSITIVE = 3
    OUTSIDE_GRASP_ZONE = 4
    DEFLECTION_OVER_LIMIT = 5
    NOT_STEADY = 6
    AT_OR_BEFORE_X2 = 7
    UNCERTAIN = 8
    AMBIGUOUS = 9

    @property
    def label(self) -> str:
        """The name used in JSON and tables: ``"ok"`` for ``VALID``, else the lower-case name."""
        return "ok" if self is Reason.VALID else self.name.lower()


#: Labels indexed by reason code (``REASONS[Reason.NOT_STEADY] == "not_steady"``).
REASONS: tuple[str, ...] = tuple(r.label for r in Reason)
# Module-level names of the members for the per-sample path (a class lookup costs ~0.2 µs).
(
    _VALID,
    _NOT_ESTIMATING,
    _NON_FINITE,
    _NOT_POSITIVE,
    _OUTSIDE,
    _DEFLECTION,
    _NOT_STEADY,
    _AT_X2,
    _UNCERTAIN,
    _AMBIGUOUS,
) = Reason
ZONE_TOLERANCE = 1e-9


def point_and_force(
    m1_nm: ArrayLike, m2_nm: ArrayLike, x2_m: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(x_c [m], F [N]) of one point load from the moments of the contact loads alone
    (gravity-free) at the two gauges, element-wise: F = (M1 − M2)/x2 (eq. 11) and
    x_c = M1/F = x2 M1/(M1 − M2) (eq. 12).

    The one implementation of eqs. 11–12 on gravity-free moments (the design screen, the
    large-deflection table's build); :class:`ContactEstimator` applies the same equations
    to the gauge readings with the weight's terms folded in (eqs. 10–11). Where M1 = M2
    the quotient is IEEE's (±inf or NaN), without a warning.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        force = np.divide(np.subtract(m1_nm, m2_nm, dtype=float), x2_m)
        point = np.divide(m1_nm, force)
    return point, force


@dataclass(frozen=True)
class ContactEstimator:
    """Constants of eqs. 10–12 and of the checks for one sensor (plain floats).

    Parameters
    ----------
    length_m, x2_m : float
        L and the second gauge position [m].
    gravity_per_length_n_m : float
        ρ g [N/m] (0 for the K = 0 baseline).
    flexural_rigidity_nm2 : float
        EI [N·m²], for the deflection check.
    zone_tolerance_m : float
        Allowance [m] on both ends of the grasp zone for measurement and model error
        (``[estimator] grasp_zone_tolerance_m``).
    steady_fraction : float
        Largest relative change of the force from one sample to the next for a steady
        estimate (``steady_rate_per_s`` · T); used when a previous force is given.
    """

    length_m: float
    x2_m: float
    gravity_per_length_n_m: float
    flexural_rigidity_nm2: float
    zone_tolerance_m: float = 0.0
    steady_fraction: float = math.inf
    # derived constants, set per instance by __post_init__ (ClassVar: not dataclass fields)
    _half_l2: ClassVar[float]
    _x2_arm: ClassVar[float]
    _tip_gravity: ClassVar[float]
    _tip_force: ClassVar[float]
    _deflection_limit_m: ClassVar[float]
    _zone: ClassVar[tuple[float, float]]

    def __post_init__(self) -> None:
        L, x2, ei = self.length_m, self.x2_m, self.flexural_rigidity_nm2
        constants = {
            "_half_l2": 0.5 * L * L,  # K EI L²/2 = ρ g cos θu · L²/2          (eq. 10)
            "_x2_arm": x2 * (L - 0.5 * x2),  # K EI x2 (L − x2/2)               (eq. 11)
            "_tip_gravity": L**4 / (8.0 * ei),  # tip deflection per unit K EI
            "_tip_force": 1.0 / (6.0 * ei),
            "_deflection_limit_m": DEFLECTION_LIMIT_FRACTION * L,
            "_zone": (self.zone_low_m, self.zone_high_m),
        }
        for name, value in constants.items():
            object.__setattr__(self, name, value)

    @property
    def zone_low_m(self) -> float:
        """Lower grasp-zone limit x2, less the tolerance and a rounding allowance of 1e-9 L."""
        return self.x2_m - self.zone_tolerance_m - ZONE_TOLERANCE * self.length_m

    @property
    def zone_high_m(self) -> float:
        """Upper grasp-zone limit L, plus the tolerance and a rounding allowance of 1e-9 L."""
        return self.length_m * (1.0 + ZONE_TOLERANCE) + self.zone_tolerance_m

    @classmethod
    def from_config(cls, cfg: SensorConfig, gravity_compensation: bool = True) -> ContactEstimator:
        """The paper's estimator, or the K = 0 baseline with ``gravity_compensation=False``."""
        rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
        est = cfg.estimator
        return cls(
            length_m=cfg.length_m,
            x2_m=cfg.gauges.x2_m,
            gravity_per_length_n_m=rho_g if gravity_compensation else 0.0,
            flexural_rigidity_nm2=cfg.flexural_rigidity_nm2,
            zone_tolerance_m=est.grasp_zone_tolerance_m,
            steady_fraction=est.steady_rate_per_s * est.sample_period_s,
        )

    def loads_arrays(
        self, gamma1_nm: ArrayLike, gamma2_nm: ArrayLike, theta_u_rad: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(Γ_c,e [N·m], F_c,e [N], K·EI [N/m]) element-wise: the array twin of
        :meth:`loads` (eqs. 10 and 11), the first half of :meth:`evaluate_arrays` (the
        second is :meth:`check_arrays`)."""
        kei = np.cos(np.asarray(theta_u_rad, dtype=float))
        kei *= self.gravity_per_length_n_m  # K·EI = ρ g cos θu
        torque = kei * self._half_l2
        torque += gamma1_nm  # (eq. 10)
        force = np.subtract(gamma1_nm, gamma2_nm, dtype=float)
        force += kei * self._x2_arm
        force /= self.x2_m  # (eq. 11)
        return torque, force, kei

    def check_arrays(
        self,
        torque_nm: NDArray[np.float64],
        force_n: NDArray[np.float64],
        gravity_moment_n: NDArray[np.float64],
        previous_force_n: ArrayLike | None = None,
        input_ok: ArrayLike | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8]]:
        """(x_c,e, F_c,e, reason) from the loads of :meth:`loads_arrays`: eq. 12 and the
        checks of :meth:`evaluate`, in its order (the first failing check wins)."""
        torque, force, kei = torque_nm, np.array(force_n, dtype=float), gravity_moment_n
        with np.errstate(divide="ignore", invalid="ignore"):
            point = torque / force  # (eq. 12)
            zero = force == 0.0
            if zero.any():
                point[zero] = np.nan
            tip = force * point
            tip *= point
            tip *= 3.0 * self.length_m - point
            tip *= self._tip_force
            tip -= kei * self._tip_gravity
            # the checks in reverse order, so that the first failing one wins
            reason = np.zeros(force.shape, dtype=np.int8)
            if previous_force_n is not None:
                change = np.subtract(force, previous_force_n)
                np.abs(change, out=change)
                np.putmask(reason, ~(change <= self.steady_fraction * force), _NOT_STEADY)
            np.abs(tip, out=tip)
            np.putmask(reason, tip > self._deflection_limit_m, _DEFLECTION)
            low, high = self._zone
            np.putmask(reason, ~((point >= low) & (point <= high)), _OUTSIDE)
            np.putmask(reason, force <= 0.0, _NOT_POSITIVE)
        if input_ok is not None:
            np.putmask(reason, ~np.asarray(input_ok, dtype=bool), _NON_FINITE)
        finite = np.isfinite(torque) & np.isfinite(force)
        if not finite.all():
            reason[~finite] = _NON_FINITE
            point[~finite] = np.nan
            force[~finite] = np.nan
        return point, force, reason

    def contact_moments(
        self, gamma1_nm: float, gamma2_nm: float, theta_u_rad: float
    ) -> tuple[float, float]:
        """(M1, M2) [N·m]: the moments of the contact loads alone at the two gauges, Γ_c,e
        of eq. 10 and Γ_c,e − x2 F_c,e (eq. 11), F (x_c, x_c − x2) for one load F at x_c
        (the gauges' readings less the beam's weight; plain floats)."""
        torque, force, _ = self.loads(gamma1_nm, gamma2_nm, theta_u_rad)
        return torque, torque - self.x2_m * force

    def loads(
        self, gamma1_nm: float, gamma2_nm: float, theta_u_rad: float
    ) -> tuple[float, float, float]:
        """(Γ_c,e [N·m], F_c,e [N], K·EI [N/m]) for one sample: eqs. 10 and 11, the one
        scalar implementation (:meth:`evaluate`, :meth:`contact_moments`);
        :meth:`loads_arrays` is its array twin."""
        kei = self.gravity_per_length_n_m * math.cos(theta_u_rad)  # K·EI = ρ g cos θu
        torque = gamma1_nm + kei * self._half_l2  # (eq. 10)
        force = (gamma1_nm - gamma2_nm + kei * self._x2_arm) / self.x2_m  # (eq. 11)
        return torque, force, kei

    def evaluate(
        self,
        gamma1_nm: float,
        gamma2_nm: float,
        theta_u_rad: float,
        previous_force_n: float | None = None,
        input_ok: bool = True,
    ) -> tuple[float, float, Reason]:
        """(x_c,e [m], F_c,e [N], reason) for one sample; plain floats.

        Parameters
        ----------
        gamma1_nm, gamma2_nm : float
            Γ1 and Γ2 [N·m] (filtered, in the pipeline).
        theta_u_rad : float
            θu [rad], for gravity.
        previous_force_n : float, optional
            F_c,e of the previous sample; with it, an estimate is valid only if the force
            changed by at most ``steady_fraction`` of itself.
        input_ok : bool
            False when the sample's readings were invalid (held): the reason is then
            ``NON_FINITE_INPUT`` whatever the values.
        """
        torque, force, kei = self.loads(gamma1_nm, gamma2_nm, theta_u_rad)  # (eqs. 10, 11)
        if not (torque - torque == 0.0 and force - force == 0.0):  # not finite
            return math.nan, math.nan, _NON_FINITE
        point = torque / force if force != 0.0 else math.nan  # (eq. 12)
        if not input_ok:
            return point, force, _NON_FINITE
        if force <= 0.0:
            return point, force, _NOT_POSITIVE
        low, high = self._zone
        if not (low <= point <= high):
            return point, force, _OUTSIDE
        # tip deflection for this force and point, with gravity (eqs. 5, 7)
        tip = force * point * point * (3.0 * self.length_m - point) * self._tip_force
        tip -= kei * self._tip_gravity
        if tip > self._deflection_limit_m or tip < -self._deflection_limit_m:
            return point, force, _DEFLECTION
        if previous_force_n is not None:
            limit = self.steady_fraction * force
            if not (-limit <= force - previous_force_n <= limit):
                return point, force, _NOT_STEADY
        return point, force, _VALID

    def evaluate_arrays(
        self,
        gamma1_nm: ArrayLike,
        gamma2_nm: ArrayLike,
        theta_u_rad: ArrayLike,
        previous_force_n: ArrayLike | None = None,
        input_ok: ArrayLike | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8]]:
        """Array twin of :meth:`evaluate`: same values and reason codes, element-wise."""
        torque, force, kei = self.loads_arrays(gamma1_nm, gamma2_nm, theta_u_rad)
        return self.check_arrays(torque, force, kei, previous_force_n, input_ok)
