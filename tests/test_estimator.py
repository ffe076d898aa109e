"""Contact estimator (eqs. 10–12): exactness on eq. 8 inputs, baseline bias, validity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from beaksense.estimation import contact
from beaksense.model.statics import gauge_moments, static_contact

TABLE_I_XC_MM = [90, 120, 150, 180, 210, 240, 270, 290]
TABLE_I_FORCE_N = [1.15, 0.726, 0.43, 0.28, 0.197, 0.148, 0.114, 0.1]
# The paper's true F_c through eq. 8 and the K = 0 estimator: the row "x*, eq. 8 + K = 0"
# of the Table I check in docs/theory.md §7.
MODEL_K0_XC_MM = [86.5, 116.4, 147.2, 181.5, 221.7, 271.2, 338, 394]


@settings(max_examples=300, deadline=None)
@given(
    ratio=st.floats(0.0, 1.0),
    force=st.floats(0.01, 2.0),
    theta_deg=st.floats(-60.0, 60.0),
)
def test_exact_on_steady_state_inputs(cfg, ratio, force, theta_deg):
    x2, L = cfg.grasp_zone_m
    xc = x2 + ratio * (L - x2)
    th = math.radians(theta_deg)
    g1, g2 = gauge_moments(cfg, xc, force, th)  # eq. 8, an independent closed form
    est = contact.ContactEstimator.from_config(cfg)
    point, f, reason = est.evaluate(g1, g2, th)
    assert f == pytest.approx(force, rel=1e-9)
    assert point == pytest.approx(xc, rel=1e-9)
    defl = abs(static_contact(cfg, xc, force, th).tip_deflection_m)
    assert reason == (
        contact.Reason.VALID if defl <= 0.1 * L else contact.Reason.DEFLECTION_OVER_LIMIT
    )


def test_exact_on_grid_batch_and_scalar_agree(cfg):
    x2, L = cfg.grasp_zone_m
    xs = np.linspace(x2, L, 23)
    ths = np.radians(np.linspace(-60, 60, 13))
    X, T = np.meshgrid(xs, ths)
    F = 0.2 + 0.0 * X
    g = np.array(
        [
            gauge_moments(cfg, x, f, t)
            for x, f, t in zip(X.ravel(), F.ravel(), T.ravel(), strict=True)
        ]
    )
    est = contact.ContactEstimator.from_config(cfg)
    point, force, reason = est.evaluate_arrays(g[:, 0], g[:, 1], T.ravel())
    np.testing.assert_allclose(point, X.ravel(), rtol=1e-9)
    np.testing.assert_allclose(force, F.ravel(), rtol=1e-9)
    for i in range(0, X.size, 7):
        p, f, r = est.evaluate(g[i, 0], g[i, 1], T.ravel()[i])
        assert (p, f, r) == (point[i], force[i], reason[i])


def test_k0_baseline_reproduces_table_I_bias(cfg):
    base = contact.ContactEstimator.from_config(cfg, gravity_compensation=False)
    full = contact.ContactEstimator.from_config(cfg)
    for xc_mm, force, expected in zip(TABLE_I_XC_MM, TABLE_I_FORCE_N, MODEL_K0_XC_MM, strict=True):
        g1, g2 = gauge_moments(cfg, xc_mm / 1e3, force, 0.0)
        point, f_star, _ = base.evaluate(g1, g2, 0.0)
        assert point * 1e3 == pytest.approx(expected, abs=0.6)
        # the gravity-free force is biased low, as in the paper's F*_c,e column
        assert f_star < force
        p_full, f_full, _ = full.evaluate(g1, g2, 0.0)
        assert p_full == pytest.approx(xc_mm / 1e3, rel=1e-9)


@pytest.mark.parametrize(
    ("g1", "g2", "code"),
    [
        (math.nan, 0.0, contact.Reason.NON_FINITE_INPUT),
        (0.01, math.inf, contact.Reason.NON_FINITE_INPUT),
        (-0.0081, -0.0010, contact.Reason.FORCE_NOT_POSITIVE),  # free beam: F = 0 up to rounding
        (-0.02, 0.0, contact.Reason.FORCE_NOT_POSITIVE),
    ],
)
def test_invalid_inputs_are_flagged(cfg, g1, g2, code):
    _, _, reason = contact.ContactEstimator.from_config(cfg).evaluate(g1, g2, 0.0)
    if code == contact.Reason.FORCE_NOT_POSITIVE and reason != code:
        pytest.fail(f"expected {contact.REASONS[code]}, got {contact.REASONS[reason]}")
    assert reason == code


def test_estimate_beyond_the_tip_is_outside_grasp_zone(cfg):
    # moments of a force applied at 0.35 m (beyond L = 0.3 m), as offsets could fake
    L, x2, f = cfg.length_m, cfg.gauges.x2_m, 0.2
    kei = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    g1 = f * 0.35 - 0.5 * kei * L**2
    g2 = f * (0.35 - x2) - 0.5 * kei * (L - x2) ** 2
    point, _, reason = contact.ContactEstimator.from_config(cfg).evaluate(g1, g2, 0.0)
    assert point == pytest.approx(0.35, rel=1e-9)
    assert reason == contact.Reason.OUTSIDE_GRASP_ZONE


def test_contact_before_second_gauge_piles_up_at_x2(cfg):
    # documented limitation: Γ2 carries no contact term, so x_c,e = x2
    g1, g2 = gauge_moments(cfg, 0.05, 0.5, 0.0)
    point, force, _ = contact.ContactEstimator.from_config(cfg).evaluate(g1, g2, 0.0)
    assert point == pytest.approx(cfg.gauges.x2_m, rel=1e-9)
    assert force == pytest.approx(0.5 * 0.05 / cfg.gauges.x2_m, rel=1e-9)


def test_large_force_is_flagged_as_over_deflection(cfg):
    # tip deflection F x_c² (3L − x_c)/(6EI) > 0.03 m at the tip needs F > 3 EI · 0.1 L / L³
    L = cfg.length_m
    force = 1.2 * 3 * cfg.flexural_rigidity_nm2 * 0.1 * L / L**3
    g1, g2 = gauge_moments(cfg, L, force, 0.0)
    point, f, reason = contact.ContactEstimator.from_config(cfg).evaluate(g1, g2, 0.0)
    assert reason == contact.Reason.DEFLECTION_OVER_LIMIT
    assert f == pytest.approx(force, rel=1e-9)


def test_vectorised_reasons_match_scalar(cfg):
    rng = np.random.default_rng(3)
    g1 = rng.normal(0.0, 0.05, 2000)
    g2 = rng.normal(0.0, 0.05, 2000)
    th = rng.uniform(-1.5, 1.5, 2000)
    g1[::97] = np.nan
    est = contact.ContactEstimator.from_config(cfg)
    p, f, r = est.evaluate_arrays(g1, g2, th)
    for i in range(2000):
        ps, fs, rs = est.evaluate(g1[i], g2[i], th[i])
        assert rs == r[i]
        if rs != contact.Reason.NON_FINITE_INPUT:
            assert fs == pytest.approx(f[i], rel=1e-12)


def test_point_and_force_inverts_one_point_load(cfg):
    """Eqs. 11–12 on gravity-free moments against the load that made them: M1 = F x_c and
    M2 = F (x_c − x2) give back (x_c, F). Tolerance: M1 − M2 cancels with condition number
    (|M1| + |M2|)/|M1 − M2| = (2 x_c − x2)/x2, and with the roundings of the moments, the
    difference and the two quotients, 8 ulp times that bounds both relative errors."""
    rng = np.random.default_rng(21)
    x2, L = cfg.grasp_zone_m
    xc = rng.uniform(x2, L, 2000)
    force = rng.uniform(0.01, 5.0, 2000) * rng.choice([-1.0, 1.0], 2000)
    point, f = contact.point_and_force(force * xc, force * (xc - x2), x2)
    cond = (2.0 * xc - x2) / x2
    tol = 8.0 * np.finfo(float).eps * cond
    assert np.all(np.abs(f / force - 1.0) <= tol)
    assert np.all(np.abs(point / xc - 1.0) <= tol)
    # the same equations as the estimator's without weight (K = 0): the same numbers
    est = contact.ContactEstimator(L, x2, 0.0, cfg.flexural_rigidity_nm2)
    m1, m2 = force * xc, force * (xc - x2)
    ep, ef, _ = est.evaluate_arrays(m1, m2, np.zeros(xc.size))
    np.testing.assert_array_equal(ef, f)
    np.testing.assert_array_equal(ep, point)
    # M1 = M2: no force, IEEE's quotient and no warning
    p0, f0 = contact.point_and_force(np.array([0.1, 0.0]), np.array([0.1, 0.0]), x2)
    assert f0.tolist() == [0.0, 0.0] and p0[0] == math.inf and math.isnan(p0[1])


def test_scalar_loads_are_the_array_loads(cfg):
    """ContactEstimator.loads (the scalar eqs. 10–11 that evaluate and contact_moments
    share) against its array twin, over random readings and attitudes: the same
    operations, but np.cos and math.cos may differ by ≤ 4 ulp, so K·EI and the terms it
    enters differ by that much of ρ g (times L²/2 and x2 (L − x2/2))."""
    est = contact.ContactEstimator.from_config(cfg)
    rng = np.random.default_rng(22)
    g1, g2 = rng.normal(scale=0.05, size=(2, 500))
    th = rng.uniform(-math.pi, math.pi, 500)
    torque, force, kei = est.loads_arrays(g1, g2, th)
    eps = np.finfo(float).eps
    rho_g = est.gravity_per_length_n_m
    L, x2 = est.length_m, est.x2_m
    for k in range(500):
        t, f, e = est.loads(float(g1[k]), float(g2[k]), float(th[k]))
        assert abs(e - kei[k]) <= 5 * eps * rho_g
        assert abs(t - torque[k]) <= 5 * eps * (rho_g * L * L + abs(t))
        assert abs(f - force[k]) <= 5 * eps * (rho_g * L + abs(f) + abs(g1[k] - g2[k]) / x2)
        m1, m2 = est.contact_moments(float(g1[k]), float(g2[k]), float(th[k]))
        assert (m1, m2) == (t, t - x2 * f)
