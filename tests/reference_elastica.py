"""Independent reference: the planar elastica with gravity and a point force (solve_bvp).

A continuum model, written from the equilibrium of a rod and nothing of the simulator's
discretisation: arc length s ∈ [0, L] of the unstretched rod, centre line r(s), tangent
angle θ(s), internal force n(s) and moment m(s) exerted by the outer part (s, L] on the
inner part. Loads: gravity −ρ g ŷ per unit length and a point force F at s_c.

    n(s) = −ρ g (L − s) ŷ + F·[s < s_c]                 (equilibrium of the outer part)
    r' = (1 + ε)(cos θ, sin θ),   ε = n·t / EA          (stiff but extensible)
    EI θ' = m,   m' = −r' × n

Clamp: r(0) = 0, θ(0) = θ₀ (rigid servo) or k_s (θl + θ_cmd − θ₀) + m(0) = 0 (compliant);
free tip m(L) = 0. Contact: r(s_c) = P; frictionless sliding F = λ n̂(θ(s_c)) with s_c and
λ unknown; sticking F free with s_c = x_c fixed. The rod is split at s_c into two
segments mapped to τ ∈ [0, 1], so the point force is a jump and s_c a parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_bvp

TOL = 1e-10
N_NODES = 400


@dataclass(frozen=True)
class Rod:
    """Uniform rod: L [m], EI [N·m²], EA [N], ρ [kg/m], g [m/s²]."""

    length_m: float
    ei: float
    ea: float
    rho: float
    g: float


@dataclass
class ElasticaSolution:
    """A converged elastica (``sol`` maps τ to the 8-state of both segments)."""

    rod: Rod
    sol: object
    theta0: float
    s_c: float
    force: np.ndarray  # (Fx, Fy) [N]
    lam: float  # normal force [N] (nan when sticking)

    def _state(self, s_m: float) -> np.ndarray:
        L = self.rod.length_m
        if s_m <= self.s_c:
            return self.sol.sol(s_m / self.s_c)[:4]
        return self.sol.sol((s_m - self.s_c) / (L - self.s_c))[4:]

    def moment(self, s_m: float) -> float:
        """m(s) = EI θ'(s) [N·m]."""
        return float(self._state(s_m)[3])

    def point(self, s_m: float) -> np.ndarray:
        """r(s) [m]."""
        return self._state(s_m)[:2].copy()

    def tip_deflection(self) -> float:
        """Distance of the tip from the clamp's rigid line [m] (positive on the +normal side)."""
        r = self.point(self.rod.length_m)
        return float(-r[0] * math.sin(self.theta0) + r[1] * math.cos(self.theta0))


def _rhs(rod: Rod, s, theta, m, fx, fy):
    nx = fx + 0.0 * s
    ny = -rod.rho * rod.g * (rod.length_m - s) + fy
    c, sn = np.cos(theta), np.sin(theta)
    eps = (nx * c + ny * sn) / rod.ea
    stretch = 1.0 + eps
    return stretch * c, stretch * sn, m / rod.ei, -stretch * (c * ny - sn * nx)


def free_elastica(rod: Rod, theta0: float) -> ElasticaSolution:
    """The rod under gravity alone, clamped at angle θ₀ (one segment, split at L/2)."""
    L = rod.length_m
    half = L / 2

    def fun(tau, y):
        out = np.empty_like(y)
        for seg, (start, ln) in enumerate(((0.0, half), (half, L - half))):
            s = start + tau * ln
            dx, dy, dth, dm = _rhs(rod, s, y[4 * seg + 2], y[4 * seg + 3], 0.0, 0.0)
            out[4 * seg : 4 * seg + 4] = np.array([dx, dy, dth, dm]) * ln
        return out

    def bc(ya, yb):
        return np.array(
            [
                ya[0],
                ya[1],
                ya[2] - theta0,
                ya[4] - yb[0],
                ya[5] - yb[1],
                ya[6] - yb[2],
                ya[7] - yb[3],
                yb[7],
            ]
        )

    tau = np.linspace(0, 1, N_NODES)
    y = np.zeros((8, tau.size))
    y[0] = tau * half * math.cos(theta0)
    y[1] = tau * half * math.sin(theta0)
    y[4] = (half + tau * half) * math.cos(theta0)
    y[5] = (half + tau * half) * math.sin(theta0)
    y[2] = y[6] = theta0
    sol = solve_bvp(fun, bc, tau, y, tol=TOL, max_nodes=200000)
    assert sol.success, sol.message
    return ElasticaSolution(rod, sol, theta0, half, np.zeros(2), 0.0)


def contact_elastica(
    rod: Rod,
    theta0: float,
    target: np.ndarray,
    guess: ElasticaSolution,
    s_stick: float | None = None,
) -> ElasticaSolution:
    """The rod clamped at θ₀ pressed on the point ``target`` (sliding, or sticking at s_stick).

    ``guess`` gives the initial state (continuation from a neighbouring solution).
    """
    L = rod.length_m
    sliding = s_stick is None
    px, py = float(target[0]), float(target[1])

    def forces(p):
        if sliding:
            lam, s_c, th_c = p
            return s_c, -lam * math.sin(th_c), lam * math.cos(th_c)
        return s_stick, p[0], p[1]

    def fun(tau, y, p):
        s_c, fx, fy = forces(p)
        out = np.empty_like(y)
        for seg, (start, ln, fxs, fys) in enumerate(((0.0, s_c, fx, fy), (s_c, L - s_c, 0, 0))):
            s = start + tau * ln
            dx, dy, dth, dm = _rhs(rod, s, y[4 * seg + 2], y[4 * seg + 3], fxs, fys)
            out[4 * seg : 4 * seg + 4] = np.array([dx, dy, dth, dm]) * ln
        return out

    def bc(ya, yb, p):
        res = [
            ya[0],
            ya[1],
            ya[2] - theta0,
            ya[4] - yb[0],
            ya[5] - yb[1],
            ya[6] - yb[2],
            ya[7] - yb[3],
            yb[7],
            yb[0] - px,
            yb[1] - py,
        ]
        if sliding:
            res.append(yb[2] - p[2])
        return np.array(res)

    s_c0 = guess.s_c
    tau = np.linspace(0, 1, N_NODES)
    y = np.empty((8, tau.size))
    s_a = tau * s_c0
    s_b = s_c0 + tau * (L - s_c0)
    for seg, s in enumerate((s_a, s_b)):
        for k, s_val in enumerate(s):
            y[4 * seg : 4 * seg + 4, k] = guess._state(float(s_val))
    if sliding:
        fx, fy = guess.force
        lam = guess.lam if guess.lam else 1e-3
        p0 = np.array([lam, s_c0, float(guess._state(s_c0)[2])])
        del fx, fy
    else:
        p0 = np.array(guess.force, dtype=float)
    sol = solve_bvp(fun, bc, tau, y, p=p0, tol=TOL, max_nodes=200000)
    assert sol.success, sol.message
    s_c, fx, fy = forces(sol.p)
    lam = float(sol.p[0]) if sliding else math.nan
    # re-wrap the solution with the contact split at the converged s_c
    return ElasticaSolution(rod, sol, theta0, float(s_c), np.array([fx, fy]), lam)


def _regrid(sol: ElasticaSolution, s_c: float) -> ElasticaSolution:
    """The free solution seen as split at s_c (initial guess for the first contact solve)."""
    L = sol.rod.length_m
    tau = np.linspace(0, 1, N_NODES)
    y = np.empty((8, tau.size))
    for seg, s in enumerate((tau * s_c, s_c + tau * (L - s_c))):
        for k, s_val in enumerate(s):
            y[4 * seg : 4 * seg + 4, k] = sol._state(float(s_val))

    class _Dense:
        def __init__(self, yy):
            from scipy.interpolate import CubicSpline

            self.spline = CubicSpline(tau, yy, axis=1)

        def sol(self, t):
            return self.spline(t)

    return ElasticaSolution(sol.rod, _Dense(y), sol.theta0, s_c, np.zeros(2), 0.0)


def grasp_elastica(
    rod: Rod,
    theta_l: float,
    contact_angle: float,
    contact_point_m: float,
    push: float,
    sticking: bool = False,
    max_increment: float = math.radians(1.0),
) -> tuple[ElasticaSolution, np.ndarray]:
    """The object at r(x_c) of the free rod at θ_c; then the clamp pushed by ``push``.

    Returns (solution, object point).
    """
    free = free_elastica(rod, theta_l + contact_angle)
    target = free.point(contact_point_m)
    guess = _regrid(free, contact_point_m)
    n_inc = max(1, math.ceil(push / max_increment))
    sol = guess
    for k in range(1, n_inc + 1):
        theta0 = theta_l + contact_angle - push * k / n_inc
        sol = contact_elastica(
            rod, theta0, target, sol, s_stick=contact_point_m if sticking else None
        )
    return sol, target
