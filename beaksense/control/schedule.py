"""The plant gain from motor angle to contact force, for the gain schedule.

With the object holding the beam at x_c and the motor pushed a small angle Δθ past the
angle of first contact, the static contact force is F = G(x_c) Δθ, with

    G(x_c) = 3 EI / (x_c (x_c + 3 EI c))      [N/rad],

c the servo compliance (hub rotation per unit base moment, 1/k_s). Derivation: the beam
clamped at the hub and held at x_c is a cantilever of tip stiffness 3EI/x_c³ at x_c, so
a hub rotation Δφ gives F = 3EI Δφ / x_c² (Gere & Timoshenko; the rigid-servo push the
simulator documents) and the base moment F x_c; that moment turns the servo's output back
by c F x_c, so Δθ = Δφ + c F x_c = F (x_c²/(3EI) + c x_c). For a rigid servo (c = 0)
G = 3EI/x_c², which changes by (290/90)² ≈ 10× over the grasp zone [90, 290] mm of the
prototype (14× over [x2, L]); with the prototype's compliant servo (c = 1/0.6 rad/(N·m))
it changes by about 5×.

The tip deflection under that force is w(L) = F x_c² (3L − x_c) / (6EI). With the linear
statics the estimator treats deflections above 10 % of L as invalid (the small-deflection
hypothesis of Feliu-Talegón et al.'s model); with the exact large-deflection statics
(``[estimator] statics = "auto"`` or ``"elastica"``) its estimates stay valid over the whole
range of its table (a linear tip deflection of 70 % of L on the prototype), and the
controller keeps 80 % of that (:func:`validity_limit_fraction`). The largest force that
can be regulated at x_c is :func:`deflection_limited_force_n` at that fraction.
"""

from __future__ import annotations

from beaksense.estimation.large_deflection import MAX_DEFLECTION
from beaksense.estimation.linear_deflection import DEFLECTION_LIMIT_FRACTION

#: Share of the exact-statics table's range (``MAX_DEFLECTION``) the controller may use:
#: the table's edge is where its estimates turn invalid, and the linear tip deflection of
#: the estimate is only an approximation of the table's coordinate there.
LARGE_DEFLECTION_SHARE = 0.8


def validity_limit_fraction(statics: str) -> float:
    """Largest linear tip deflection / L the estimator keeps valid with ``[estimator]
    statics``: 0.10 for ``"linear"``, ``LARGE_DEFLECTION_SHARE`` × ``MAX_DEFLECTION`` (0.56)
    for ``"auto"`` and ``"elastica"``."""
    if statics == "linear":
        return DEFLECTION_LIMIT_FRACTION
    return LARGE_DEFLECTION_SHARE * MAX_DEFLECTION


def motor_limited_force_n(
    contact_point_m: float,
    travel_rad: float,
    flexural_rigidity_nm2: float,
    compliance_rad_per_nm: float = 0.0,
) -> float:
    """G(x_c) · travel [N]: the contact force a motor push of ``travel_rad`` past the
    contact gives (:func:`plant_gain_n_per_rad`); 0 for no travel. With the travel left
    to the motor's end stop it is the largest force the servo can reach at x_c (on the
    geometrically exact beak the force stalled within 1 % of it at 250 and 290 mm)."""
    if not travel_rad > 0.0:
        return 0.0
    return travel_rad * plant_gain_n_per_rad(
        contact_point_m, flexural_rigidity_nm2, compliance_rad_per_nm
    )


def plant_gain_n_per_rad(
    contact_point_m: float, flexural_rigidity_nm2: float, compliance_rad_per_nm: float = 0.0
) -> float:
    """G(x_c) = 3EI / (x_c (x_c + 3EI c)) [N/rad]: contact force per radian of motor push.

    Parameters
    ----------
    contact_point_m : float
        x_c > 0 [m].
    flexural_rigidity_nm2 : float
        EI [N·m²].
    compliance_rad_per_nm : float
        Servo compliance c = 1/k_s [rad/(N·m)]; 0 for a rigid servo.
    """
    three_ei = 3.0 * flexural_rigidity_nm2
    return three_ei / (contact_point_m * (contact_point_m + three_ei * compliance_rad_per_nm))


def series_gain_n_per_rad(
    contact_point_m: float,
    flexural_rigidity_nm2: float,
    compliance_rad_per_nm: float = 0.0,
    object_compliance_m_per_n: float = 0.0,
) -> float:
    """G [N/rad] with a compliant object in series: the motor's push x_c Δθ at x_c is
    shared by the beam (x_c³/3EI per newton), the servo (c x_c²) and the object (C_o), so
    1/G = x_c²/(3EI) + c x_c + C_o/x_c — :func:`plant_gain_n_per_rad` with the compliance
    c + C_o/x_c²."""
    x = contact_point_m
    return plant_gain_n_per_rad(
        x, flexural_rigidity_nm2, compliance_rad_per_nm + object_compliance_m_per_n / (x * x)
    )


def deflection_limited_force_n(
    contact_point_m: float,
    length_m: float,
    flexural_rigidity_nm2: float,
    fraction: float = DEFLECTION_LIMIT_FRACTION,
) -> float:
    """Force [N] at x_c that deflects the tip by ``fraction`` L: fraction·L·6EI/(x_c²(3L − x_c))."""
    x = contact_point_m
    return fraction * length_m * 6.0 * flexural_rigidity_nm2 / (x * x * (3.0 * length_m - x))


__all__ = [
    "DEFLECTION_LIMIT_FRACTION",
    "LARGE_DEFLECTION_SHARE",
    "deflection_limited_force_n",
    "motor_limited_force_n",
    "plant_gain_n_per_rad",
    "series_gain_n_per_rad",
    "validity_limit_fraction",
]
