"""Free-motion base moment Γ1^p against direct integration of an FE beam in the hub frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import linalg

from beaksense.config import SensorConfig
from beaksense.model.free_motion import FreeMotionModel, predict_base_moment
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
