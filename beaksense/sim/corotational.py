"""Geometrically exact planar beak: co-rotational Euler–Bernoulli beam, finite rotations.

The linear simulator (:mod:`beaksense.sim.simulator`) keeps the paper's small-deflection
hypotheses. This module drops them: the beam may rotate and bend by any amount; only the
strain stays small (the beak's strains are below 1e-3).

Formulation
-----------
Nodes carry their world position and the absolute angle of the centre line,
u = (X₀, Y₀, θ₀, …, X_N, Y_N, θ_N), gravity along −Y. Each two-node element of reference
length l₀ = L/N is followed by a frame that rotates with its chord (angle β, current
length l); in that frame the deformation is small and linear (Crisfield, *Non-linear
Finite Element Analysis of Solids and Structures*, vol. 1, ch. 7):

    u_l = l − l₀,   θ1l = θ_a − β,   θ2l = θ_b − β,
    N = EA u_l / l₀,   (M₁, M₂) = EI/l₀ [[4, 2], [2, 4]] (θ1l, θ2l).

Internal force f = Bᵀ (N, M₁, M₂) and the consistent tangent
K_t = Bᵀ D B + N z zᵀ / l + (M₁ + M₂)(r zᵀ + z rᵀ) / l², with r = ∂l/∂u and z the chord
normal. The bending moment along the element is Γ(ξ) = EI κ(ξ), κ = (N₂''θ1l + N₄''θ2l)/l₀,
linear in ξ = s/l₀; the gauges read it at their arc lengths x1 and x2. The axial stiffness
is the section's (EA, stiff but finite: the beak's axial strain stays below 1e-4).

Inertia: the translational mass of the chords (linear interpolation, exact kinetic energy
of the chord motion: ρ l₀/6 [[2, 1], [1, 2]] per direction); no rotary inertia of the
section (Euler–Bernoulli, as the linear FE beam). The mass matrix is constant, so there
are no gyroscopic or centrifugal terms to add (they are inside the exact kinetic energy).
The nodal angles θ₁…θ_N carry no mass: their equations are equilibrium equations, solved
at t_{n+1} in every step (an index-1 algebraic part; giving them the section's tiny
rotary inertia instead would add modes near 10⁶ rad/s that the trapezoidal rule cannot
integrate).
Gravity: ρ g l₀/2 at each node of each element (the exact potential of the chords).

Hub and servo: node 0 is at the joint (X₀ = Y₀ = 0) and θ₀ = θl + φ. Rigid servo: φ =
θ_cmd(t) prescribed. Compliant servo: θ₀ is free with the hub inertia J_hub and the
servo spring and damper k_s (θ_cmd − φ) + c_s (θ̇_cmd − φ̇), as in the linear simulator.

Damping: Rayleigh, proportional to the *material* stiffness of the local deformations,
f_d = β_R Bᵀ D B u̇ (objective: a rigid motion is not damped; dissipation β_R ḋᵀDḋ ≥ 0),
with the same β_R = 2ζ/ω_ref as the linear simulator; ζ = 0 turns it off.

Contact: the object is a point P fixed in space. Frictionless sliding: the gap is the
signed distance g = (r(s*) − P)·n from P to the closest point s* of the centre line
(interpolated inside the element with the co-rotational Hermite shape), ∇g = n·∂r/∂u at
fixed s* (exact at the closest point); g ≥ 0, λ ≥ 0, λ g = 0, solved as an active set with
a Lagrange multiplier inside Newton. The contact's arc length s* moves with the
deflection and is recorded at every sample. Sticking (``contact="stick"``): while in
contact the material point s = x_c is held on P (two multipliers); it lets go when the
normal reaction would pull.

Time integration: generalised-α (Chung–Hulbert, spectral radius ρ∞, as the linear
simulator) with the forces averaged between t_n and t_{n+1} (equilibrium at t_{n+1} on the
massless angles), and a Newton iteration on the positions each step (banded Cholesky of the
iteration matrix, half-bandwidth 5, kept for a few steps while it converges fast).
The per-step work is in :mod:`beaksense.sim.corotational_kernel` (compiled with numba
when it is installed); :class:`CorotationalBeak` also has a vectorised NumPy path
(``kernel="numpy"``) that gives the same run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.model.modes import free_cantilever_frequencies
from beaksense.sim import corotational_kernel as ck
from beaksense.sim.corotational_numpy import (
    assemble_numpy,
    contact_geometry,
    python_original,
    run_steps_numpy,
)
from beaksense.sim.integrator import AlphaCoefficients, choose_step
from beaksense.sim.servo import Trajectory
from beaksense.sim.simulator import Obstacle, RawSimulation, SimulationParams

CONTACT_MODES = ("slide", "stick")
KERNELS = ("auto", "numba", "numpy")
#: Newton tolerance on the largest position [m] / angle [rad] update, relative to L.
NEWTON_TOLERANCE = 1e-9
MAX_NEWTON_ITERATIONS = 25


def section_area_m2(cfg: SensorConfig) -> float:
    """Cross-section area A [m²]: π d²/4, or the solid circle of the same I (A = √(4π I))."""
    b = cfg.beam
    if b.second_moment_m4 is None and b.diameter_m is not None:
        return math.pi * b.diameter_m**2 / 4.0
    return math.sqrt(4.0 * math.pi * b.second_moment)


@dataclass
class NonlinearRawSimulation(RawSimulation):
    """:class:`RawSimulation` of the geometrically exact beam, plus the moving contact.

    Attributes
    ----------
    contact_arc_length_m : ndarray
        Arc length s_c of the contact point at each sample [m] (nan out of contact).
    newton_iterations : ndarray
        Mean Newton iterations per internal step in each sample interval.
    """

    contact_arc_length_m: NDArray[np.float64] | None = None
    newton_iterations: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class StaticSolution:
    """A static equilibrium of the geometrically exact beam.

    Attributes
    ----------
    gamma1_nm, gamma2_nm : float
        Bending moments at the gauges x1 and x2 [N·m].
    contact_arc_length_m : float
        Arc length of the contact point s_c [m] (nan without contact).
    contact_force_n : float
        Normal contact force λ [N] (0 without contact).
    tip_deflection_m : float
        Distance of the tip from the hub's rigid line [m] (positive on the opening side).
    hub_angle_rad : float
        Hub (clamp) opening angle φ [rad] (differs from the command with a compliant servo).
    contact_point_xy_m : tuple of float
        The object point P in the world frame [m] (nan without contact).
    nodes : ndarray, shape (N + 1, 3)
        Node positions X, Y [m] and centre-line angles θ [rad].
    """

    gamma1_nm: float
    gamma2_nm: float
    contact_arc_length_m: float
    contact_force_n: float
    tip_deflection_m: float
    hub_angle_rad: float
    contact_point_xy_m: tuple[float, float]
    nodes: NDArray[np.float64]


def _resolve_kernel(kernel: str) -> str:
    if kernel not in KERNELS:
        raise SimulationError(f"kernel {kernel!r} is not one of {', '.join(KERNELS)}")
    if kernel == "auto":
        return "numba" if ck.HAVE_NUMBA else "numpy"
    if kernel == "numba" and not ck.HAVE_NUMBA:
        raise SimulationError("kernel 'numba' needs numba (pip install 'beaksense[fast]')")
    return kernel


class CorotationalBeak:
    """Assembled geometrically exact beak for one configuration and parameter set.

    Parameters
    ----------
    cfg : SensorConfig
        Beam (L, EI, ρ, section), gauges, sample period and gravity.
    params : SimulationParams, optional
        Elements, servo, damping, integrator and sensors, as for the linear simulator.
    contact : {"slide", "stick"}
        Frictionless sliding contact (default) or a sticking material point.
    kernel : {"auto", "numba", "numpy"}
        Step kernel: compiled (numba, the default when installed) or vectorised NumPy.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        params: SimulationParams | None = None,
        contact: str = "slide",
        kernel: str = "auto",
    ) -> None:
        if contact not in CONTACT_MODES:
            raise SimulationError(f"contact {contact!r} is not one of {', '.join(CONTACT_MODES)}")
        self.cfg = cfg
        self.params = params or SimulationParams()
        self.contact = contact
        self.kernel = _resolve_kernel(kernel)
        p = self.params
        n = p.n_elements
        if isinstance(n, bool) or int(n) != n or n < 4:
            raise SimulationError(f"the beam needs at least 4 finite elements, got {n!r}")
        self.n_el = int(n)
        self.length_m = cfg.length_m
        self.l0 = cfg.length_m / self.n_el
        self.ei = cfg.flexural_rigidity_nm2
        self.rho = cfg.linear_density_kg_m
        area = section_area_m2(cfg)
        self.ea = cfg.beam.youngs_modulus_pa * area
        self.rigid = p.servo.rigid
        self.f0 = 3 if self.rigid else 2
        self.n_dofs = 3 * (self.n_el + 1)
        self.gravity = cfg.environment.gravity_m_s2
        self.beta_rayleigh = p.damping.rayleigh_beta_s(cfg)
        self.coeffs = AlphaCoefficients.from_spectral_radius(p.integrator.spectral_radius)
        omega_max = float(free_cantilever_frequencies(cfg, p.integrator.resolved_modes)[-1])
        self.step_s, self.substeps = choose_step(
            cfg.estimator.sample_period_s, omega_max, p.integrator
        )
        # constant mass: diagonal and the coupling of DOF i with i + 3 (same direction,
        # next node)
        nd = self.n_dofs
        mdiag = np.zeros(nd)
        moff = np.zeros(nd)
        mt = self.rho * self.l0
        for e in range(self.n_el):
            for k in range(2):
                mdiag[3 * e + k] += mt / 3.0
                mdiag[3 * e + 3 + k] += mt / 3.0
                moff[3 * e + k] += mt / 6.0
        if not self.rigid:
            mdiag[2] += p.servo.hub_inertia_kg_m2
        self.mdiag, self.moff = mdiag, moff
        self.massless = (mdiag == 0.0).astype(float)  # the nodal angles (and a fixed hub)
        fgrav = np.zeros(nd)
        fgrav[1::3] = -self.gravity * np.bincount(
            np.r_[np.arange(self.n_el), np.arange(1, self.n_el + 1)],
            weights=np.full(2 * self.n_el, mt / 2.0),
            minlength=self.n_el + 1,
        )
        self.fgrav = fgrav
        self.tol = NEWTON_TOLERANCE * self.length_m

    # --- kinematics and energy ---------------------------------------------------------
    def straight(self, theta_abs_rad: float) -> NDArray[np.float64]:
        """Full DOF vector of the straight beam at absolute angle ``theta_abs_rad``."""
        u = np.zeros(self.n_dofs)
        s = np.arange(self.n_el + 1) * self.l0
        u[0::3] = s * math.cos(theta_abs_rad)
        u[1::3] = s * math.sin(theta_abs_rad)
        u[2::3] = theta_abs_rad
        return u

    def moment(self, u: NDArray[np.float64], s_m: float) -> float:
        """Bending moment Γ(s) = EI κ(s) [N·m] at arc length s."""
        return float(python_original(ck.moment_at)(u, float(s_m), self.n_el, self.l0, self.ei))

    def point(self, u: NDArray[np.float64], s_m: float) -> NDArray[np.float64]:
        """World position r(s) [m] of the material point at arc length s."""
        e = min(int(s_m / self.l0), self.n_el - 1)
        xi = min(max(s_m / self.l0 - e, 0.0), 1.0)
        work = np.empty(6)
        python_original(ck.curve_point)(u, e, xi, self.l0, work)
        return work[:2].copy()

    def tip_deflection(self, u: NDArray[np.float64]) -> float:
        """Distance of the tip from the hub's rigid line [m] (positive on the opening side)."""
        th = float(u[2])
        return float(-u[-3] * math.sin(th) + u[-2] * math.cos(th))

    def mechanical_energy(
        self, u: NDArray[np.float64], v: NDArray[np.float64], theta_l_rad: float, cmd_rad: float
    ) -> float:
        """Kinetic + strain + gravity (+ servo spring) energy [J] of a state.

        With the rigid servo the hub is taken at rest (constant command).
        """
        kin = 0.5 * float(v @ (self.mdiag * v)) + float(v[:-3] @ (self.moff[:-3] * v[3:]))
        if self.rigid:
            kin -= 0.5 * self.mdiag[2] * v[2] ** 2
        strain = assemble_numpy(self, u, np.zeros_like(u), False, 0.0, 0.0)[2]
        grav = -float(self.fgrav @ u)
        servo = 0.0
        if not self.rigid:
            servo = 0.5 * self.params.servo.stiffness_nm_rad * (u[2] - theta_l_rad - cmd_rad) ** 2
        return kin + strain + grav + servo

    def _initial_acceleration(
        self,
        u: NDArray[np.float64],
        v: NDArray[np.float64],
        theta_l_rad: float,
        cmd0: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """a₀ = M⁻¹ (f_grav − f_int − f_damping − f_servo) on the free DOFs at t = 0."""
        from scipy.linalg import solveh_banded

        f, _, _ = assemble_numpy(self, u, v, False, 0.0, 0.0)
        r = self.fgrav - f
        if not self.rigid:
            servo = self.params.servo
            r[2] -= servo.stiffness_nm_rad * (u[2] - theta_l_rad - cmd0[0])
            r[2] -= servo.damping_nms_rad * (v[2] - cmd0[1])
        f0 = self.f0
        nf = self.n_dofs - f0
        band = np.zeros((ck.BAND + 1, nf))
        band[0] = self.mdiag[f0:] + self.massless[f0:]  # a = 0 on the massless angles
        band[3, : nf - 3] = self.moff[f0:-3]
        a = np.zeros(self.n_dofs)
        a[f0:] = solveh_banded(band, r[f0:] * (1.0 - self.massless[f0:]), lower=True)
        if self.rigid:
            a[2] = cmd0[2]
        return a

    # --- statics ---------------------------------------------------------------------
    def _static_newton(
        self,
        u: NDArray[np.float64],
        theta_l_rad: float,
        cmd_rad: float,
        target: NDArray[np.float64] | None,
        stick_s_m: float | None,
        active: bool,
    ) -> tuple[NDArray[np.float64], float, float, float]:
        """Newton on f_int − f_grav (+ servo) = λ∇g; returns (u, λ, s_c, gap)."""
        from scipy.linalg import cho_solve_banded, cholesky_banded

        u = u.copy()
        f0 = self.f0
        ks = self.params.servo.stiffness_nm_rad
        if self.rigid:
            u[2] = theta_l_rad + cmd_rad
        u[0] = u[1] = 0.0
        lam = np.zeros(2)
        s_c = math.nan
        gap = math.inf
        for _ in range(60):
            f, ab, _e = assemble_numpy(self, u, np.zeros_like(u), True, 1.0, 0.0)
            r = f - self.fgrav
            if not self.rigid:
                r[2] += ks * (u[2] - theta_l_rad - cmd_rad)
                ab[0, 0] += ks
            res = r[f0:]
            try:
                factor = cholesky_banded(ab, lower=True)
            except np.linalg.LinAlgError:
                raise SimulationError(
                    "static tangent is not positive definite (the beam buckles or snaps)"
                ) from None
            dq = cho_solve_banded((factor, True), -res)
            g_rows: list[NDArray[np.float64]] = []
            g_vals: list[float] = []
            if target is not None:
                geo = contact_geometry(self, u, target, stick_s_m)
                gap = geo[0]
                s_c = geo[1]
                if active:
                    g_rows, g_vals = geo[2], geo[3]
                    if not g_rows:
                        raise SimulationError(
                            "nonlinear beam: the sliding contact reached the tip of the beam "
                            "(choose a contact point further from the tip, a smaller push, "
                            "or contact='stick')"
                        )
            if g_rows:
                G = np.array(g_rows)
                Z = cho_solve_banded((factor, True), G.T)
                A = G @ Z
                lam_vec = -np.linalg.solve(A, np.array(g_vals) + G @ dq)
                dq = dq + Z @ lam_vec
                lam[: lam_vec.size] = lam_vec
            u[f0:] += dq
            if np.max(np.abs(dq)) <= self.tol:
                if target is not None:
                    geo = contact_geometry(self, u, target, stick_s_m)
                    gap, s_c = geo[0], geo[1]
                return u, float(lam[0]), s_c, gap
        raise SimulationError("static Newton iteration did not converge")

    def static_state(
        self,
        theta_cmd_rad: float,
        theta_l_rad: float,
        initial: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Free equilibrium under gravity with the motor at ``theta_cmd_rad`` (no contact)."""
        u0 = self.straight(theta_l_rad + theta_cmd_rad) if initial is None else initial
        return self._static_newton(u0, theta_l_rad, theta_cmd_rad, None, None, False)[0]

    def object_point(self, obstacle: Obstacle, theta_l_rad: float) -> NDArray[np.float64]:
        """World position of the object: the point x_c of the beam statically sagged at θ_c."""
        xc = obstacle.contact_point_m
        if not (math.isfinite(xc) and 0.0 < xc <= self.length_m):
            raise SimulationError(
                f"contact point x_c = {xc} m must lie in (0, L = {self.length_m}] m"
            )
        u_c = self.static_state(obstacle.contact_angle_rad, theta_l_rad)
        return self.point(u_c, xc)

    def static_push(
        self,
        obstacle: Obstacle,
        theta_cmd_rad: float,
        theta_l_rad: float,
        max_increment_rad: float = math.radians(0.5),
    ) -> tuple[NDArray[np.float64], float, float, NDArray[np.float64]]:
        """Static equilibrium pressed on the object with the motor at ``theta_cmd_rad``.

        The command is moved from the contact angle θ_c to ``theta_cmd_rad`` in increments
        of at most ``max_increment_rad`` (continuation), the contact held active.

        Returns
        -------
        (u, λ [N], s_c [m], P [m])
        """
        P = self.object_point(obstacle, theta_l_rad)
        theta_c = obstacle.contact_angle_rad
        u = self.static_state(theta_c, theta_l_rad)
        stick = obstacle.contact_point_m if self.contact == "stick" else None
        n_inc = max(1, math.ceil(abs(theta_c - theta_cmd_rad) / max_increment_rad))
        lam, s_c = 0.0, obstacle.contact_point_m
        for k in range(1, n_inc + 1):
            cmd = theta_c + (theta_cmd_rad - theta_c) * k / n_inc
            u, lam, s_c, _gap = self._static_newton(u, theta_l_rad, cmd, P, stick, True)
        if lam < 0:
            raise SimulationError(
                "the beam does not press on the object at this command (it would pull)"
            )
        return u, lam, s_c, P

    # --- dynamics ----------------------------------------------------------------------
    def run(
        self,
        trajectory: Trajectory,
        theta_l_rad: float,
        duration_s: float,
        obstacle: Obstacle | None = None,
        record_states: bool = False,
        initial_state: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
    ) -> NonlinearRawSimulation:
        """Simulate ``duration_s`` seconds from static equilibrium at the initial command.

        Same arguments and outputs as :meth:`beaksense.sim.simulator.BeakModel.run`
        (``initial_state`` is a full DOF pair (u, v) here), plus the contact's arc length.

        Raises
        ------
        SimulationError
            Non-positive duration, x_c outside (0, L], a start inside the object, or a
            Newton iteration that does not converge.
        """
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise SimulationError(f"duration {duration_s} s must be > 0")
        cfg = self.cfg
        Ts = cfg.estimator.sample_period_s
        h, k = self.step_s, self.substeps
        n_samples = max(1, math.ceil(duration_s / Ts - 1e-9))
        n_steps = n_samples * k
        t_steps = np.arange(n_steps + 1) * h
        th, thd, thdd = trajectory.evaluate(t_steps)
        cmd = np.ascontiguousarray(np.column_stack([th, thd, thdd]))
        if initial_state is None:
            u = self.static_state(float(th[0]), theta_l_rad)
            v = np.zeros(self.n_dofs)
            if self.rigid:  # the prescribed hub rate turns the whole beam
                v[0::3] = -u[1::3] * thd[0]
                v[1::3] = u[0::3] * thd[0]
                v[2::3] = thd[0]
        else:
            u, v = (np.asarray(x, dtype=float).copy() for x in initial_state)
        a = self._initial_acceleration(u, v, theta_l_rad, cmd[0])
        contact_mode = 0
        P = np.zeros(2)
        xi_stick = 0.0
        if obstacle is not None:
            P = self.object_point(obstacle, theta_l_rad)
            contact_mode = 1 if self.contact == "slide" else 2
            xi_stick = obstacle.contact_point_m / self.l0
            geo = contact_geometry(self, u, P, None)
            if geo[0] < 0:
                raise SimulationError(
                    f"the beam starts {-geo[0] * 1e3:.3g} mm inside the object (initial gap < 0)"
                )
        consts = np.zeros(ck.N_CONSTS)
        c = self.coeffs
        servo = self.params.servo
        consts[ck.C_L0], consts[ck.C_EA], consts[ck.C_EI] = self.l0, self.ea, self.ei
        consts[ck.C_BETA_R], consts[ck.C_H] = self.beta_rayleigh, h
        consts[ck.C_AM], consts[ck.C_AF] = c.alpha_m, c.alpha_f
        consts[ck.C_BETA], consts[ck.C_GAMMA] = c.beta, c.gamma
        consts[ck.C_KS] = 0.0 if self.rigid else servo.stiffness_nm_rad
        consts[ck.C_CS] = 0.0 if self.rigid else servo.damping_nms_rad
        consts[ck.C_THETA_L], consts[ck.C_GRAV] = theta_l_rad, self.gravity
        consts[ck.C_PX], consts[ck.C_PY] = P
        consts[ck.C_TOL], consts[ck.C_XI_STICK] = self.tol, xi_stick
        consts[ck.C_S1], consts[ck.C_S2] = cfg.gauges.x1_m, cfg.gauges.x2_m
        out = np.zeros((n_samples + 1, 8))
        out[0, 0] = self.moment(u, cfg.gauges.x1_m)
        out[0, 1] = self.moment(u, cfg.gauges.x2_m)
        out[0, 2] = u[2]
        out[0, 3] = self.tip_deflection(u)
        out[0, 6] = math.nan
        shape = (n_samples + 1, self.n_dofs) if record_states else (0, self.n_dofs)
        states_u, states_v = np.zeros(shape), np.zeros(shape)
        if record_states:
            states_u[0], states_v[0] = u, v
        args = (
            consts,
            self.n_el,
            self.f0,
            k,
            contact_mode,
            MAX_NEWTON_ITERATIONS,
            self.mdiag,
            self.moff,
            self.massless,
            self.fgrav,
            cmd,
            u,
            v,
            a,
            out,
            states_u,
            states_v,
        )
        if self.kernel == "numba":
            status, t_first = ck.run_steps(*args)
        else:
            status, t_first = run_steps_numpy(self, *args)
        if status != 0:
            if status <= -2_000_000_000:
                t_slip = (-2_000_000_000 - status) * h
                raise SimulationError(
                    f"nonlinear beam: the sliding contact reached the tip of the beam at "
                    f"t = {t_slip:.6g} s (a frictionless point contact slides towards the "
                    "tip as the beam deflects; choose a contact point further from the tip, "
                    "a smaller push, or contact='stick')"
                )
            if status <= -1_000_000_000:
                step = -1_000_000_000 - status
                why = "the iteration matrix is not positive definite"
            else:
                step = -1 - status
                why = "Newton did not converge"
            raise SimulationError(
                f"nonlinear beam: {why} at t = {step * h:.6g} s (try a smaller --step-ms)"
            )
        idx = np.arange(n_samples + 1) * k
        return NonlinearRawSimulation(
            t_s=cast("NDArray[np.float64]", idx * h),
            gamma1_nm=out[:, 0].copy(),
            gamma2_nm=out[:, 1].copy(),
            theta_motor_rad=th[idx],
            theta_hub_rad=out[:, 2] - theta_l_rad,
            theta_l_rad=float(theta_l_rad),
            tip_deflection_m=out[:, 3].copy(),
            contact_force_n=out[:, 4].copy(),
            contact_fraction=out[:, 5].copy(),
            first_contact_time_s=None if t_first < 0 else float(t_first),
            step_s=h,
            reference_rad=0.0,
            states=(states_u, states_v) if record_states else None,
            contact_arc_length_m=out[:, 6].copy(),
            newton_iterations=out[:, 7].copy(),
        )


def static_equilibrium(
    cfg: SensorConfig,
    contact_point_m: float,
    push_rad: float,
    attitude_rad: float = 0.0,
    *,
    contact_angle_rad: float = math.radians(10.0),
    params: SimulationParams | None = None,
    contact: str = "slide",
    max_increment_rad: float = math.radians(2.0),
) -> StaticSolution:
    """Static grasp of the geometrically exact beam: the moments, s_c and force.

    The object is placed as in :func:`beaksense.sim.scenarios.simulate_grasp` (where the
    statically sagged beam touches it at x_c with the motor at θ_c, upper mandible at
    ``attitude_rad``), then the motor is pushed ``push_rad`` further (rigid or compliant
    servo from ``params``). This is the held state a grasp settles to.

    Parameters
    ----------
    cfg : SensorConfig
    contact_point_m : float
        x_c in (0, L] [m] (material arc length of the first touch).
    push_rad : float
        Motor push Δθ ≥ 0 past the contact angle [rad].
    attitude_rad : float
        θu at first contact [rad].
    contact_angle_rad : float
        θ_c [rad] (default 10°, the grasp manoeuvre's).
    params : SimulationParams, optional
        Elements and servo (default 120 elements, compliant servo).
    contact : {"slide", "stick"}
    max_increment_rad : float
        Largest command increment of the continuation from θ_c to θ_c − push [rad]
        (default 2°; larger is faster, Newton may then need more iterations).

    Returns
    -------
    StaticSolution

    Raises
    ------
    SimulationError
        A negative push, x_c outside (0, L], a contact that slides off the tip, or a
        Newton iteration that does not converge.
    """
    if not (math.isfinite(push_rad) and push_rad >= 0):
        raise SimulationError(f"push {push_rad} rad must be >= 0")
    model = CorotationalBeak(cfg, params, contact=contact, kernel="numpy")
    theta_l = attitude_rad - contact_angle_rad
    obstacle = Obstacle(contact_point_m, contact_angle_rad)
    if push_rad == 0:
        P = model.object_point(obstacle, theta_l)
        u = model.static_state(contact_angle_rad, theta_l)
        lam, s_c = 0.0, contact_point_m
    else:
        u, lam, s_c, P = model.static_push(
            obstacle, contact_angle_rad - push_rad, theta_l, max_increment_rad
        )
    return StaticSolution(
        gamma1_nm=model.moment(u, cfg.gauges.x1_m),
        gamma2_nm=model.moment(u, cfg.gauges.x2_m),
        contact_arc_length_m=float(s_c),
        contact_force_n=float(lam),
        tip_deflection_m=model.tip_deflection(u),
        hub_angle_rad=float(u[2] - theta_l),
        contact_point_xy_m=(float(P[0]), float(P[1])),
        nodes=u.reshape(-1, 3).copy(),
    )


__all__ = [
    "CONTACT_MODES",
    "KERNELS",
    "CorotationalBeak",
    "NonlinearRawSimulation",
    "StaticSolution",
    "run_steps_numpy",
    "section_area_m2",
    "static_equilibrium",
]
