"""Simulator time stepping against independent references.

* generalised-α period error vs the trapezoidal rule's closed form 2/h·atan(ωh/2);
* energy: damping off, no contact, 5 s of free vibration, drift < 0.1 %;
* free motion with a prescribed hub vs an independent modal superposition (cantilever
  modes from the closed form, integrated with ``solve_ivp``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from beaksense.errors import SimulationError
from beaksense.sim.fem import banded_matvec
from beaksense.sim.integrator import IntegratorParams, choose_step, relative_period_error
from beaksense.sim.scenarios import simulate_free_motion
from beaksense.sim.servo import ServoParams, Trajectory
from beaksense.sim.simulator import BeakModel, DampingParams, SimulationParams


@pytest.mark.parametrize("omega_h", [0.05, 0.2, 0.6, 1.5])
def test_trapezoidal_period_error_closed_form(omega_h):
    # the trapezoidal rule's discrete frequency is Ω̄ = (2/h) atan(ωh/2)
    exact = omega_h / (2.0 * math.atan(omega_h / 2.0)) - 1.0
    assert relative_period_error(omega_h, 1.0) == pytest.approx(exact, rel=1e-9)


def test_generalised_alpha_is_second_order():
    e1 = relative_period_error(0.02, 0.8)
    e2 = relative_period_error(0.01, 0.8)
    assert math.log2(e1 / e2) == pytest.approx(2.0, abs=0.02)


def test_too_coarse_step_is_a_clear_error(cfg):
    params = SimulationParams(integrator=IntegratorParams(max_step_s=2.5e-3))
    with pytest.raises(SimulationError, match="too coarse"):
        BeakModel(cfg, params)
    with pytest.raises(ValueError, match=r"max_step_s <= "):
        choose_step(0.005, 427.0, IntegratorParams(max_step_s=5e-3))


def test_default_step_meets_the_tolerance(cfg):
    model = BeakModel(cfg)
    w2 = (4.694091 / cfg.length_m) ** 2 * math.sqrt(
        cfg.flexural_rigidity_nm2 / cfg.linear_density_kg_m
    )
    assert relative_period_error(w2 * model.step_s, 0.8) <= 0.005
    assert model.step_s * model.substeps == pytest.approx(cfg.estimator.sample_period_s)


@pytest.mark.parametrize(
    ("rigid", "theta_l"), [(True, 0.0), (True, 0.6), (False, 0.0), (False, 0.6)]
)
def test_energy_is_conserved_without_damping(cfg, rigid, theta_l):
    """Damping off (structural, servo and numerical), no contact, 5 s of free vibration."""
    params = SimulationParams(
        servo=ServoParams(rigid=rigid, damping_nms_rad=0.0),
        damping=DampingParams(ratio=0.0),
        integrator=IntegratorParams(spectral_radius=1.0),
    )
    model = BeakModel(cfg, params)
    q_eq = model.static_state(0.0, theta_l, 0.0)
    if rigid:  # release the beam from its static shape at another attitude
        q0 = 3.0 * model.static_state(0.0, theta_l + 1.2, 0.0)
    else:  # release the hub from a motor angle 0.05 rad away
        q0 = model.static_state(0.05, theta_l, 0.0)
    run = model.run(
        Trajectory.hold(0.0),
        theta_l,
        5.0,
        initial_state=(q0, np.zeros(model.n)),
        record_states=True,
        reference_rad=0.0,
    )
    qs, vs = run.states
    energy = np.array(
        [model.mechanical_energy(qs[i], vs[i], 0.0, theta_l, 0.0) for i in range(0, len(qs), 4)]
    )
    e_eq = model.mechanical_energy(q_eq, np.zeros(model.n), 0.0, theta_l, 0.0)
    vibration = energy[0] - e_eq
    assert vibration > 0
    # it is a vibration: kinetic energy takes a large share of it at some samples
    kinetic = [0.5 * vs[i] @ banded_matvec(model.M_ab, vs[i]) for i in range(0, 200)]
    assert max(kinetic) > 0.3 * vibration
    assert np.max(np.abs(energy - energy[0])) / vibration < 1e-3


def cantilever_modes(cfg, count):
    """Closed-form mass-normalised cantilever modes: ω_j, P_j = ∫ρxφ_j, G_j = ∫ρφ_j."""
    L, rho = cfg.length_m, cfg.linear_density_kg_m
    roots = [
        brentq(lambda u: 1 + math.cos(u) * math.cosh(u), (k + 0.3) * math.pi, (k + 0.7) * math.pi)
        for k in range(count)
    ]
    scale = math.sqrt(cfg.flexural_rigidity_nm2 / rho)
    omegas, P, G = [], [], []
    for r in roots:
        beta = r / L
        sigma = (math.cosh(r) + math.cos(r)) / (math.sinh(r) + math.sin(r))

        def phi(x, beta=beta, sigma=sigma):
            bx = beta * x
            return (math.cosh(bx) - math.cos(bx) - sigma * (math.sinh(bx) - math.sin(bx))) / (
                math.sqrt(rho * L)
            )

        omegas.append(beta**2 * scale)
        P.append(rho * quad(lambda x, f=phi: x * f(x), 0, L, limit=200)[0])
        G.append(rho * quad(phi, 0, L, limit=200)[0])
    return np.array(omegas), np.array(P), np.array(G)


def test_free_motion_matches_modal_superposition(cfg):
    """Prescribed hub motion: Γ1(t) = −ρL³θ̈/3 − ρgL²cosθ/2 − Σ P_j q̈_j (6 modes)."""
    params = SimulationParams(servo=ServoParams(rigid=True))
    theta_l = 0.3
    result = simulate_free_motion(
        cfg,
        math.radians(25),
        0.0,
        peak_rate_rad_s=2.0,
        ramp_rad=None,
        theta_l_rad=theta_l,
        params=params,
    )
    rec = result.recording
    traj = Trajectory.move(math.radians(25), 0.0, 0.1, 2.0)
    w, P, G = cantilever_modes(cfg, 6)
    zeta = params.damping.rayleigh_beta_s(cfg) * w / 2  # stiffness-proportional damping
    rho, L, g = cfg.linear_density_kg_m, cfg.length_m, cfg.environment.gravity_m_s2

    def rhs(t, y):
        th, _, thdd = (a.item() for a in traj.evaluate(t))
        q, qd = y[:6], y[6:]
        return np.concatenate(
            [qd, -P * thdd - G * g * math.cos(theta_l + th) - 2 * zeta * w * qd - w**2 * q]
        )

    th0 = float(traj.evaluate(0.0)[0])
    y0 = np.concatenate([-G * g * math.cos(theta_l + th0) / w**2, np.zeros(6)])
    sol = solve_ivp(rhs, (0, rec.t[-1]), y0, t_eval=rec.t, rtol=1e-10, atol=1e-14, max_step=1e-3)
    th, _, thdd = traj.evaluate(rec.t)
    q, qd = sol.y[:6], sol.y[6:]
    qdd = (
        -P[:, None] * thdd
        - G[:, None] * g * np.cos(theta_l + th)
        - (2 * zeta * w)[:, None] * qd
        - (w**2)[:, None] * q
    )
    gamma1 = -rho * L**3 / 3 * thdd - rho * g * np.cos(theta_l + th) * L**2 / 2 - P @ qdd
    dynamic = np.max(np.abs(gamma1 - gamma1[0]))
    assert dynamic > 1e-3  # a real dynamic load, not just gravity
    assert np.max(np.abs(rec.gamma1 - gamma1)) < 0.02 * dynamic
