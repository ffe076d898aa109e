"""Free-motion moments against independent references: Γ1^p at the clamp against direct
integration of an FE beam in the hub frame; Γ^p at the second gauge x2 against statics, the
simulator's FE free motions and the rigid-beam limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import linalg

from beaksense.config import SensorConfig
from beaksense.errors import ModelError
from beaksense.model.free_motion import (
    FreeMotionModel,
    FreeMotionPredictor,
    free_motion_model,
    predict_base_moment,
)
from beaksense.model.modes import free_cantilever_roots
from beaksense.sim.scenarios import simulate_free_motion
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams
from tests.reference_fe import Cantilever


def mj(s):
    s = np.clip(s, 0, 1)
    return s**3 * (10 - 15 * s + 6 * s * s)


def mj_dd(s):
    inside = (s > 0) & (s < 1)
    return np.where(inside, 60 * s - 180 * s**2 + 120 * s**3, 0.0)


def reference_base_moment(cfg, t_eval, theta0, travel, move_s, start_s, step_s=2e-5):
    """FE in space (24 Hermite elements), Newmark average acceleration in time.

    Solves EI w'''' + rho w_tt = -rho x theta_tt - rho g cos(theta) with a step far below
    the first period; the base moment comes from the equilibrium of the whole beam.
    """
    L, rho, g = cfg.length_m, cfg.linear_density_kg_m, cfg.environment.gravity_m_s2
    fe = Cantilever(L, cfg.flexural_rigidity_nm2, rho, 24)
    M, K = fe.M, fe.K

    def theta(t):
        return theta0 - travel * mj((t - start_s) / move_s)

    def theta_dd(t):
        return -travel * mj_dd((t - start_s) / move_s) / move_s**2

    def load(t):
        return -theta_dd(t) * fe.moment_vector - g * math.cos(theta(t)) * fe.mass_vector

    m_lu = linalg.lu_factor(M)
    eff_lu = linalg.lu_factor(K + 4.0 / step_s**2 * M)

    def moment(t, u):
        acc = linalg.lu_solve(m_lu, load(t) - K @ u)
        inertia = fe.moment_vector @ acc
        return -rho * L**3 / 3 * theta_dd(t) - rho * g * math.cos(theta(t)) * L**2 / 2 - inertia

    u = linalg.solve(K, load(0.0))  # static equilibrium at rest
    v = np.zeros_like(u)
    a = linalg.lu_solve(m_lu, load(0.0) - K @ u)
    out, t, k = [], 0.0, 0
    targets = list(t_eval)
    while targets:
        if t >= targets[0] - 1e-12:
            out.append(moment(t, u))
            targets.pop(0)
            continue
        k += 1
        t_new = k * step_s
        rhs = load(t_new) + M @ (4.0 / step_s**2 * u + 4.0 / step_s * v + a)
        u_new = linalg.lu_solve(eff_lu, rhs)
        v_new = 2.0 * (u_new - u) / step_s - v
        a = 4.0 * (u_new - u) / step_s**2 - 4.0 * v / step_s - a
        u, v, t = u_new, v_new, t_new
    return np.array(out)


@pytest.mark.parametrize("theta0_deg", [0.0, 50.0])
def test_model_matches_fe_with_fast_sampling(theta0_deg):
    # the physics of the model (first mode + quasi-static rest) with a fast acceleration filter
    cfg = SensorConfig().with_values(
        estimator__modal_damping_ratio=0.0,
        estimator__sample_period_s=2e-4,
        estimator__acceleration_filter_rad_s=3000.0,
    )
    dt = cfg.estimator.sample_period_s
    t = np.arange(0, 0.6, dt)
    theta0, travel, move, start = math.radians(theta0_deg), math.radians(25), 0.25, 0.1
    ref = reference_base_moment(cfg, t[::10], theta0, travel, move, start)
    theta = theta0 - travel * mj((t - start) / move)
    ours = predict_base_moment(FreeMotionModel.from_config(cfg), theta, dt)[::10]
    dynamic = ref - ref[0] * np.cos(theta[::10]) / math.cos(theta0)
    peak = np.max(np.abs(dynamic))
    assert peak > 2e-3  # the manoeuvre excites a dynamic moment well above the static one
    assert np.max(np.abs(ours - ref)) < 0.03 * peak


def test_model_at_prototype_sampling_is_well_inside_threshold():
    # 20° in 0.5 s, the prototype's 5 ms sampling and 50 rad/s acceleration filter
    cfg = SensorConfig().with_values(estimator__modal_damping_ratio=0.0)
    dt = cfg.estimator.sample_period_s
    t = np.arange(0, 1.0, dt)
    theta0, travel, move, start = math.radians(20), math.radians(20), 0.5, 0.1
    ref = reference_base_moment(cfg, t, theta0, travel, move, start)
    theta = theta0 - travel * mj((t - start) / move)
    ours = predict_base_moment(FreeMotionModel.from_config(cfg), theta, dt)
    err = np.max(np.abs(ours - ref))
    assert err < 0.2 * cfg.estimator.impact_threshold_nm
    # and the model is much better than the static-gravity-only prediction
    static_only = -cfg.linear_density_kg_m * 9.80665 * np.cos(theta) * cfg.length_m**2 / 2
    assert err < 0.5 * np.max(np.abs(static_only - ref))


def test_static_limit_and_modal_constants(cfg):
    m = FreeMotionModel.from_config(cfg)
    # completeness: the first mode carries most, not all, of the rotary inertia ρL³/3
    assert 0.9 < m.mode_inertia_kg_m2 / m.rigid_inertia_kg_m2 < 1.0
    theta = np.full(200, 0.4)
    np.testing.assert_allclose(
        predict_base_moment(m, theta, 0.005),
        -cfg.linear_density_kg_m
        * cfg.environment.gravity_m_s2
        * math.cos(0.4)
        * cfg.length_m**2
        / 2,
        rtol=1e-10,
    )


# --- the moment at another position along the beam (the second gauge) ----------------


def static_moment(cfg, theta, x):
    """−ρ g cos θ (L − x)²/2: the weight of the beam beyond x times its arm."""
    L, rho, g = cfg.length_m, cfg.linear_density_kg_m, cfg.environment.gravity_m_s2
    return -rho * g * np.cos(theta) * (L - x) ** 2 / 2


def test_constants_at_a_position_against_closed_forms(cfg):
    L, rho, x = cfg.length_m, cfg.linear_density_kg_m, cfg.gauges.x2_m
    m = FreeMotionModel.from_config(cfg, x)
    assert m.output_position_m == x
    np.testing.assert_allclose(
        m.rigid_inertia_kg_m2, rho * (L - x) ** 2 * (2 * L + x) / 6, rtol=1e-14
    )
    np.testing.assert_allclose(m.gravity_arm_kg, rho * (L - x) ** 2 / 2, rtol=1e-14)
    # R₁(x) = ∫ρ(s − x)φ₁ = EI φ₁''(x)/ω₁² = ρ φ₁''(x)/β⁴ (EI φ'''' = ω² ρ φ, integrated twice)
    r = float(free_cantilever_roots(1)[0])
    beta = r / L
    sigma = (math.cosh(r) + math.cos(r)) / (math.sinh(r) + math.sin(r))
    bx = beta * x
    phi_dd = beta**2 * (math.cosh(bx) + math.cos(bx) - sigma * (math.sinh(bx) + math.sin(bx)))
    np.testing.assert_allclose(m.r1, rho * phi_dd / math.sqrt(rho * L) / beta**4, rtol=1e-10)
    np.testing.assert_allclose(m.mode_inertia_kg_m2, m.r1 * m.p1, rtol=1e-15)
    # the first mode carries most of A(x) at the gauge too (Σ_j R_j P_j = A(x))
    assert 0.9 < m.mode_inertia_kg_m2 / m.rigid_inertia_kg_m2 < 1.1
    # the clamp is the default, and the cached constructor keys on the position
    assert FreeMotionModel.from_config(cfg, 0.0) == FreeMotionModel.from_config(cfg)
    assert free_motion_model(cfg, x) == m and free_motion_model(cfg, x) is free_motion_model(cfg, x)
    assert free_motion_model(cfg).r1 == free_motion_model(cfg).p1


@pytest.mark.parametrize("position", [-1e-3, 0.300, 0.31, math.nan, math.inf])
def test_position_outside_the_beam_is_a_model_error(cfg, position):
    with pytest.raises(ModelError, match=r"must lie in \[0, L = 0.3\) m"):
        FreeMotionModel.from_config(cfg, position)


@pytest.mark.parametrize("theta", [-0.6, 0.0, 0.4, 1.2])
def test_static_moment_at_the_second_gauge(cfg, theta):
    """At rest at attitude θ: Γ^p(x2) = −ρ g cos θ (L − x2)²/2 (batch, step and block)."""
    x2, dt = cfg.gauges.x2_m, cfg.estimator.sample_period_s
    m = free_motion_model(cfg, x2)
    rest = np.full(200, theta)
    expected = static_moment(cfg, theta, x2)
    np.testing.assert_allclose(predict_base_moment(m, rest, dt), expected, rtol=1e-10)
    p = FreeMotionPredictor(m, dt)
    p.reset(theta)
    np.testing.assert_allclose([p.step(theta) for _ in range(200)], expected, rtol=1e-10)
    p.reset(theta)
    block = p.block(rest)
    np.testing.assert_allclose(block.predict(block.segment(0), 0, 200), expected, rtol=1e-10)


RIGID_SERVO = SimulationParams(servo=ServoParams(rigid=True))  # sensor model: all off


@pytest.fixture(scope="module")
def beaks(cfg):
    return {"rigid": BeakModel(cfg, RIGID_SERVO), "compliant": BeakModel(cfg, SimulationParams())}


@pytest.mark.parametrize("servo", ["rigid", "compliant"])
@pytest.mark.parametrize("rate", [0.5, 1.0, 2.0])
def test_both_gauges_match_fe_free_motion(cfg, beaks, servo, rate):
    """The simulator's noise-free FE moments (120 elements, stiffness-proportional damping
    ζ = 1 % at ω₁) in 25° closing and opening moves at two attitudes, prototype sampling.

    With the rigid servo the hub follows the motor angle θm; with the compliant one the
    model is fed the hub angle (the servo's compliance is not the beam model's business).
    Measured: max |Γ − Γ^p| / max |Γ − static| ≤ 1.4 % at x2 and ≤ 1.7 % at the clamp
    over these runs; with the rigid servo, a model with the clamp's modal arm R₁ = P₁ at x2
    gives 39 %, one without the x(L − x)²/2 term of A(x) 33 %.
    """
    x2, dt = cfg.gauges.x2_m, cfg.estimator.sample_period_s
    gauges = (("gamma1", 0.0), ("gamma2", x2))
    for attitude in (0.0, math.radians(50.0)):
        for a, b in ((math.radians(25.0), 0.0), (0.0, math.radians(25.0))):
            rec = simulate_free_motion(
                cfg, a, b, peak_rate_rad_s=rate, theta_l_rad=attitude, model=beaks[servo]
            ).recording
            np.testing.assert_array_equal(rec.gamma2, rec.extras["true_gamma2"])  # noise off
            hub = rec.extras["true_theta_m" if servo == "rigid" else "theta_hub"]
            theta = hub + rec.extras["true_theta_l"]
            for column, x in gauges:
                measured = getattr(rec, column)
                dynamic = np.max(np.abs(measured - static_moment(cfg, theta, x)))
                assert dynamic > 5e-5  # a real dynamic load on top of gravity
                residue = measured - predict_base_moment(free_motion_model(cfg, x), theta, dt)
                assert np.max(np.abs(residue)) < 0.025 * dynamic, (column, attitude, a, b)


def test_streaming_and_block_predictors_at_the_second_gauge(cfg, beaks):
    """FreeMotionPredictor.step and FreeMotionBlock give the batch Γ2^p and Γ2 − Γ2^p."""
    x2, dt = cfg.gauges.x2_m, cfg.estimator.sample_period_s
    rec = simulate_free_motion(
        cfg, math.radians(25.0), 0.0, peak_rate_rad_s=2.0, theta_l_rad=0.3, model=beaks["rigid"]
    ).recording
    theta = rec.extras["true_theta_m"] + rec.extras["true_theta_l"]
    model = free_motion_model(cfg, x2)
    batch = predict_base_moment(model, theta, dt)
    p = FreeMotionPredictor(model, dt)
    p.reset(float(theta[0]))
    np.testing.assert_allclose([p.step(v) for v in theta], batch, rtol=1e-10, atol=1e-13)
    p.reset(float(theta[0]))
    block = p.block(theta, rec.gamma2)
    seg = block.segment(0)
    n = theta.size
    np.testing.assert_allclose(block.residue(seg, 0, n), rec.gamma2 - batch, atol=1e-13)
    np.testing.assert_allclose(block.predict(seg, 40, n), batch[40:], rtol=1e-9, atol=1e-13)
    # a block given no measured moment has no residue: a clear error, not a TypeError
    p.reset(float(theta[0]))
    bare = p.block(theta)
    with pytest.raises(ModelError, match="gamma1_nm"):
        bare.residue(bare.segment(0), 0, n)


def septic(s):
    s = np.clip(s, 0, 1)
    return s**4 * (35 - 84 * s + 70 * s * s - 20 * s**3)


def septic_dd(s):
    inside = (s > 0) & (s < 1)
    return np.where(inside, 420 * s**2 - 1680 * s**3 + 2100 * s**4 - 840 * s**5, 0.0)


@pytest.mark.parametrize("position", [0.0, 0.07875, 0.2])
def test_rigid_beam_limit(cfg, position):
    """A 1000× stiffer beam (ω₁ = 2160 rad/s) in a smooth move (continuous jerk):
    Γ^p(x) → −A(x) θ̈u − ρ g cos θu (L − x)²/2 with A(x) = ρ(L − x)²(2L + x)/6.

    Measured: 0.07 % (clamp), 0.05 % (x2), 0.16 % (0.2 m) of max |A θ̈|; the remainder is
    the beam's own quasi-static lag, ∝ 1/ω₁² (0.5 % for a 100× stiffer beam).
    """
    c = cfg.with_values(
        beam__youngs_modulus_pa=1e3 * cfg.beam.youngs_modulus_pa,
        estimator__sample_period_s=2e-5,
        estimator__acceleration_filter_rad_s=3000.0,
        estimator__modal_damping_ratio=0.0,
    )
    L, rho, dt = c.length_m, c.linear_density_kg_m, c.estimator.sample_period_s
    t = np.arange(0, 0.6, dt)
    travel, move, start = math.radians(25.0), 0.3, 0.1
    theta = 0.3 - travel * septic((t - start) / move)
    theta_dd = -travel * septic_dd((t - start) / move) / move**2
    inertia = rho * (L - position) ** 2 * (2 * L + position) / 6
    expected = -inertia * theta_dd + static_moment(c, theta, position)
    ours = predict_base_moment(FreeMotionModel.from_config(c, position), theta, dt)
    peak = np.max(np.abs(inertia * theta_dd))
    assert np.max(np.abs(ours - expected)) < 3e-3 * peak
