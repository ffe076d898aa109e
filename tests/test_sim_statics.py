"""Held contact, transient gone: simulated moments and force against eqs. 5–8.

References: ``beaksense.model.statics.gauge_moments`` (eq. 8) with the simulated contact
force, and ``static_contact_from_deflection`` (eqs. 5 and 7) for the force itself given
the geometry of the push (rigid servo): the object sits where the gravity-sagged beam
touched it at the contact angle, w_g(x_c) = −K (x_c⁴ − 4Lx_c³ + 6L²x_c²)/24, so at the
end the contact point is y_c = x_c Δθ + w_g(x_c) above the rigid line.
"""

from __future__ import annotations

import math

import pytest
from scipy.integrate import quad

from beaksense.model.statics import (
    gauge_moments,
    static_contact,
    static_contact_from_deflection,
)
from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import DampingParams, SimulationParams

PUSH = math.radians(3.0)
# x_c = 150 mm is node 60 of 120; 201.3 mm lies inside element 80
POINTS = (0.150, 0.2013)
ATTITUDES = (0.0, math.radians(45.0), math.radians(-45.0))
# heavier damping so that the contact vibration is gone at the end of the hold
DAMPED = DampingParams(ratio=0.05)
SLOW = GraspManoeuvre(closing_rate_rad_s=0.5, hold_s=1.0)


@pytest.mark.parametrize("x_c", POINTS)
@pytest.mark.parametrize("attitude", ATTITUDES)
def test_rigid_servo_statics(cfg, x_c, attitude):
    params = SimulationParams(servo=ServoParams(rigid=True), damping=DAMPED)
    res = simulate_grasp(cfg, x_c, PUSH, attitude_rad=attitude, params=params, manoeuvre=SLOW)
    rec = res.recording
    force = res.final_force_n
    theta_u_final = float(rec.theta_u[-1])
    g1, g2 = gauge_moments(cfg, x_c, force, theta_u_final)
    assert rec.gamma1[-1] == pytest.approx(g1, rel=5e-3)
    assert rec.gamma2[-1] == pytest.approx(g2, rel=5e-3)
    # the force itself, from the push geometry and eqs. 5 and 7
    K = cfg.gravity_stiffness(attitude)
    L = cfg.length_m
    sag = -K * (x_c**4 - 4 * L * x_c**3 + 6 * L**2 * x_c**2) / 24.0
    ref = static_contact_from_deflection(cfg, x_c, x_c * PUSH + sag, theta_u_final)
    assert force == pytest.approx(ref.force_n, rel=5e-3)


@pytest.mark.parametrize("x_c", POINTS)
@pytest.mark.parametrize("attitude", ATTITUDES)
def test_compliant_servo_statics(cfg, x_c, attitude):
    params = SimulationParams(damping=DAMPED)
    res = simulate_grasp(
        cfg, x_c, math.radians(10.0), attitude_rad=attitude, params=params, manoeuvre=SLOW
    )
    rec = res.recording
    force = res.final_force_n
    hub = float(rec.extras["theta_hub"][-1])
    theta_u_hub = float(rec.theta_l[-1]) + hub
    g1, g2 = gauge_moments(cfg, x_c, force, theta_u_hub)
    assert rec.gamma1[-1] == pytest.approx(g1, rel=5e-3)
    assert rec.gamma2[-1] == pytest.approx(g2, rel=5e-3)
    # hub equilibrium: the servo spring carries the bending moment at the clamp plus the
    # lever of the along-beam weight component on the deflected beam, g sin θu ∫ρw dx
    # (w from the closed-form eq. 5 shape)
    shape = static_contact(cfg, x_c, force, theta_u_hub)
    rho_w = cfg.linear_density_kg_m * quad(shape.deflection, 0.0, cfg.length_m, points=[x_c])[0]
    lever = cfg.environment.gravity_m_s2 * math.sin(theta_u_hub) * rho_w
    ks = params.servo.stiffness_nm_rad
    spring = ks * (float(rec.theta_m[-1]) - hub)
    assert spring == pytest.approx(-rec.gamma1[-1] - lever, rel=5e-3)


def test_free_beam_at_rest_matches_closed_form(cfg):
    """No contact, at rest: Γ(x) = −ρ g cos θu (L − x)² / 2 at both gauges."""
    from beaksense.sim.scenarios import simulate_free_motion

    for theta_l in ATTITUDES:
        res = simulate_free_motion(
            cfg,
            0.1,
            0.1,
            theta_l_rad=theta_l,
            params=SimulationParams(servo=ServoParams(rigid=True)),
            hold_s=0.05,
        )
        rec = res.recording
        rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2 * math.cos(theta_l + 0.1)
        L, x2 = cfg.length_m, cfg.gauges.x2_m
        assert rec.gamma1[-1] == pytest.approx(-rho_g * L**2 / 2, rel=1e-4)
        assert rec.gamma2[-1] == pytest.approx(-rho_g * (L - x2) ** 2 / 2, rel=1e-4)
