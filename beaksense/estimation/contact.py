"""Contact point and force from the two gauge moments (paper IV-B, eqs. 9–12).

With Γ1, Γ2 the (filtered) moments at x1 = 0 and x2 and K = ρ g cos θu / EI:

    Γ_c,e = Γ1 + K EI L² / 2                                  (eq. 10)
    F_c,e = (Γ1 − Γ2 + K EI x2 (L − x2/2)) / x2                (eq. 11)
    x_c,e = Γ_c,e / F_c,e                                      (eq. 12)

K EI = ρ g cos θu, so only ρ g, L and x2 enter; EI only enters the deflection check. The
gravity-free baseline of the paper's Table I is the same with K = 0.

Each estimate carries a reason code; 0 means valid. The checks, in order: the inputs are
finite; F_c,e > 0; x2 ≤ x_c,e ≤ L (the grasp zone, where eq. 8 holds at both gauges);
the tip deflection for that force and point stays within 10 % of L (paper hypothesis 1).

Limitation: a contact *before* the second gauge (x_c < x2) leaves Γ2 with gravity only,
so eqs. 10–12 return x_c,e = x2 exactly (F_c,e = F_c x_c / x2). Such contacts cannot be
told from a contact at x2; the grasp zone starts at x2 for that reason (paper IV-B).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.config import SensorConfig


class Reason(IntEnum):
    """Why a sample carries (``VALID``) or does not carry a valid estimate."""

    VALID = 0
    NOT_ESTIMATING = 1
    NON_FINITE_INPUT = 2
    FORCE_NOT_POSITIVE = 3
    OUTSIDE_GRASP_ZONE = 4
    DEFLECTION_OVER_LIMIT = 5
    NOT_STEADY = 6

    @property
    def label(self) -> str:
        """The name used in JSON and tables: ``"ok"`` for ``VALID``, else the lower-case name."""
        return "ok" if self is Reason.VALID else self.name.lower()


#: Labels indexed by reason code (``REASONS[Reason.NOT_STEADY] == "not_steady"``).
REASONS: tuple[str, ...] = tuple(r.label for r in Reason)
VALID = Reason.VALID
NOT_ESTIMATING = Reason.NOT_ESTIMATING
NON_FINITE_INPUT = Reason.NON_FINITE_INPUT
FORCE_NOT_POSITIVE = Reason.FORCE_NOT_POSITIVE
OUTSIDE_GRASP_ZONE = Reason.OUTSIDE_GRASP_ZONE
DEFLECTION_OVER_LIMIT = Reason.DEFLECTION_OVER_LIMIT
NOT_STEADY = Reason.NOT_STEADY
DEFLECTION_LIMIT_FRACTION = 0.10
ZONE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class ContactEstimator:
    """Precomputed constants of eqs. 10–12 for one sensor (plain floats).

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
    """

    length_m: float
    x2_m: float
    gravity_per_length_n_m: float
    flexural_rigidity_nm2: float
    zone_tolerance_m: float = 0.0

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
        return cls(
            length_m=cfg.length_m,
            x2_m=cfg.gauges.x2_m,
            gravity_per_length_n_m=rho_g if gravity_compensation else 0.0,
            flexural_rigidity_nm2=cfg.flexural_rigidity_nm2,
            zone_tolerance_m=cfg.estimator.grasp_zone_tolerance_m,
        )

    def estimate(
        self, gamma1_nm: float, gamma2_nm: float, theta_u_rad: float
    ) -> tuple[float, float, int]:
        """(x_c,e [m], F_c,e [N], reason) for one sample; plain floats."""
        L, x2 = self.length_m, self.x2_m
        kei = self.gravity_per_length_n_m * math.cos(theta_u_rad)  # K·EI = ρ g cos θu
        torque = gamma1_nm + 0.5 * kei * L * L  # (eq. 10)
        force = (gamma1_nm - gamma2_nm + kei * x2 * (L - 0.5 * x2)) / x2  # (eq. 11)
        if not (math.isfinite(torque) and math.isfinite(force)):
            return math.nan, math.nan, NON_FINITE_INPUT
        if force <= 0.0:
            return (torque / force if force else math.nan), force, FORCE_NOT_POSITIVE
        point = torque / force  # (eq. 12)
        if not (self.zone_low_m <= point <= self.zone_high_m):
            return point, force, OUTSIDE_GRASP_ZONE
        tip = force * point * point * (3.0 * L - point) / (6.0 * self.flexural_rigidity_nm2)
        tip -= kei / self.flexural_rigidity_nm2 * L**4 / 8.0
        if abs(tip) > DEFLECTION_LIMIT_FRACTION * L:
            return point, force, DEFLECTION_OVER_LIMIT
        return point, force, VALID

    def estimate_arrays(
        self, gamma1_nm: ArrayLike, gamma2_nm: ArrayLike, theta_u_rad: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8]]:
        """Vectorised :meth:`estimate` over arrays; same values and reason codes."""
        g1 = np.asarray(gamma1_nm, dtype=float)
        g2 = np.asarray(gamma2_nm, dtype=float)
        th = np.asarray(theta_u_rad, dtype=float)
        L, x2 = self.length_m, self.x2_m
        kei = self.gravity_per_length_n_m * np.cos(th)
        torque = g1 + 0.5 * kei * L * L  # (eq. 10)
        force = (g1 - g2 + kei * x2 * (L - 0.5 * x2)) / x2  # (eq. 11)
        with np.errstate(divide="ignore", invalid="ignore"):
            point = np.where(force != 0.0, torque / np.where(force != 0, force, 1.0), np.nan)
        tip = force * point * point * (3.0 * L - point) / (6.0 * self.flexural_rigidity_nm2)
        tip = tip - kei / self.flexural_rigidity_nm2 * L**4 / 8.0
        reason = np.full(g1.shape, VALID, dtype=np.int8)
        finite = np.isfinite(torque) & np.isfinite(force)
        with np.errstate(invalid="ignore"):
            reason[np.abs(tip) > DEFLECTION_LIMIT_FRACTION * L] = DEFLECTION_OVER_LIMIT
            reason[~((point >= self.zone_low_m) & (point <= self.zone_high_m))] = OUTSIDE_GRASP_ZONE
            reason[force <= 0.0] = FORCE_NOT_POSITIVE
        reason[~finite] = NON_FINITE_INPUT
        point = np.where(finite, point, np.nan)
        force = np.where(finite, force, np.nan)
        return point, force, reason


def estimate_contact(
    cfg: SensorConfig,
    gamma1_nm: float,
    gamma2_nm: float,
    theta_u_rad: float,
    gravity_compensation: bool = True,
) -> tuple[float, float, str]:
    """One-shot eqs. 10–12: (x_c,e [m], F_c,e [N], reason name)."""
    est = ContactEstimator.from_config(cfg, gravity_compensation)
    point, force, code = est.estimate(gamma1_nm, gamma2_nm, theta_u_rad)
    return point, force, REASONS[code]
