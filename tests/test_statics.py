"""Beam statics (eqs. 4–9) against solve_bvp, boundary conditions and equilibrium."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from beaksense.errors import ModelError
from beaksense.model import statics

CASES = [  # (x_c [m], F_c [N], θu [deg])
    (0.09, 1.15, 0.0),
    (0.15, 0.43, 30.0),
    (0.2401, 0.148, -45.0),
    (0.3, 0.1, 60.0),
    (0.12, 0.0, 0.0),
    (0.2, 0.3, 180.0),
]


def bvp_reference(cfg, xc, force, theta_deg):
    """Solve EI y'''' = −ρ g cos θ with the point load as a two-segment BVP (solve_bvp)."""
    L, EI = cfg.length_m, cfg.flexural_rigidity_nm2
    q = -cfg.linear_density_kg_m * cfg.environment.gravity_m_s2 * math.cos(math.radians(theta_deg))
    spans = (xc, L - xc)

    def rhs(s, z):
        # z = (y, y', M, M') on segment 1 then segment 2, each mapped to s ∈ [0, 1]
        out = np.empty_like(z)
        for k, span in enumerate(spans):
            y, dy, m, dm = z[4 * k : 4 * k + 4]
            out[4 * k : 4 * k + 4] = span * np.array([dy, m / EI, dm, np.full_like(y, q)])
        return out

    def bc(za, zb):
        a1, b1, a2, b2 = za[:4], zb[:4], za[4:], zb[4:]
        return np.array(
            [
                a1[0],
                a1[1],  # clamp: y = y' = 0
                b2[2],
                b2[3],  # free end: M = 0, shear = 0
                b1[0] - a2[0],
                b1[1] - a2[1],
                b1[2] - a2[2],  # continuity of y, y', M
                (-b1[3]) - (-a2[3]) - force,  # shear −M' jumps by F_c at x_c
            ]
        )

    s = np.linspace(0.0, 1.0, 41)
    sol = integrate.solve_bvp(rhs, bc, s, np.zeros((8, s.size)), tol=1e-10, max_nodes=100000)
    assert sol.success, sol.message
    return sol


@pytest.mark.parametrize(("xc", "force", "theta"), CASES[:4])
def test_moment_and_deflection_match_solve_bvp(cfg, xc, force, theta):
    sol = statics.static_contact(cfg, xc, force, math.radians(theta))
    ref = bvp_reference(cfg, xc, force, theta)
    s = np.linspace(0.0, 1.0, 25)
    z = ref.sol(s)
    L = cfg.length_m
    for k, (x0, span) in enumerate(((0.0, xc), (xc, L - xc))):
        x = x0 + span * s
        y_ref, m_ref = z[4 * k], z[4 * k + 2]
        np.testing.assert_allclose(
            sol.deflection(x), y_ref, rtol=1e-6, atol=1e-6 * np.max(np.abs(y_ref))
        )
        np.testing.assert_allclose(
            sol.moment(x), m_ref, rtol=1e-6, atol=1e-6 * np.max(np.abs(m_ref))
        )


@pytest.mark.parametrize(("xc", "force", "theta"), CASES)
def test_boundary_and_continuity_conditions(cfg, xc, force, theta):
    sol = statics.static_contact(cfg, xc, force, math.radians(theta))
    L = cfg.length_m
    # each segment's polynomial evaluated everywhere
    seg1 = statics.StaticContact(**{**sol.__dict__, "contact_point_m": 2 * L})
    seg2 = statics.StaticContact(**{**sol.__dict__, "contact_point_m": -1.0})
    moment_scale = max(abs(force) * xc, 1e-3)
    assert seg1.deflection(0.0) == 0.0 and seg1.slope(0.0) == 0.0  # clamp
    assert abs(seg2.moment(L)) < 1e-12 * moment_scale  # free end: y''(L) = 0
    assert abs(seg2.shear(L)) < 1e-12 * max(abs(force), 1e-3)  # free end: y'''(L) = 0
    for name in ("deflection", "slope", "moment"):  # continuity at x_c
        a, b = getattr(seg1, name)(xc), getattr(seg2, name)(xc)
        assert a == pytest.approx(b, rel=1e-9, abs=1e-12)
    jump = seg1.shear(xc) - seg2.shear(xc)
    assert jump == pytest.approx(force, rel=1e-9, abs=1e-12)  # (eq. 7)
    assert sol.reaction_n == pytest.approx(force, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize(("xc", "force", "theta"), CASES)
def test_global_equilibrium(cfg, xc, force, theta):
    th = math.radians(theta)
    sol = statics.static_contact(cfg, xc, force, th)
    L = cfg.length_m
    q = -cfg.linear_density_kg_m * cfg.environment.gravity_m_s2 * math.cos(th)
    # loads on the beam: q over [0, L] and F_c at x_c; the clamp reacts with shear and moment
    total_force = q * L + force
    total_moment = integrate.quad(lambda x: q * x, 0, L)[0] + force * xc
    assert float(sol.shear(0.0)) == pytest.approx(total_force, rel=1e-10, abs=1e-14)
    assert float(sol.moment(0.0)) == pytest.approx(total_moment, rel=1e-10, abs=1e-14)


@pytest.mark.parametrize(("xc", "force", "theta"), CASES)
def test_printed_equation_5_agrees_with_force_form(cfg, xc, force, theta):
    th = math.radians(theta)
    sol = statics.static_contact(cfg, xc, force, th)
    alt = statics.static_contact_from_deflection(cfg, xc, sol.contact_deflection_m, th)
    for name in ("a1", "b1", "a2", "b2", "c2", "d2"):
        assert getattr(alt, name) == pytest.approx(getattr(sol, name), rel=1e-9, abs=1e-12)
    assert alt.force_n == pytest.approx(force, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize(("xc", "force", "theta"), CASES)
def test_gauge_moments_are_equation_8(cfg, xc, force, theta):
    th = math.radians(theta)
    sol = statics.static_contact(cfg, xc, force, th)
    g1, g2 = statics.gauge_moments(cfg, xc, force, th)
    assert g1 == pytest.approx(float(sol.moment(0.0)), rel=1e-12, abs=1e-15)
    assert g2 == pytest.approx(float(sol.moment(cfg.gauges.x2_m)), rel=1e-12, abs=1e-15)


def test_free_base_moment_value(cfg):
    # docs/theory.md §1: at rest, horizontal, Γ(0) = −ρ g L²/2 ≈ −8.1e-3 N·m
    assert statics.free_base_moment(cfg) == pytest.approx(-8.1e-3, rel=0.01)


def test_force_for_base_rotation_is_the_contact_stiffness(cfg):
    # a clamp rotation Δθ moves the rigid line by x_c Δθ at the contact: y_c = F x_c³ / (3 EI)
    xc, dtheta = 0.2, math.radians(3)
    force = statics.force_for_base_rotation(cfg, xc, dtheta)
    sol = statics.static_contact(cfg, xc, force, math.pi / 2)  # no gravity across the beam
    assert sol.contact_deflection_m == pytest.approx(xc * dtheta, rel=1e-12)


def test_tip_deflection_closed_form(cfg):
    xc, force, th = 0.25, 0.2, 0.4
    sol = statics.static_contact(cfg, xc, force, th)
    K = cfg.gravity_stiffness(th)
    assert statics.tip_deflection(
        cfg.flexural_rigidity_nm2, cfg.length_m, K, xc, force
    ) == pytest.approx(sol.tip_deflection_m, rel=1e-12)


@pytest.mark.parametrize("bad", [0.0, -0.01, 0.31])
def test_contact_point_outside_beam_is_an_error(cfg, bad):
    with pytest.raises(ModelError, match="contact point"):
        statics.static_contact(cfg, bad, 0.1)
