"""Generalised-α time stepping with one unilateral point constraint.

Scheme (Chung & Hulbert 1993). For M a + C v + K q = f + gᵀλ,

    M a_{n+1−αm} + C v_{n+1−αf} + K q_{n+1−αf} = f_{n+1−αf} + gᵀλ,
    q_{n+1} = q_n + h v_n + h² ((½ − β) a_n + β a_{n+1}),
    v_{n+1} = v_n + h ((1 − γ) a_n + γ a_{n+1}),

with x_{n+1−α} = (1 − α) x_{n+1} + α x_n and, for a spectral radius ρ∞ ∈ [0, 1] at
infinite frequency, αm = (2ρ∞ − 1)/(ρ∞ + 1), αf = ρ∞/(ρ∞ + 1), γ = ½ − αm + αf,
β = ¼ (1 − αm + αf)². It is unconditionally stable and second-order accurate for every
ρ∞; ρ∞ = 1 is the trapezoidal rule (Newmark average acceleration: no numerical damping,
energy conserved exactly for linear undamped systems). ρ∞ < 1 damps the highest
frequencies only: the algorithmic damping ratio grows like (ωh)³, so the modes the
simulator resolves (ωh ≲ 0.3) lose under 10⁻³ per period at ρ∞ = 0.8.

Why the default is ρ∞ = 0.8. With the contact closed, the constrained DOF combination
has q_{n+1} = q_n; in the trapezoidal rule its velocity then flips sign every step
forever (v_{n+1} = −v_n), and the contact chatters open/closed at the step rate. With
ρ∞ = 0.8 that spurious mode decays by a factor ρ∞ per step (it is gone after ~20 steps,
10 ms at the default step) while the physical bounces of the beam, which last tens of
milliseconds, are resolved.

Constraint. The gap g·q_{n+1} − s must stay ≥ 0 (the object is rigid and fixed). The
iteration matrix S = (1−αm) M + (1−αf) γh C + (1−αf) βh² K is factorised once (banded
Cholesky) and z = S⁻¹gᵀ is back-solved once. Each step solves S a* = r; if the free
prediction violates the gap, the multiplier λ = −gap*/(βh² g·z) ≥ 0 closes it exactly and
a = a* + λ z. This is the exact solution of the one-constraint complementarity problem
(λ ≥ 0, gap ≥ 0, λ·gap = 0) of the step: the contact engages when the beam reaches the
surface, holds while λ > 0 and releases as soon as holding would need λ < 0. λ is the
contact force at t_{n+1−αf} [N].

Kernels. :func:`run_kernel` marches the steps either in Python over NumPy/BLAS/LAPACK
calls (``kernel="python"``, always available) or in one function compiled by numba
(``kernel="compiled"``, :mod:`beaksense.sim.compiled_kernel`, the optional ``fast``
extra); ``"auto"`` (default) takes the compiled one when numba can be imported. Both do
the same arithmetic and agree to round-off. The banded LAPACK/BLAS routines (the factor
of S, the per-step solve and products) come from ``scipy.linalg``
(:mod:`beaksense.sim.banded`).

The settings, the coefficients and the step choice are in
:mod:`beaksense.sim.generalised_alpha`, the choice of the step loop in
:mod:`beaksense.sim.kernel_choice` (all importable from here).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from beaksense.errors import SimulationError
from beaksense.sim.banded import get_lapack
from beaksense.sim.generalised_alpha import (
    AlphaCoefficients,
    IntegratorParams,
    amplification_matrix,
    choose_step,
    relative_period_error,
)
from beaksense.sim.kernel_choice import (
    COMPILED_BREAK_EVEN_DOF_STEPS,
    KERNELS,
    compiled_march,
    kernel_for_one_run,
    resolve_kernel,
)


@dataclass
class StepOperators:
    """Factorised operators of one linear system for a fixed step.

    Attributes
    ----------
    h : float
        Step [s].
    coeffs : AlphaCoefficients
    mass_ab, stiffness_ab : ndarray, shape (4, n)
        M and K (including any servo spring) in upper banded storage.
    beta_rayleigh : float
        Stiffness-proportional damping coefficient: C = β_R K_beam + c_0 e₀e₀ᵀ.
    stiffness_extra0 : float
        Part of K[0, 0] that is *not* beam stiffness (servo spring k_s), excluded from
        the Rayleigh damping.
    damping_extra0 : float
        c_0 added at DOF 0 (servo damping c_s).
    iteration_factor : ndarray
        Banded Cholesky factor of S (LAPACK ``dpbtrf``, upper storage).
    lapack : str
        Provider of the banded routines that factorised S and that the pure kernel's
        steps call (``"scipy"``, :mod:`beaksense.sim.banded`).
    """

    h: float
    coeffs: AlphaCoefficients
    mass_ab: NDArray[np.float64]
    stiffness_ab: NDArray[np.float64]
    beta_rayleigh: float
    stiffness_extra0: float
    damping_extra0: float
    iteration_factor: NDArray[np.float64]
    lapack: str = "auto"
    _workspace: _Workspace | None = field(default=None, init=False, repr=False, compare=False)

    def __getstate__(self) -> dict[str, object]:
        # the workspace holds raw pointers to its own arrays: never pickled or copied
        state = dict(self.__dict__)
        state["_workspace"] = None
        return state


class _Workspace:
    """The pure kernel's fixed work arrays and the banded calls bound to them, kept with
    the operators so that repeated short runs (one sample period per call in closed loop)
    do not bind the calls again. The operators' matrices are constant once factorised.

    One run at a time uses it (``lock``); a concurrent run makes its own.
    """

    def __init__(self, ops: StepOperators) -> None:
        routines = get_lapack(ops.lapack)
        n = ops.iteration_factor.shape[1]
        self.lock = threading.Lock()
        self.X = np.empty((3, n))  # rows: q, v, a
        self.Y = np.empty((3, n))  # rows: q̃, ṽ, q + d_v v + d_a a
        self.r = np.empty(n)  # right-hand side, then (solved in place) the new acceleration
        self.update = np.empty((2, n))
        am = ops.coeffs.alpha_m
        self.stiffness_times_y = routines.bind_sbmv(ops.stiffness_ab, self.Y[2], self.r, -1.0, 1.0)
        self.mass_times_a = routines.bind_sbmv(ops.mass_ab, self.X[2], self.r, -am, 1.0)
        self.solve_r = routines.bind_solve(ops.iteration_factor, self.r)
        self.alpha_m = am

    @classmethod
    def acquire(cls, ops: StepOperators) -> _Workspace:
        """The operators' workspace, locked; a new one when it is in use or stale."""
        ws = ops._workspace
        if ws is None or ws.alpha_m != ops.coeffs.alpha_m or ws.r.size != ops.mass_ab.shape[1]:
            ws = ops._workspace = cls(ops)
        if not ws.lock.acquire(blocking=False):
            ws = cls(ops)
            ws.lock.acquire()
        return ws


def damping_banded(
    stiffness_ab: NDArray[np.float64],
    beta_rayleigh: float,
    stiffness_extra0: float,
    damping_extra0: float,
) -> NDArray[np.float64]:
    """C = β_R (K − k_extra e₀e₀ᵀ) + c_extra e₀e₀ᵀ in banded storage."""
    u = stiffness_ab.shape[0] - 1
    C = beta_rayleigh * stiffness_ab
    C[u, 0] += damping_extra0 - beta_rayleigh * stiffness_extra0
    return C


def factorise(
    mass_ab: NDArray[np.float64],
    stiffness_ab: NDArray[np.float64],
    h: float,
    coeffs: AlphaCoefficients,
    beta_rayleigh: float = 0.0,
    stiffness_extra0: float = 0.0,
    damping_extra0: float = 0.0,
    *,
    lapack: str = "auto",
) -> StepOperators:
    """Build and Cholesky-factorise S = (1−αm) M + (1−αf)(γh C + βh² K).

    ``lapack`` names the provider of the banded routines
    (:func:`beaksense.sim.banded.get_lapack`: ``scipy.linalg``'s);
    the steps of :func:`run_kernel` use the same one.
    """
    routines = get_lapack(lapack)
    C = damping_banded(stiffness_ab, beta_rayleigh, stiffness_extra0, damping_extra0)
    am, af, b, g = coeffs.alpha_m, coeffs.alpha_f, coeffs.beta, coeffs.gamma
    S = (1 - am) * mass_ab + (1 - af) * (g * h * C + b * h * h * stiffness_ab)
    factor, info = routines.cholesky(S)
    if info != 0:
        raise SimulationError(f"iteration matrix is not positive definite (dpbtrf info={info})")
    return StepOperators(
        h,
        coeffs,
        mass_ab,
        stiffness_ab,
        beta_rayleigh,
        stiffness_extra0,
        damping_extra0,
        factor,
        routines.name,
    )


def solve(ops: StepOperators, rhs: NDArray[np.float64]) -> NDArray[np.float64]:
    """S⁻¹ rhs with the stored banded Cholesky factor."""
    return get_lapack(ops.lapack).cho_solve(ops.iteration_factor, rhs)


@dataclass
class KernelInputs:
    """Per-step inputs of :func:`run_kernel` (all arrays have one row per step).

    Attributes
    ----------
    load_scale : ndarray, shape (n_steps,) or None
        Multiplier of ``load_vector`` at t_{n+1−αf} (prescribed); None when the gravity
        load depends on the state (compliant hub: computed by ``hub_gravity``).
    load_vector : ndarray, shape (n,)
        Spatial load (∫ρN: gravity per unit of −g cos θu).
    head_force : ndarray, shape (n_steps, 2)
        Extra generalised force on DOFs 0 and 1 (servo drive or prescribed-hub terms).
    hub_gravity : tuple or None
        For a free hub DOF 0: (θl [rad], g [m/s²], ∫ρx dx = ρL²/2 [kg]) so that the
        gravity load at the α point uses θu = θl + φ predicted from the last step, plus
        the geometric hub term g sin θu ∫ρ w dx.
    """

    load_scale: NDArray[np.float64] | None
    load_vector: NDArray[np.float64]
    head_force: NDArray[np.float64]
    hub_gravity: tuple[float, float, float] | None = None


@dataclass
class KernelOutputs:
    """Samples of :func:`run_kernel`.

    Attributes
    ----------
    probes : ndarray, shape (n_samples + 1, n_probes)
        ``probe_matrix @ q`` at t = 0, T_s, 2 T_s, ….
    contact_force_n : ndarray, shape (n_samples + 1,)
        λ at the last internal step of each sample [N].
    contact_fraction : ndarray, shape (n_samples + 1,)
        Fraction of the internal steps of the sample interval spent in contact.
    first_contact_time_s : float or None
        Interpolated instant the gap first closed.
    states : tuple of ndarray or None
        (q, v) at every sample when requested.
    """

    probes: NDArray[np.float64]
    contact_force_n: NDArray[np.float64]
    contact_fraction: NDArray[np.float64]
    first_contact_time_s: float | None
    states: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None


def run_kernel(
    ops: StepOperators,
    inputs: KernelInputs,
    q0: NDArray[np.float64],
    v0: NDArray[np.float64],
    a0: NDArray[np.float64],
    n_steps: int,
    substeps: int,
    probe_matrix: NDArray[np.float64],
    constraint: tuple[int, NDArray[np.float64], NDArray[np.float64], float] | None = None,
    record_states: bool = False,
    *,
    kernel: str = "auto",
    contact_compliance_m_per_n: float = 0.0,
    contact_damping_n_s_per_m: float = 0.0,
) -> KernelOutputs:
    """March ``n_steps`` generalised-α steps; sample every ``substeps`` steps.

    Parameters
    ----------
    ops : StepOperators
    inputs : KernelInputs
    q0, v0, a0 : ndarray, shape (n,)
        Initial displacement, velocity, acceleration.
    n_steps, substeps : int
        Number of internal steps (a multiple of ``substeps``) and steps per sample.
    probe_matrix : ndarray, shape (n_probes, n)
        Linear outputs (gauge moments, hub angle, …) sampled every ``substeps`` steps.
    constraint : (start, weights, surface, surface0) or None
        The unilateral gap ``q[start:start+len(weights)] @ weights − surface[n] ≥ 0`` at
        the end of step n (``surface`` has one value per step, ``surface0`` is the value
        at t = 0).
    record_states : bool
        Also return (q, v) at every sample (for energy checks).
    kernel : {"auto", "python", "compiled"}
        Step loop (see :func:`resolve_kernel`); both give the same samples to round-off.
    contact_compliance_m_per_n, contact_damping_n_s_per_m : float
        A spring-damper object (massless) of compliance C = 1/k and damping c behind the
        surface: the contact force at the end of the step is λ = −(gap + τ ġap)/C, τ = c C,
        with the damper acting only while the object is being compressed (ġap < 0: a
        damper that also held the beam back while the object recovers would release it
        indented, and the sudden spring force when it comes back sustains a limit cycle),
        solved exactly in the step: λ = −(gap* + τ ġap*)/(D + C + τ E), gap*, ġap* of the
        free prediction, D = βh² g·z and E = γh g·z the step's own compliance to λ (τ = 0
        while the object recovers). C = 0 is the rigid object (λ closes the gap).

    Raises
    ------
    SimulationError
        The beam starts inside the object, or ``kernel="compiled"`` without numba.
    """
    c_o = float(contact_compliance_m_per_n)
    if not (math.isfinite(c_o) and c_o >= 0.0 and contact_damping_n_s_per_m >= 0.0):
        raise SimulationError(
            f"object compliance {c_o} m/N and damping {contact_damping_n_s_per_m} N·s/m "
            "must be finite and >= 0"
        )
    obj = (c_o, c_o * float(contact_damping_n_s_per_m))  # (C, τ = c C)
    if resolve_kernel(kernel) == "compiled":
        return _run_compiled(
            ops,
            inputs,
            q0,
            v0,
            a0,
            n_steps,
            substeps,
            probe_matrix,
            constraint,
            record_states,
            obj,
        )
    ws = _Workspace.acquire(ops)
    try:
        return _run_python(
            ops,
            ws,
            inputs,
            q0,
            v0,
            a0,
            n_steps,
            substeps,
            probe_matrix,
            constraint,
            record_states,
            obj,
        )
    finally:
        ws.lock.release()


def _run_python(
    ops: StepOperators,
    ws: _Workspace,
    inputs: KernelInputs,
    q0: NDArray[np.float64],
    v0: NDArray[np.float64],
    a0: NDArray[np.float64],
    n_steps: int,
    substeps: int,
    probe_matrix: NDArray[np.float64],
    constraint: tuple[int, NDArray[np.float64], NDArray[np.float64], float] | None,
    record_states: bool,
    obj: tuple[float, float] = (0.0, 0.0),
) -> KernelOutputs:
    """The pure kernel of :func:`run_kernel` on the work arrays ``ws``; ``obj`` = (C, τ) of
    a compliant object."""
    routines = get_lapack(ops.lapack)
    h = ops.h
    am, af, b, g = ops.coeffs.alpha_m, ops.coeffs.alpha_f, ops.coeffs.beta, ops.coeffs.gamma
    br = ops.beta_rayleigh
    factor = ops.iteration_factor
    # predictor coefficients (see module docstring)
    c_q_v = h
    c_q_a = h * h * (0.5 - b)
    c_v_a = h * (1.0 - g)
    # q_{n+1−αf} + β_R v_{n+1−αf} = q + d_v v + d_a a  (the K-weighted combination)
    d_v = (1 - af) * h + br
    d_a = (1 - af) * c_q_a + br * (1 - af) * c_v_a
    e_a = (1 - af) * c_v_a  # v_{n+1−αf} = v + e_a a (known part)
    c_new_q = b * h * h
    c_new_v = g * h
    # DOF-0 correction: damping there is c_0, not β_R k_extra
    corr0 = ops.damping_extra0 - br * ops.stiffness_extra0
    P = np.array([[1.0, c_q_v, c_q_a], [0.0, 1.0, c_v_a], [1.0, d_v, d_a]])
    new_coef = np.array([[c_new_q], [c_new_v]])
    # fixed work arrays: the bound banded calls read and write them in place
    X, Y, r, update = ws.X, ws.Y, ws.r, ws.update
    X[0], X[1], X[2] = q0, v0, a0
    stiffness_times_y, mass_times_a, solve_r = ws.stiffness_times_y, ws.mass_times_a, ws.solve_r

    load_vec = inputs.load_vector
    # none with hub_gravity (the gravity load is then computed): not read in that case
    load_scale: list[float] = [] if inputs.load_scale is None else inputs.load_scale.tolist()
    head = inputs.head_force
    head0 = head[:, 0].tolist()
    head1 = head[:, 1].tolist()
    hub = inputs.hub_gravity

    n_samples = n_steps // substeps
    probes = np.empty((n_samples + 1, probe_matrix.shape[0]))
    force = np.zeros(n_samples + 1)
    frac = np.zeros(n_samples + 1)
    probes[0] = probe_matrix @ q0
    states: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
    if record_states:
        states = (np.empty((n_samples + 1, q0.size)), np.empty((n_samples + 1, q0.size)))
        states[0][0], states[1][0] = q0, v0

    if constraint is not None:
        c_start, c_w, c_surface, _ = constraint
        surf = np.asarray(c_surface, dtype=float).tolist()
        c_stop = c_start + c_w.size
        c_w = np.ascontiguousarray(c_w, dtype=float)
        gvec = np.zeros(q0.size)
        gvec[c_start:c_stop] = c_w
        z = routines.cho_solve(factor, gvec)
        gz = float(z[c_start:c_stop] @ c_w)
        obj_c, obj_tau = obj
        compliant = obj_c > 0.0
        # λ at t_{n+1}: −(gap + τ ġap)/C (spring and damper), or closing the gap (rigid)
        lam_scale = -1.0 / (c_new_q * gz + obj_c + obj_tau * c_new_v * gz)
        lam_scale_spring = -1.0 / (c_new_q * gz + obj_c)
        z_block = np.outer(new_coef[:, 0], z)
        gap_prev = _initial_gap(q0, constraint, compliant)
        gap_dot = X[0, c_start:c_stop].dot  # g·q on a fixed view of the constrained DOFs
        rate_dot = X[1, c_start:c_stop].dot  # g·v
        surf_prev = float(constraint[3])
    first_contact: float | None = None
    lam = 0.0
    in_contact_steps = 0
    sample = 0
    if hub is not None:
        # implicit gravity on a free hub: a = base + c y_m + d y_0, with
        # c = −g cos θu(φ_α) (load ∫ρN) and d = g sin θu(φ_α) W_α (hub row), solved by
        # a scalar fixed point per step (two back-solves precomputed here)
        theta_l, grav, first_moment = hub
        e0 = np.zeros(q0.size)
        e0[0] = 1.0
        Ygrav = routines.cho_solve(factor, np.vstack([load_vec, e0]))  # rows: S⁻¹m, S⁻¹e₀
        ym0, y00 = float(Ygrav[0, 0]), float(Ygrav[1, 0])
        load_dot = load_vec.dot
        mym, my0 = float(load_dot(Ygrav[0])), float(load_dot(Ygrav[1]))
        mq, mv, ma = float(load_dot(q0)), float(load_dot(v0)), float(load_dot(a0))
        w_prev = mq - first_moment * float(q0[0])
        th0 = theta_l + float(q0[0])
        c_g, d_g = -grav * math.cos(th0), grav * math.sin(th0) * w_prev
    gdot = np.empty(2)
    countdown = substeps
    for n in range(n_steps):
        np.matmul(P, X, out=Y)
        if hub is None:
            np.multiply(load_vec, load_scale[n], out=r)
        else:
            r.fill(0.0)
        stiffness_times_y()  # r −= K Y[2]
        r[0] += head0[n] - corr0 * (X[1, 0] + e_a * X[2, 0])
        r[1] += head1[n]
        if am != 0.0:
            mass_times_a()  # r −= αm M a
        solve_r()  # r = S⁻¹ r: the new acceleration (before gravity and contact terms)
        if hub is not None:
            phi_n = X[0, 0]
            y_phi = Y[0, 0]
            base0 = float(r[0])
            m_base = float(load_dot(r))
            # m·q̃ from the tracked projections m·q, m·v, m·a of the state
            mq_pred = mq + c_q_v * mv + c_q_a * ma + c_new_q * m_base
            for _ in range(2):
                phi1 = y_phi + c_new_q * (base0 + c_g * ym0 + d_g * y00)
                w1 = mq_pred + c_new_q * (c_g * mym + d_g * my0) - first_moment * phi1
                th = theta_l + (1 - af) * phi1 + af * phi_n
                c_g = -grav * math.cos(th)
                d_g = grav * math.sin(th) * ((1 - af) * w1 + af * w_prev)
            gdot[0], gdot[1] = c_g, d_g
            r += gdot @ Ygrav
            ma_new = m_base + c_g * mym + d_g * my0
            mq = mq + c_q_v * mv + c_q_a * ma + c_new_q * ma_new
            mv = mv + c_v_a * ma + c_new_v * ma_new
            ma = ma_new
            w_prev = mq - first_moment * (y_phi + c_new_q * (base0 + c_g * ym0 + d_g * y00))
        np.multiply(new_coef, r, out=update)
        np.add(Y[:2], update, out=X[:2])
        X[2] = r
        lam = 0.0
        if constraint is not None:
            gap = float(gap_dot(c_w)) - surf[n]
            push = gap
            scale = lam_scale
            if compliant:
                rate = float(rate_dot(c_w)) - (surf[n] - surf_prev) / h
                if rate < 0.0:  # the damper acts while the object is being compressed
                    push += obj_tau * rate
                else:
                    scale = lam_scale_spring
            surf_prev = surf[n]
            if push < 0.0:
                lam = push * scale
                X[:2] += lam * z_block
                X[2] += lam * z
                if hub is not None:
                    mq, mv, ma = (float(load_dot(X[i])) for i in range(3))
                    w_prev = mq - first_moment * float(X[0, 0])
                in_contact_steps += 1
                if first_contact is None:
                    t_n = n * h
                    frac_step = gap_prev / (gap_prev - gap) if gap_prev > gap else 1.0
                    first_contact = t_n + h * min(max(frac_step, 0.0), 1.0)
                gap_prev = 0.0
            else:
                gap_prev = gap
        countdown -= 1
        if countdown == 0:
            countdown = substeps
            sample += 1
            probes[sample] = probe_matrix @ X[0]
            force[sample] = lam
            frac[sample] = in_contact_steps / substeps
            in_contact_steps = 0
            if states is not None:
                states[0][sample], states[1][sample] = X[0], X[1]
    return KernelOutputs(probes, force, frac, first_contact, states)


def _initial_gap(
    q0: NDArray[np.float64],
    constraint: tuple[int, NDArray[np.float64], NDArray[np.float64], float],
    compliant: bool = False,
) -> float:
    """g·q0 − s(0), refused when negative (the beam would start inside the object); a
    compliant object may start indented (then 0)."""
    c_start, c_w, _, c_surface0 = constraint
    gap = float(q0[c_start : c_start + c_w.size] @ c_w) - c_surface0
    if compliant or gap > -1e-12:  # (a round-off inside the object is no error)
        return gap if gap > 0.0 else 0.0
    if gap < 0:
        raise SimulationError(
            f"the beam starts {-gap * 1e3:.3g} mm inside the object (initial gap < 0)"
        )
    return gap


def _run_compiled(
    ops: StepOperators,
    inputs: KernelInputs,
    q0: NDArray[np.float64],
    v0: NDArray[np.float64],
    a0: NDArray[np.float64],
    n_steps: int,
    substeps: int,
    probe_matrix: NDArray[np.float64],
    constraint: tuple[int, NDArray[np.float64], NDArray[np.float64], float] | None,
    record_states: bool,
    obj: tuple[float, float] = (0.0, 0.0),
) -> KernelOutputs:
    """:func:`run_kernel` through :mod:`beaksense.sim.compiled_kernel`."""
    march = compiled_march()
    c = ops.coeffs
    corr0 = ops.damping_extra0 - ops.beta_rayleigh * ops.stiffness_extra0
    scheme = (ops.h, c.alpha_m, c.alpha_f, c.beta, c.gamma, ops.beta_rayleigh, corr0)
    gap0 = 0.0 if constraint is None else _initial_gap(q0, constraint, obj[0] > 0.0)
    probes, force, frac, first, states = march(
        scheme,
        ops.stiffness_ab,
        ops.mass_ab,
        ops.iteration_factor,
        inputs.load_vector,
        inputs.load_scale,
        inputs.head_force,
        q0,
        v0,
        a0,
        n_steps,
        substeps,
        probe_matrix,
        constraint,
        gap0,
        inputs.hub_gravity,
        record_states,
        obj,
    )
    return KernelOutputs(probes, force, frac, first, states)


__all__ = [
    "COMPILED_BREAK_EVEN_DOF_STEPS",
    "KERNELS",
    "AlphaCoefficients",
    "IntegratorParams",
    "KernelInputs",
    "KernelOutputs",
    "StepOperators",
    "amplification_matrix",
    "choose_step",
    "damping_banded",
    "factorise",
    "kernel_for_one_run",
    "relative_period_error",
    "resolve_kernel",
    "run_kernel",
    "solve",
]
