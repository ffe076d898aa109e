"""Steady state of the beam in contact under gravity (paper III-C, III-D, eqs. 4–9).

Frame and signs (docs/theory.md §1): x runs from the clamp (x = 0) to the free end
(x = L) along the undeflected beam; y is the deflection, positive upward (the object
pushes the beam up); the bending moment is Γ = EI y''. Gravity loads the beam with
−ρ g cos θu per unit length, so K = ρ g cos θu / EI (eq. 4). The object reacts with
F_c > 0 (upward) at x_c.

The steady deflection is a quartic on each side of the contact (eq. 5)::

    y_i(x) = −K x⁴/24 + a_i x³/6 + b_i x²/2 + c_i x + d_i,   i = 1 on [0, x_c], 2 on [x_c, L]

with the clamp (y = y' = 0 at 0), the free end (y'' = y''' = 0 at L), continuity of
y, y', y'' at x_c and the shear jump F_c at x_c.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.config import SensorConfig
from beaksense.errors import ModelError


@dataclass(frozen=True)
class StaticContact:
    """Closed-form steady state of the beam with a point contact (eqs. 5–8).

    Attributes
    ----------
    length_m, flexural_rigidity_nm2 : float
        L [m] and EI [N·m²].
    gravity_stiffness_m3 : float
        K = ρ g cos θu / EI [1/m³].
    contact_point_m, force_n : float
        x_c [m] and the reaction F_c [N] of the object on the beam (positive upward).
    a1, b1, c1, d1, a2, b2, c2, d2 : float
        Polynomial coefficients of eq. 5 (SI: a [1/m²], b [1/m], c [1], d [m]).
    """

    length_m: float
    flexural_rigidity_nm2: float
    gravity_stiffness_m3: float
    contact_point_m: float
    force_n: float
    a1: float
    b1: float
    c1: float
    d1: float
    a2: float
    b2: float
    c2: float
    d2: float

    # --- fields along the beam (vectorised) -------------------------------------------
    def _pick(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        first = x <= self.contact_point_m
        a = np.where(first, self.a1, self.a2)
        b = np.where(first, self.b1, self.b2)
        c = np.where(first, self.c1, self.c2)
        d = np.where(first, self.d1, self.d2)
        return a, b, c, d

    def deflection(self, x_m: ArrayLike) -> NDArray[np.float64]:
        """y(x) [m], eq. 5."""
        x = np.asarray(x_m, dtype=float)
        a, b, c, d = self._pick(x)
        K = self.gravity_stiffness_m3
        return -K * x**4 / 24 + a * x**3 / 6 + b * x**2 / 2 + c * x + d

    def slope(self, x_m: ArrayLike) -> NDArray[np.float64]:
        """y'(x) [rad]."""
        x = np.asarray(x_m, dtype=float)
        a, b, c, _ = self._pick(x)
        K = self.gravity_stiffness_m3
        return -K * x**3 / 6 + a * x**2 / 2 + b * x + c

    def moment(self, x_m: ArrayLike) -> NDArray[np.float64]:
        """Bending moment Γ_s(x) = EI y''(x) [N·m], eq. 6."""
        x = np.asarray(x_m, dtype=float)
        a, b, _, _ = self._pick(x)
        K = self.gravity_stiffness_m3
        return self.flexural_rigidity_nm2 * (-K * x**2 / 2 + a * x + b)

    def shear(self, x_m: ArrayLike) -> NDArray[np.float64]:
        """Shear force F_s(x) = −EI y'''(x) [N], eq. 6."""
        x = np.asarray(x_m, dtype=float)
        a, _, _, _ = self._pick(x)
        K = self.gravity_stiffness_m3
        return -self.flexural_rigidity_nm2 * (-K * x + a)

    @property
    def contact_deflection_m(self) -> float:
        """y_c = y(x_c) [m]: how far the contact point sits above the rigid-beam line."""
        return float(self.deflection(self.contact_point_m))

    @property
    def tip_deflection_m(self) -> float:
        """y(L) [m]."""
        return float(self.deflection(self.length_m))

    @property
    def reaction_n(self) -> float:
        """F_c = EI (a2 − a1) [N], eq. 7 (equals ``force_n``)."""
        return self.flexural_rigidity_nm2 * (self.a2 - self.a1)


def _validate_contact(cfg: SensorConfig, contact_point_m: float) -> None:
    L = cfg.length_m
    if not (0.0 < contact_point_m <= L):
        raise ModelError(f"contact point x_c = {contact_point_m} m must lie in (0, L = {L}] m")


def static_contact(
    cfg: SensorConfig, contact_point_m: float, force_n: float, theta_u_rad: float = 0.0
) -> StaticContact:
    """Steady state for a given contact point and force (eqs. 5–8).

    Coefficients follow from the shear and moment of the free part of the beam,
    a1 = K L − F_c/EI, b1 = F_c x_c/EI − K L²/2 (paper, before eq. 8), a2 = K L,
    b2 = −K L²/2 (eq. 5), c1 = d1 = 0 (clamp) and c2, d2 from continuity of y and y'
    at x_c.

    Parameters
    ----------
    cfg : SensorConfig
    contact_point_m : float
        x_c in (0, L] [m].
    force_n : float
        Reaction F_c of the object on the beam [N], positive upward.
    theta_u_rad : float
        Attitude θu of the upper mandible w.r.t. horizontal [rad].
    """
    _validate_contact(cfg, contact_point_m)
    EI = cfg.flexural_rigidity_nm2
    L = cfg.length_m
    K = cfg.gravity_stiffness(theta_u_rad)
    xc = contact_point_m
    a1 = K * L - force_n / EI
    b1 = force_n * xc / EI - K * L**2 / 2
    a2 = K * L
    b2 = -K * L**2 / 2
    # continuity of y' and y at x_c: the jump in the cubic/quadratic terms is absorbed
    # by c2 and d2.
    da, db = a1 - a2, b1 - b2
    c2 = da * xc**2 / 2 + db * xc
    d2 = da * xc**3 / 6 + db * xc**2 / 2 - c2 * xc
    return StaticContact(L, EI, K, xc, force_n, a1, b1, 0.0, 0.0, a2, b2, c2, d2)


def static_contact_from_deflection(
    cfg: SensorConfig, contact_point_m: float, contact_deflection_m: float, theta_u_rad: float = 0.0
) -> StaticContact:
    """Steady state for a prescribed contact deflection y_c, with eq. 5 as printed.

    a1 = 3/2 (K L/x_c)(x_c − L/2) − 3 y_c/x_c³ − K x_c/8,
    b1 = K L (x_c − L/2) − a1 x_c, a2 = K L, b2 = −K L²/2,
    d2 = −y_c/2 − K L² x_c²/8 + K L x_c³/12 − K x_c⁴/48, c2 = −3 d2/x_c.
    """
    _validate_contact(cfg, contact_point_m)
    EI = cfg.flexural_rigidity_nm2
    L = cfg.length_m
    K = cfg.gravity_stiffness(theta_u_rad)
    xc, yc = contact_point_m, contact_deflection_m
    a1 = 1.5 * K * L / xc * (xc - L / 2) - 3 * yc / xc**3 - K * xc / 8  # (eq. 5)
    b1 = K * L * (xc - L / 2) - a1 * xc  # (eq. 5)
    a2 = K * L
    b2 = -K * L**2 / 2
    d2 = -yc / 2 - K * L**2 * xc**2 / 8 + K * L * xc**3 / 12 - K * xc**4 / 48  # (eq. 5)
    c2 = -3 * d2 / xc  # (eq. 5)
    force = EI * (a2 - a1)  # (eq. 7)
    return StaticContact(L, EI, K, xc, force, a1, b1, 0.0, 0.0, a2, b2, c2, d2)


def gauge_moments(
    cfg: SensorConfig, contact_point_m: float, force_n: float, theta_u_rad: float = 0.0
) -> tuple[float, float]:
    """Steady-state moments (Γ1, Γ2) [N·m] at the gauges x1 = 0 and x2 (eqs. 8–9).

    Γ_s,1(x) = F_c (x_c − x) − (K EI / 2)(L − x)² for x ≤ x_c (eq. 8). A gauge beyond
    the contact sees only the gravity of the free end, −(K EI/2)(L − x)².
    """
    _validate_contact(cfg, contact_point_m)
    L = cfg.length_m
    KEI = cfg.gravity_stiffness(theta_u_rad) * cfg.flexural_rigidity_nm2

    def at(x: float) -> float:
        contact = force_n * (contact_point_m - x) if x <= contact_point_m else 0.0
        return contact - 0.5 * KEI * (L - x) ** 2  # (eq. 8)

    return at(cfg.gauges.x1_m), at(cfg.gauges.x2_m)


def free_base_moment(cfg: SensorConfig, theta_u_rad: float = 0.0) -> float:
    """Static moment at the clamp with no contact, −ρ g cos θu L² / 2 [N·m]."""
    return -0.5 * cfg.gravity_stiffness(theta_u_rad) * cfg.flexural_rigidity_nm2 * cfg.length_m**2


def force_for_base_rotation(
    cfg: SensorConfig, contact_point_m: float, rotation_rad: float
) -> float:
    """Contact force after the clamp rotates ``rotation_rad`` past first contact [N].

    The contact point is fixed in space, so the rigid-beam line moves by x_c Δθ there and
    F_c = 3 EI Δθ / x_c² (linear theory; gravity's deflection was already present at
    first contact and cancels).
    """
    _validate_contact(cfg, contact_point_m)
    return 3.0 * cfg.flexural_rigidity_nm2 * rotation_rad / contact_point_m**2


def tip_deflection(
    flexural_rigidity_nm2: float,
    length_m: float,
    gravity_stiffness_m3: float,
    contact_point_m: float,
    force_n: float,
) -> float:
    """Tip deflection y(L) [m] under F_c at x_c and gravity (closed form, plain floats).

    y(L) = F_c x_c² (3L − x_c) / (6 EI) − K L⁴ / 8. Used by the estimator's 10 %-of-L
    validity check; the force term is monotone in x, so for the small gravity sag of a
    working sensor it is the largest deflection along the beam.
    """
    xc = contact_point_m
    return (
        force_n * xc * xc * (3.0 * length_m - xc) / (6.0 * flexural_rigidity_nm2)
        - gravity_stiffness_m3 * length_m**4 / 8.0
    )


__all__ = [
    "StaticContact",
    "force_for_base_rotation",
    "free_base_moment",
    "gauge_moments",
    "static_contact",
    "static_contact_from_deflection",
    "tip_deflection",
]
