"""The beak simulator: FE beam + servo-driven hub + rigid point contact.

Model (see :mod:`beaksense.sim.fem` for the coordinates)
--------------------------------------------------------
DOFs are the Hermite nodal values of v = x φ + w with v(0) = 0 (the hub axis is fixed)
and v'(0) = φ, the hub angle. Equations of motion (small deflection, paper hypotheses):

* inertia: ½ J_hub φ̇² + ½ ∫ρ v̇²  → consistent mass M (+ J_hub on the φ DOF); this
  contains the rotating-frame loads of the hub acceleration (the −ρ x φ̈ load on w);
* bending: ½ ∫EI v''² → K;
* gravity: potential ∫ρ g (x sin θu + w cos θu) dx with θu = θl + φ the absolute attitude
  → load −g cos θu ∫ρN dx on every DOF (the component across the beam) plus the small
  geometric term g sin θu ∫ρw dx on φ;
* servo: compliant, k_s (θ_cmd − φ) + c_s (θ̇_cmd − φ̇) on φ, or rigid, φ = θ_cmd
  (eliminated, its inertial/elastic coupling moved to the right-hand side);
* damping: Rayleigh, stiffness-proportional C = β_R K_beam with β_R = 2ζ/ω_ref (default
  ζ = 1 % at the first free-cantilever frequency ω_ref — the value the estimator's
  free-motion model assumes — which gives 1.7 % (λ = 0.3) to 6.3 % (λ = 0.78) on the
  first contact mode); ζ = 0 turns it off. Mass-proportional damping is left out on
  purpose: on v̇ it would brake the rigid rotation of the hub, on the relative velocity ẇ
  it would fill the hub row of C.

Dropped terms (documented reasons): the centrifugal load of the rotating frame is axial
(tension ρ φ̇² (L² − x²)/2) plus a transverse −ρ φ̇² w; for in-plane bending their net
effect on the first mode is ω² → ω² + 0.19 φ̇² (Southwell coefficient 1.19 − 1). At twice
the nominal closing speed (φ̇ ≈ 2 rad/s, ω1 = 68 rad/s) that shifts ω1 by 1.6e-4 % of
its value and the moments by less; Coriolis acts axially on transverse motion and the beam
has no axial DOF (inextensible). Both are second order in the small quantities of the
paper's hypotheses 1 and 3.

Contact: a rigid object fixed in space at distance x_c from the hub axis. In the v
coordinates its surface is a constant s (the linearised transverse position of the object
point, x_c × its angle), and the unilateral constraint is v(x_c) = N(x_c)·u ≥ s with the
shape functions of the element that contains x_c (any x_c in (0, L], not only nodes).
The object is placed from the motor angle θ_c at which the *statically* sagged beam would
just touch it, so a rigid-servo push of Δθ past θ_c gives F = 3 EI Δθ / x_c² in statics.

Numerics: v is taken relative to a reference rotation φ_ref (the final command), so the
unknowns stay small and round-off does not grow with the opening angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.model.modes import free_cantilever_frequencies
from beaksense.sim.banded import get_lapack
from beaksense.sim.fem import BeamMesh, banded_matvec, build_mesh, to_banded
from beaksense.sim.integrator import (
    AlphaCoefficients,
    IntegratorParams,
    KernelInputs,
    choose_step,
    damping_banded,
    factorise,
    run_kernel,
)
from beaksense.sim.sensors import SensorModel
from beaksense.sim.servo import ServoParams, Trajectory


@dataclass(frozen=True)
class DampingParams:
    """Structural damping (Rayleigh, stiffness-proportional).

    Attributes
    ----------
    ratio : float
        Damping ratio ζ at the reference frequency (default 0.01; 0 = undamped).
    reference_frequency_rad_s : float or None
        ω_ref [rad/s]; None (default) = the first free-cantilever frequency of the beam.
    """

    ratio: float = 0.01
    reference_frequency_rad_s: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.ratio) and 0.0 <= self.ratio < 1.0):
            raise SimulationError(f"DampingParams.ratio = {self.ratio} must lie in [0, 1)")
        w = self.reference_frequency_rad_s
        if w is not None and not (math.isfinite(w) and w > 0):
            raise SimulationError(f"DampingParams.reference_frequency_rad_s = {w} must be > 0")

    def rayleigh_beta_s(self, cfg: SensorConfig) -> float:
        """β_R = 2ζ/ω_ref [s], so that ζ(ω) = β_R ω / 2."""
        w = self.reference_frequency_rad_s
        if w is None:
            w = float(free_cantilever_frequencies(cfg, 1)[0])
        return 2.0 * self.ratio / w


@dataclass(frozen=True)
class SimulationParams:
    """Everything about a simulation that is not the sensor configuration.

    Attributes
    ----------
    n_elements : int
        Hermite elements along the beam (default 120, as the paper's Adams model; ≥ 4).
    servo : ServoParams
    damping : DampingParams
    integrator : IntegratorParams
    sensors : SensorModel
        Noise, offsets and quantisation of the logged signals (all off by default).
    """

    n_elements: int = 120
    servo: ServoParams = field(default_factory=ServoParams)
    damping: DampingParams = field(default_factory=DampingParams)
    integrator: IntegratorParams = field(default_factory=IntegratorParams)
    sensors: SensorModel = field(default_factory=SensorModel)


@dataclass(frozen=True)
class Obstacle:
    """A rigid object under the beam.

    Attributes
    ----------
    contact_point_m : float
        x_c in (0, L] [m].
    contact_angle_rad : float
        Motor-side opening angle θ_c at which the statically sagged beam touches it.
    """

    contact_point_m: float
    contact_angle_rad: float


@dataclass
class RawSimulation:
    """Noise-free samples of one run, every sample period.

    Attributes
    ----------
    t_s : ndarray
        Sample times [s].
    gamma1_nm, gamma2_nm : ndarray
        FE bending moments at x1 and x2 [N·m].
    theta_motor_rad, theta_hub_rad : ndarray
        Motor-side (commanded) and hub opening angles [rad].
    theta_l_rad : float
        Lower-mandible attitude [rad].
    tip_deflection_m : ndarray
        w(L) [m] from the rotating rigid line.
    contact_force_n : ndarray
        Contact force at the sample [N] (0 without contact).
    contact_fraction : ndarray
        Fraction of the internal steps of the preceding sample interval in contact.
    first_contact_time_s : float or None
    step_s : float
        Internal step [s].
    states : tuple or None
        (q, v) at the samples, relative coordinates, when requested.
    """

    t_s: NDArray[np.float64]
    gamma1_nm: NDArray[np.float64]
    gamma2_nm: NDArray[np.float64]
    theta_motor_rad: NDArray[np.float64]
    theta_hub_rad: NDArray[np.float64]
    theta_l_rad: float
    tip_deflection_m: NDArray[np.float64]
    contact_force_n: NDArray[np.float64]
    contact_fraction: NDArray[np.float64]
    first_contact_time_s: float | None
    step_s: float
    reference_rad: float
    states: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None


class BeakModel:
    """Assembled FE model of one beak for one set of simulation parameters.

    Parameters
    ----------
    cfg : SensorConfig
        Beam, gauges, sample period and gravity.
    params : SimulationParams
    """

    def __init__(self, cfg: SensorConfig, params: SimulationParams | None = None) -> None:
        self.cfg = cfg
        self.params = params or SimulationParams()
        p = self.params
        self.mesh: BeamMesh = build_mesh(
            p.n_elements, cfg.length_m, cfg.flexural_rigidity_nm2, cfg.linear_density_kg_m
        )
        self.rigid = p.servo.rigid
        first = 2 if self.rigid else 1
        self.free = np.arange(first, self.mesh.n_dofs)
        self.n = self.free.size
        K = self.mesh.stiffness[np.ix_(self.free, self.free)].copy()
        M = self.mesh.mass[np.ix_(self.free, self.free)].copy()
        self.k_extra0 = 0.0
        self.c_extra0 = 0.0
        if not self.rigid:
            K[0, 0] += p.servo.stiffness_nm_rad
            M[0, 0] += p.servo.hub_inertia_kg_m2
            self.k_extra0 = p.servo.stiffness_nm_rad
            self.c_extra0 = p.servo.damping_nms_rad
        self.K_ab = to_banded(K)
        self.M_ab = to_banded(M)
        self.rho_unit_load = cfg.linear_density_kg_m * self.mesh.unit_load  # ∫ρN dx (full)
        self.load = self.rho_unit_load[self.free].copy()
        self.first_moment_kg = cfg.linear_density_kg_m * cfg.length_m**2 / 2.0  # ∫ρx dx
        self.beta_rayleigh = p.damping.rayleigh_beta_s(cfg)
        # coupling of the prescribed hub DOF (full index 1) in the rigid case
        self.k_phi = self.mesh.stiffness[self.free, 1]
        self.m_phi = self.mesh.mass[self.free, 1]
        self.coeffs = AlphaCoefficients.from_spectral_radius(p.integrator.spectral_radius)
        omega_max = float(free_cantilever_frequencies(cfg, p.integrator.resolved_modes)[-1])
        self.step_s, self.substeps = choose_step(
            cfg.estimator.sample_period_s, omega_max, p.integrator
        )
        self.ops = factorise(
            self.M_ab,
            self.K_ab,
            self.step_s,
            self.coeffs,
            self.beta_rayleigh,
            self.k_extra0,
            self.c_extra0,
            lapack=p.integrator.lapack,
        )
        self.gravity = cfg.environment.gravity_m_s2

    # --- helpers ---------------------------------------------------------------------
    def split_row(self, row_full: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
        """(row on the free DOFs, weight of the prescribed hub angle) of a full-DOF row."""
        return row_full[self.free].copy(), (float(row_full[1]) if self.rigid else 0.0)

    def full_vector(self, q: NDArray[np.float64], phi_rel: float) -> NDArray[np.float64]:
        """All 2(N+1) DOFs from the free ones (and the prescribed hub angle if rigid)."""
        u = np.zeros(self.mesh.n_dofs)
        u[self.free] = q
        if self.rigid:
            u[1] = phi_rel
        return u

    def static_state(
        self, theta_cmd_rad: float, theta_l_rad: float, reference_rad: float
    ) -> NDArray[np.float64]:
        """Free-DOF equilibrium under gravity with the motor at ``theta_cmd_rad`` (no contact)."""
        phi_cmd = theta_cmd_rad - reference_rad
        g = self.gravity
        solveh_banded = get_lapack(self.ops.lapack).solveh
        if self.rigid:
            rhs = -g * math.cos(theta_l_rad + theta_cmd_rad) * self.load - self.k_phi * phi_cmd
            return solveh_banded(self.K_ab, rhs)
        ks = self.params.servo.stiffness_nm_rad
        q = np.zeros(self.n)
        for _ in range(50):
            th = theta_l_rad + reference_rad + q[0]
            rhs = -g * math.cos(th) * self.load
            w_int = float(self.load @ q) - self.first_moment_kg * q[0]
            rhs[0] += ks * phi_cmd + g * math.sin(th) * w_int
            q_new = solveh_banded(self.K_ab, rhs)
            if np.max(np.abs(q_new - q)) <= 1e-15 + 1e-13 * np.max(np.abs(q_new)):
                return q_new
            q = q_new
        return q

    def constraint(self, x_m: float) -> tuple[int, NDArray[np.float64], float]:
        """(first free index, weights, weight of the prescribed hub angle) for v(x)."""
        row = self.mesh.displacement_row(x_m)
        row_free, w_phi = self.split_row(row)
        nz = np.nonzero(row_free)[0]
        start = int(nz[0]) if nz.size else 0
        stop = int(nz[-1]) + 1 if nz.size else 1
        return start, row_free[start:stop].copy(), w_phi

    def mechanical_energy(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        theta_cmd_rad: float,
        theta_l_rad: float,
        reference_rad: float,
    ) -> float:
        """Kinetic + strain + servo-spring + gravity energy [J] at a state (hub at rest if rigid).

        For the rigid servo the hub is taken at rest at ``theta_cmd_rad``.
        """

        phi_rel = theta_cmd_rad - reference_rad if self.rigid else float(q[0])
        kinetic = 0.5 * float(v @ banded_matvec(self.M_ab, v))
        strain = 0.5 * float(q @ banded_matvec(self.K_ab, q))  # includes ½ k_s φ²
        servo = 0.0
        if not self.rigid:
            ks = self.params.servo.stiffness_nm_rad
            phi_cmd = theta_cmd_rad - reference_rad
            servo = -ks * phi_cmd * phi_rel + 0.5 * ks * phi_cmd**2
        else:
            # strain of the prescribed coupling: ½ uᵀK u with u_full, minus the free part
            u = self.full_vector(q, phi_rel)
            strain = 0.5 * float(u @ self.mesh.stiffness @ u)
        u = self.full_vector(q, phi_rel)
        th = theta_l_rad + reference_rad + phi_rel
        w_int = float(self.rho_unit_load @ u) - self.first_moment_kg * phi_rel
        gravity = self.gravity * (self.first_moment_kg * math.sin(th) + math.cos(th) * w_int)
        return kinetic + strain + servo + gravity

    # --- the run ---------------------------------------------------------------------
    def run(
        self,
        trajectory: Trajectory,
        theta_l_rad: float,
        duration_s: float,
        obstacle: Obstacle | None = None,
        record_states: bool = False,
        initial_state: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
        reference_rad: float | None = None,
    ) -> RawSimulation:
        """Simulate ``duration_s`` seconds from static equilibrium at the initial command.

        Parameters
        ----------
        trajectory : Trajectory
            Commanded (motor-side) opening angle θ_cmd(t).
        theta_l_rad : float
            Lower-mandible attitude θl (constant) [rad].
        duration_s : float
            Simulated time [s]; rounded up to whole sample periods.
        obstacle : Obstacle or None
            The rigid object, or None for free motion.
        record_states : bool
            Keep (q, v) at every sample.
        initial_state : (q, v) or None
            Start from this state (relative coordinates) instead of static equilibrium.
        reference_rad : float or None
            φ_ref; default the final command.

        Raises
        ------
        SimulationError
            Non-positive duration, x_c outside (0, L], or the beam starting inside the
            object.
        """
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise SimulationError(f"duration {duration_s} s must be > 0")
        cfg = self.cfg
        Ts = cfg.estimator.sample_period_s
        h, k = self.step_s, self.substeps
        n_samples = max(1, math.ceil(duration_s / Ts - 1e-9))
        n_steps = n_samples * k
        ref = trajectory.final_rad if reference_rad is None else reference_rad
        am, af = self.coeffs.alpha_m, self.coeffs.alpha_f
        t_steps = np.arange(n_steps + 1) * h
        th, thd, thdd = trajectory.evaluate(t_steps)
        th_rel = th - ref

        def alpha_avg(x: NDArray[np.float64], a: float) -> NDArray[np.float64]:
            return (1 - a) * x[1:] + a * x[:-1]

        g = self.gravity
        head = np.zeros((n_steps, 2))
        if self.rigid:
            grav = -g * np.cos(theta_l_rad + th)
            load_scale = alpha_avg(grav, af)
            br = self.beta_rayleigh
            head[:, 0] = -(
                self.m_phi[0] * alpha_avg(thdd, am)
                + self.k_phi[0] * (alpha_avg(th_rel, af) + br * alpha_avg(thd, af))
            )
            head[:, 1] = -(
                self.m_phi[1] * alpha_avg(thdd, am)
                + self.k_phi[1] * (alpha_avg(th_rel, af) + br * alpha_avg(thd, af))
            )
            hub = None
        else:
            ks, cs = self.params.servo.stiffness_nm_rad, self.params.servo.damping_nms_rad
            head[:, 0] = ks * alpha_avg(th_rel, af) + cs * alpha_avg(thd, af)
            load_scale = None
            hub = (theta_l_rad + ref, g, self.first_moment_kg)
        inputs = KernelInputs(load_scale, self.load, head, hub)

        if initial_state is None:
            q0 = self.static_state(float(th[0]), theta_l_rad, ref)
            v0 = np.zeros(self.n)
            if self.rigid:
                # the prescribed hub rate moves every node rigidly
                v0 = float(thd[0]) * self.mesh.rigid_rotation()[self.free]
        else:
            q0, v0 = (np.asarray(a, dtype=float).copy() for a in initial_state)
        a0 = self._initial_acceleration(
            q0, v0, float(th_rel[0]), float(thd[0]), float(thdd[0]), theta_l_rad, ref
        )

        # probes: Γ1, Γ2, v(L), hub angle
        rows = [
            self.mesh.moment_row(cfg.gauges.x1_m),
            self.mesh.moment_row(cfg.gauges.x2_m),
            self.mesh.displacement_row(cfg.length_m),
        ]
        split = [self.split_row(r) for r in rows]
        hub_row = np.zeros(self.n)
        if not self.rigid:
            hub_row[0] = 1.0
        probe = np.vstack([s[0] for s in split] + [hub_row])
        probe_phi = np.array([s[1] for s in split] + [1.0 if self.rigid else 0.0])

        constraint = None
        if obstacle is not None:
            xc = obstacle.contact_point_m
            if not (0.0 < xc <= cfg.length_m) or not math.isfinite(xc):
                raise SimulationError(
                    f"contact point x_c = {xc} m must lie in (0, L = {cfg.length_m}] m"
                )
            start, weights, w_phi = self.constraint(xc)
            q_c = self.static_state(obstacle.contact_angle_rad, theta_l_rad, ref)
            phi_c = obstacle.contact_angle_rad - ref
            surface = float(q_c[start : start + weights.size] @ weights) + w_phi * phi_c
            surf_steps = surface - w_phi * th_rel[1:]
            constraint = (start, weights, surf_steps, surface - w_phi * float(th_rel[0]))

        out = run_kernel(
            self.ops,
            inputs,
            q0,
            v0,
            a0,
            n_steps,
            k,
            probe,
            constraint,
            record_states,
            kernel=self.params.integrator.kernel,
        )
        idx = np.arange(n_samples + 1) * k
        phi_samples = th_rel[idx]
        probes = out.probes + np.outer(phi_samples if self.rigid else 0.0 * phi_samples, probe_phi)
        hub_rel = probes[:, 3]
        tip = probes[:, 2] - cfg.length_m * hub_rel
        return RawSimulation(
            t_s=cast("NDArray[np.float64]", idx * h),
            gamma1_nm=probes[:, 0],
            gamma2_nm=probes[:, 1],
            theta_motor_rad=th[idx],
            theta_hub_rad=hub_rel + ref,
            theta_l_rad=float(theta_l_rad),
            tip_deflection_m=tip,
            contact_force_n=out.contact_force_n,
            contact_fraction=out.contact_fraction,
            first_contact_time_s=out.first_contact_time_s,
            step_s=h,
            reference_rad=ref,
            states=out.states,
        )

    def _initial_acceleration(
        self,
        q0: NDArray[np.float64],
        v0: NDArray[np.float64],
        phi_rel: float,
        phi_rate: float,
        phi_acc: float,
        theta_l_rad: float,
        ref: float,
    ) -> NDArray[np.float64]:
        """a0 = M⁻¹ (f − C v0 − K q0) at t = 0."""

        g = self.gravity
        C_ab = damping_banded(self.K_ab, self.beta_rayleigh, self.k_extra0, self.c_extra0)
        r = -banded_matvec(self.K_ab, q0) - banded_matvec(C_ab, v0)
        if self.rigid:
            r += -g * math.cos(theta_l_rad + ref + phi_rel) * self.load
            r -= self.m_phi * phi_acc + self.k_phi * (phi_rel + self.beta_rayleigh * phi_rate)
        else:
            th = theta_l_rad + ref + float(q0[0])
            r += -g * math.cos(th) * self.load
            w_int = float(self.load @ q0) - self.first_moment_kg * float(q0[0])
            ks, cs = self.params.servo.stiffness_nm_rad, self.params.servo.damping_nms_rad
            r[0] += ks * phi_rel + cs * phi_rate + g * math.sin(th) * w_int
        return get_lapack(self.ops.lapack).solveh(self.M_ab, r)


__all__ = [
    "BeakModel",
    "DampingParams",
    "Obstacle",
    "RawSimulation",
    "SimulationParams",
]
