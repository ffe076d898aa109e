"""Independent reference for the large-deflection statics: the planar elastica with its
own weight and a frictionless point contact, solved as a two-point boundary-value problem
with ``scipy.integrate.solve_bvp`` (collocation), not by shooting.

Two segments, [0, s_c] and [s_c, L], each mapped onto τ ∈ [0, 1]; on each the state is the
tangent angle θ, the bending moment M, the force N = (N_x, N_y) that the part beyond acts
with, and the position (x, y), in the clamp's frame:

    θ' = M/EI,  M' = N_x sin θ − N_y cos θ,  N' = −q,  r' = (cos θ, sin θ)

with q = −ρ g (sin θu, cos θu). Boundary conditions: θ = 0 and r = 0 at the clamp; M = 0
and N = 0 at the tip; θ, M and r continuous at s_c; N jumps by the contact force
F (−sin θ_c, cos θ_c), normal to the deformed beam.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_bvp


def elastica_bvp(
    length_m: float,
    x2_m: float,
    flexural_rigidity_nm2: float,
    gravity_per_length_n_m: float,
    contact_arc_m: float,
    force_n: float,
    theta_u_rad: float,
    tol: float = 1e-10,
) -> dict[str, float]:
    """M(0), M(x2), the tip and contact positions of one case (x2 < s_c ≤ L)."""
    L, ei, sc = length_m, flexural_rigidity_nm2, contact_arc_m
    qx = -gravity_per_length_n_m * np.sin(theta_u_rad)
    qy = -gravity_per_length_n_m * np.cos(theta_u_rad)
    lengths = (sc, L - sc)

    def rhs(tau, y):
        out = np.empty_like(y)
        for k, ell in enumerate(lengths):
            th, m, nx, ny = y[6 * k], y[6 * k + 1], y[6 * k + 2], y[6 * k + 3]
            out[6 * k] = ell * m / ei
            out[6 * k + 1] = ell * (nx * np.sin(th) - ny * np.cos(th))
            out[6 * k + 2] = -ell * qx
            out[6 * k + 3] = -ell * qy
            out[6 * k + 4] = ell * np.cos(th)
            out[6 * k + 5] = ell * np.sin(th)
        return out

    def bc(ya, yb):
        a, b = ya, yb  # segment 1: indices 0..5, segment 2: 6..11
        thc = b[0]
        return np.array(
            [
                a[0],
                a[4],
                a[5],  # clamp
                b[7],
                b[8],
                b[9],  # free tip: M = 0, N = 0
                b[0] - a[6],
                b[1] - a[7],
                b[4] - a[10],
                b[5] - a[11],  # continuity at s_c
                b[2] - (a[8] - force_n * np.sin(thc)),
                b[3] - (a[9] + force_n * np.cos(thc)),  # jump by F n_c
            ]
        )

    tau = np.linspace(0.0, 1.0, 41)
    y0 = np.zeros((12, tau.size))
    # linear initial guess
    s1, s2 = tau * sc, sc + tau * (L - sc)
    y0[1] = force_n * (sc - s1) + qy * (L - s1) ** 2 / 2
    y0[7] = qy * (L - s2) ** 2 / 2
    y0[3] = force_n + qy * (L - s1)
    y0[9] = qy * (L - s2)
    y0[4], y0[10] = s1, s2
    sol = solve_bvp(rhs, bc, tau, y0, tol=tol, max_nodes=200000)
    if not sol.success:
        raise RuntimeError(sol.message)
    t2 = x2_m / sc
    return {
        "gamma1_nm": float(sol.sol(0.0)[1]),
        "gamma2_nm": float(sol.sol(t2)[1]),
        "tip_x_m": float(sol.sol(1.0)[10]),
        "tip_y_m": float(sol.sol(1.0)[11]),
        "contact_x_m": float(sol.sol(1.0)[4]),
        "contact_y_m": float(sol.sol(1.0)[5]),
    }
