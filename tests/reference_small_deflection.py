"""Independent reference: the small-deflection limit of the exact statics, with the weight's
axial component (first-order beam-column theory), in closed form.

Written from the equilibrium of the part of the rod beyond s, linearised about the
straight rod, and nothing of the elastica solver or its table. In the clamp's frame the
weight is q = (q_x, q_y) = −ρ g (sin θu, cos θu) per unit length and the object pushes
with F at s_c. For small slopes θ(σ) the bending moment is

    M(s) = F (s_c − s)⁺ + q_y (L − s)²/2 − q_x ∫_s^L θ(σ) (L − σ) dσ

(the axial load q_x (L − σ) acting through the deflection y(σ) − y(s)), with the slope of
the linear theory, θ = θ_g + F Θ:

    θ_g(σ) = q_y (L³ − (L − σ)³) / (6 EI),      Θ(σ) = (s_c min(σ, s_c) − min(σ, s_c)²/2) / EI.

The last term is first order in the deflection *and* in the weight: it does not vanish
with the load relative to F (s_c − s), so the linear statics (eq. 8, which leave it out)
and the exact ones differ by it however small the deflection, unless θu = 0. Its F-free
part, −q_x ∫ θ_g (L − σ), is the free beam's own departure from −ρ g cos θu (L − s)²/2
(second order in the weight). Left out: terms of second order in the slope (lever arms
shortened by the bending, the normal force tilted) and the other second-order weight
terms — a few µm on the prototype at tip deflections of 2 % of L.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

# Gauss–Legendre nodes: exact for the piecewise polynomials (degree ≤ 4) integrated here
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(4)


def _integral(f, a: float, b: float) -> float:
    """∫_a^b f(σ) dσ for a polynomial f of degree ≤ 7."""
    if b <= a:
        return 0.0
    half = 0.5 * (b - a)
    return float(half * np.dot(_WEIGHTS, f(half * _NODES + 0.5 * (a + b))))


class SmallDeflectionBeam:
    """The rod of length L, second gauge at x2, EI, ρ g (SI units)."""

    def __init__(self, length_m: float, x2_m: float, ei_nm2: float, rho_g_n_m: float) -> None:
        self.L, self.x2, self.ei, self.rho_g = length_m, x2_m, ei_nm2, rho_g_n_m

    def _axial_terms(self, s_c: float, theta_u: float, x: float) -> tuple[float, float]:
        """−q_x ∫_x^L θ (L − σ) dσ split into its part without the contact and its part per
        unit force."""
        L, ei = self.L, self.ei
        qx = -self.rho_g * math.sin(theta_u)
        qy = -self.rho_g * math.cos(theta_u)

        def sag(s):
            return qy * (L**3 - (L - s) ** 3) / (6.0 * ei) * (L - s)

        def unit(s):
            m = np.minimum(s, s_c)
            return (s_c * m - 0.5 * m * m) / ei * (L - s)

        free = -qx * _integral(sag, x, L)
        per_force = -qx * (_integral(unit, x, max(x, s_c)) + _integral(unit, max(x, s_c), L))
        return free, per_force

    def linear_moments(self, s_c: float, force_n: float, theta_u: float) -> tuple[float, float]:
        """The moments the linear estimator sees (the gauges' Γ + ρ g cos θu (L − x)²/2):
        F (s_c − x) plus the axial terms, at x = 0 and x = x2."""
        out = []
        for x in (0.0, self.x2):
            free, per_force = self._axial_terms(s_c, theta_u, x)
            out.append(force_n * (max(s_c - x, 0.0) + per_force) + free)
        return out[0], out[1]

    def linear_estimate(self, s_c: float, force_n: float, theta_u: float) -> tuple[float, float]:
        """Eqs. 11–12 on those moments: (x_c,e [m], F_c,e [N])."""
        m1, m2 = self.linear_moments(s_c, force_n, theta_u)
        f = (m1 - m2) / self.x2
        return m1 / f, f

    def invert(self, point_m: float, force_n: float, theta_u: float) -> tuple[float, float]:
        """The contact (s_c, F) whose moments have the linear estimate (point, force)."""
        x2 = self.x2
        m1, m2 = force_n * point_m, force_n * (point_m - x2)

        def residual(s_c: float) -> float:
            f1, a1 = self._axial_terms(s_c, theta_u, 0.0)
            f2, a2 = self._axial_terms(s_c, theta_u, x2)
            # (m1 − f1) (s_c − x2 + a2) = (m2 − f2) (s_c + a1): both force the same F
            return (m1 - f1) * (s_c - x2 + a2) - (m2 - f2) * (s_c + a1)

        s_c = brentq(residual, x2 + 1e-6 * self.L, 1.5 * self.L, xtol=1e-13, rtol=1e-13)
        f1, a1 = self._axial_terms(s_c, theta_u, 0.0)
        return s_c, (m1 - f1) / (s_c + a1)
