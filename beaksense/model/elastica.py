"""Exact large-deflection statics of the beam: the planar elastica with its own weight and
a frictionless point contact.

The paper's beam model (section III) is linear: deflection at most 10 % of L, abscissa of
the deformed beam ≈ x. This module drops that hypothesis and keeps the others (uniform,
inextensible, unshearable Euler–Bernoulli rod, clamped at the hub, free at the tip).

Frame (the clamp's): e_x along the clamp direction, e_y normal to it, up. s ∈ [0, L] is the
arc length (a material coordinate: the gauges sit at s = x1 = 0 and s = x2), θ(s) the
angle of the tangent t = (cos θ, sin θ) from e_x, r(s) the position (r(0) = 0, θ(0) = 0).

Loads. The weight ρ g per unit length points down; with the clamp at attitude θu from the
horizontal, in the clamp's frame q = −ρ g (sin θu, cos θu). The object touches at arc
length s_c and, being frictionless, pushes along the beam's normal there,
n_c = (−sin θ_c, cos θ_c), with magnitude F > 0.

Equilibrium of the part beyond s (N: the external force on it, M: the bending moment,
M = EI θ', the paper's Γ = EI y'' when deflections are small)::

    N(s) = q (L − s) + F n_c [s < s_c]
    dM/ds = −(cos θ N_y − sin θ N_x),       dθ/ds = M / EI,       dr/ds = (cos θ, sin θ)

with M(L) = 0 at the free tip. Small θ gives back eq. 8: M(s) = F (s_c − s) − ρ g cos θu
(L − s)²/2. The clamp condition θ(0) = 0 closes the problem. It is solved by shooting from
the tip on its unknown angle θ(L): a fixed-step fourth-order Runge–Kutta integration from
L to 0 in three segments (split at s_c and x2, so that the contact and the gauge are
nodes), together with the variational equations for dθ(0)/dθ(L), and Newton's method
on θ(0) = 0 started from the linear tip slope. Every operation is element-wise, so one
call solves any number of cases at once (NumPy arrays of s_c, F, θu).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.config import SensorConfig
from beaksense.errors import ModelError

#: Runge–Kutta steps per segment of the shooting integration (three segments).
STEPS_PER_SEGMENT = 16
#: Newton iterations of the shooting at most, and the tolerance on θ(0) [rad].
MAX_SHOOTING_ITERATIONS = 12
SHOOTING_TOLERANCE_RAD = 1e-12

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ElasticaSolution:
    """Solved large-deflection statics, element-wise over the cases (SI units).

    Attributes
    ----------
    contact_arc_m, force_n, theta_u_rad : ndarray
        The inputs s_c [m], F [N] (normal to the deformed beam) and θu [rad].
    gamma1_nm, gamma2_nm : ndarray
        Bending moments M(x1 = 0) and M(x2) [N·m] at the gauges (material points).
    tip_x_m, tip_y_m : ndarray
        Tip position r(L) in the clamp's frame [m]; ``tip_y_m`` is the tip deflection.
    contact_x_m, contact_y_m : ndarray
        Contact position r(s_c) in the clamp's frame [m].
    contact_angle_rad, tip_angle_rad : ndarray
        Tangent angles θ(s_c) and θ(L) [rad].
    residual_rad : ndarray
        |θ(0)| left by the shooting [rad] (the clamp condition).
    """

    contact_arc_m: Array
    force_n: Array
    theta_u_rad: Array
    gamma1_nm: Array
    gamma2_nm: Array
    tip_x_m: Array
    tip_y_m: Array
    contact_x_m: Array
    contact_y_m: Array
    contact_angle_rad: Array
    tip_angle_rad: Array
    residual_rad: Array


@dataclass(frozen=True)
class ElasticaBeam:
    """The constants of the elastica for one sensor (plain floats, SI units).

    Parameters
    ----------
    length_m, x2_m : float
        L and the second gauge's arc length x2 [m].
    flexural_rigidity_nm2 : float
        EI [N·m²].
    gravity_per_length_n_m : float
        ρ g [N/m].
    steps_per_segment : int
        Runge–Kutta steps in each of the three segments.
    """

    length_m: float
    x2_m: float
    flexural_rigidity_nm2: float
    gravity_per_length_n_m: float
    steps_per_segment: int = STEPS_PER_SEGMENT

    @classmethod
    def from_config(
        cls, cfg: SensorConfig, steps_per_segment: int = STEPS_PER_SEGMENT
    ) -> ElasticaBeam:
        """The beam of ``cfg``."""
        return cls(
            length_m=cfg.length_m,
            x2_m=cfg.gauges.x2_m,
            flexural_rigidity_nm2=cfg.flexural_rigidity_nm2,
            gravity_per_length_n_m=cfg.linear_density_kg_m * cfg.environment.gravity_m_s2,
            steps_per_segment=steps_per_segment,
        )

    def solve(
        self,
        contact_arc_m: ArrayLike,
        force_n: ArrayLike,
        theta_u_rad: ArrayLike = 0.0,
        tip_angle_guess_rad: ArrayLike | None = None,
        strict: bool = True,
    ) -> ElasticaSolution:
        """Large-deflection statics for contacts at s_c with normal force F, attitude θu.

        Parameters
        ----------
        contact_arc_m : array_like
            Contact arc length s_c in (0, L] [m] (a contact before x2 leaves M(x2) with
            the weight of the beam beyond x2 only).
        force_n : array_like
            Normal contact force F [N] (≥ 0 pushes the beam up, towards its normal).
        theta_u_rad : array_like
            Attitude θu of the clamp from the horizontal [rad].
        tip_angle_guess_rad : array_like, optional
            Start of the shooting on θ(L) (e.g. a neighbouring solution's
            ``tip_angle_rad``); the linear tip slope by default.
        strict : bool
            Raise if the shooting does not converge (default); with ``False`` the cases
            that did not are returned with their ``residual_rad`` (nan if they diverged).

        Raises
        ------
        ModelError
            If a contact lies outside (0, L], an input is not finite, or the shooting
            does not converge.
        """
        sc, f, th = np.broadcast_arrays(
            np.asarray(contact_arc_m, dtype=float),
            np.asarray(force_n, dtype=float),
            np.asarray(theta_u_rad, dtype=float),
        )
        shape = sc.shape
        sc, f, th = (np.ravel(a).astype(float) for a in (sc, f, th))
        L, ei = self.length_m, self.flexural_rigidity_nm2
        if not (np.isfinite(sc).all() and np.isfinite(f).all() and np.isfinite(th).all()):
            raise ModelError("elastica: contact point, force and attitude must be finite")
        tol = 1e-12 * L
        if sc.size and (sc.min() <= 0.0 or sc.max() > L + tol):
            raise ModelError(f"elastica: contact arc length must lie in (0, L = {L}] m")
        sc = np.minimum(sc, L)
        rho_g = self.gravity_per_length_n_m
        qx, qy = -rho_g * np.sin(th), -rho_g * np.cos(th)
        # start: the linear tip slope, F s_c²/(2 EI) − K L³/6
        tip = f * sc * sc / (2.0 * ei) + qy * L**3 / (6.0 * ei)
        if tip_angle_guess_rad is not None:
            tip = np.ravel(np.broadcast_to(np.asarray(tip_angle_guess_rad, float), shape)).copy()
        for _ in range(MAX_SHOOTING_ITERATIONS):
            out = self._shoot(sc, f, qx, qy, tip)
            theta0, dtheta0 = out[0], out[1]
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                tip = tip - theta0 / dtheta0
            if np.all(np.abs(theta0) < SHOOTING_TOLERANCE_RAD):
                break
        out = self._shoot(sc, f, qx, qy, tip)
        residual = np.abs(out[0])
        if strict and not np.all(residual < 1e3 * SHOOTING_TOLERANCE_RAD):
            raise ModelError(
                "elastica: the shooting did not converge (load too large for one branch); "
                f"worst |θ(0)| = {residual.max():.3g} rad"
            )
        _, _, m1, m2, x0, y0, thc, xc, yc = out
        # positions were integrated relative to the tip: r(s) = ρ(s) − ρ(0)
        return ElasticaSolution(
            contact_arc_m=sc.reshape(shape),
            force_n=f.reshape(shape),
            theta_u_rad=th.reshape(shape),
            gamma1_nm=m1.reshape(shape),
            gamma2_nm=m2.reshape(shape),
            tip_x_m=(-x0).reshape(shape),
            tip_y_m=(-y0).reshape(shape),
            contact_x_m=(xc - x0).reshape(shape),
            contact_y_m=(yc - y0).reshape(shape),
            contact_angle_rad=thc.reshape(shape),
            tip_angle_rad=tip.reshape(shape),
            residual_rad=residual.reshape(shape),
        )

    def _shoot(self, sc: Array, f: Array, qx: Array, qy: Array, tip: Array) -> tuple[Array, ...]:
        """Integrate from the tip (θ = ``tip``, M = 0) to the clamp.

        Returns θ(0), dθ(0)/dθ(L), M(0), M(x2), ρ_x(0), ρ_y(0), θ(s_c), ρ_x(s_c), ρ_y(s_c)
        with ρ(s) = r(s) − r(L).
        """
        L, x2, ei = self.length_m, self.x2_m, self.flexural_rigidity_nm2
        inv_ei = 1.0 / ei
        n = self.steps_per_segment
        zeros = np.zeros_like(sc)
        # state: θ, M, ρx, ρy, dθ, dM (derivatives w.r.t. θ(L))
        y = [tip.copy(), zeros.copy(), zeros.copy(), zeros.copy(), np.ones_like(sc), zeros.copy()]
        # contact force and its derivative w.r.t. θ(L), set at s_c
        state = {"fx": zeros, "fy": zeros, "dfx": zeros, "dfy": zeros}

        def rhs(s: Array, y: list[Array]) -> list[Array]:
            th, m, _, _, dth, dm = y
            c, sn = np.cos(th), np.sin(th)
            arm = L - s
            nx = qx * arm + state["fx"]
            ny = qy * arm + state["fy"]
            dnx, dny = state["dfx"], state["dfy"]
            return [
                m * inv_ei,
                sn * nx - c * ny,
                c,
                sn,
                dm * inv_ei,
                (c * nx + sn * ny) * dth + sn * dnx - c * dny,
            ]

        def segment(s0: Array, s1: Array, y: list[Array]) -> list[Array]:
            h = (s1 - s0) / n
            s = s0.copy()
            for _ in range(n):
                k1 = rhs(s, y)
                k2 = rhs(s + 0.5 * h, [a + 0.5 * h * k for a, k in zip(y, k1, strict=True)])
                k3 = rhs(s + 0.5 * h, [a + 0.5 * h * k for a, k in zip(y, k2, strict=True)])
                k4 = rhs(s + h, [a + h * k for a, k in zip(y, k3, strict=True)])
                y = [
                    a + (h / 6.0) * (p + 2.0 * q + 2.0 * r + w)
                    for a, p, q, r, w in zip(y, k1, k2, k3, k4, strict=True)
                ]
                s = s + h
            return y

        beyond = sc >= x2  # the contact is the first breakpoint from the tip
        hi = np.where(beyond, sc, x2)
        lo = np.where(beyond, x2, sc)
        y = segment(np.full_like(sc, L), hi, y)
        thc, rxc, ryc = y[0], y[2], y[3]
        m2 = y[1]
        self._apply_contact(state, f, y, beyond)
        y = segment(hi, lo, y)
        at_lo = ~beyond
        thc, rxc, ryc = (np.where(at_lo, a, b) for a, b in ((y[0], thc), (y[2], rxc), (y[3], ryc)))
        m2 = np.where(beyond, y[1], m2)
        self._apply_contact(state, f, y, at_lo)
        y = segment(lo, zeros, y)
        return y[0], y[4], y[1], m2, y[2], y[3], thc, rxc, ryc

    @staticmethod
    def _apply_contact(
        state: dict[str, Array], f: Array, y: list[Array], where: NDArray[np.bool_]
    ) -> None:
        """Add the contact force F n_c (and its derivative) where the integration is at s_c."""
        c, sn = np.cos(y[0]), np.sin(y[0])
        fw = np.where(where, f, 0.0)
        state["fx"] = state["fx"] - fw * sn
        state["fy"] = state["fy"] + fw * c
        state["dfx"] = state["dfx"] - fw * c * y[4]
        state["dfy"] = state["dfy"] - fw * sn * y[4]


def solve_elastica(
    cfg: SensorConfig,
    contact_arc_m: ArrayLike,
    force_n: ArrayLike,
    theta_u_rad: ArrayLike = 0.0,
) -> ElasticaSolution:
    """:meth:`ElasticaBeam.solve` for the beam of ``cfg``."""
    return ElasticaBeam.from_config(cfg).solve(contact_arc_m, force_n, theta_u_rad)


def force_for_tip_deflection(
    cfg: SensorConfig, contact_arc_m: ArrayLike, fraction_of_length: ArrayLike
) -> Array:
    """The force F [N] whose *linear* tip deflection F s_c² (3L − s_c)/(6 EI) is the given
    fraction of L (a convenient load scale; gravity not included)."""
    L, ei = cfg.length_m, cfg.flexural_rigidity_nm2
    sc = np.asarray(contact_arc_m, dtype=float)
    return np.asarray(fraction_of_length, dtype=float) * L * 6.0 * ei / (sc * sc * (3 * L - sc))


__all__ = [
    "ElasticaBeam",
    "ElasticaSolution",
    "force_for_tip_deflection",
    "solve_elastica",
]
