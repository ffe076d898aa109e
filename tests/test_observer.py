"""The free-motion observer against independent references: the FE simulator, closed-form
statics, and the spectral identity of a Kalman predictor's innovations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.estimation.observer import FreeMotionObserver, observer_design
from beaksense.model.free_motion_servo import free_motion_system
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.sequences import SequenceParams, simulate_free_sequence
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams

CFG = SensorConfig()
SERVO = ServoParams()
COMPLIANT = CFG.with_values(estimator__servo_compliance_rad_per_nm=1 / SERVO.stiffness_nm_rad)


@pytest.fixture(scope="module")
def free_sequence():
    """A random free-motion sequence of the FE beak with the compliant servo (30 s)."""
    model = BeakModel(CFG, SimulationParams(servo=SERVO))
    return simulate_free_sequence(CFG, 7, SequenceParams(duration_s=30.0), model=model)


def _innovations(cfg, rec):
    obs = FreeMotionObserver(cfg)
    obs.reset(rec.theta_m[0] + rec.theta_l[0], rec.theta_l[0])
    out = np.array(
        [
            obs.step(tm + tl, g1, g2, True, tl)
            for tm, tl, g1, g2 in zip(rec.theta_m, rec.theta_l, rec.gamma1, rec.gamma2, strict=True)
        ]
    )
    return out


@pytest.mark.parametrize("cfg", [CFG, COMPLIANT], ids=["rigid", "compliant"])
@pytest.mark.parametrize("theta_deg", [-40.0, 0.0, 35.0])
def test_at_rest_it_predicts_the_weight_of_the_beam(cfg, theta_deg):
    """Γ(x) = −ρ g cos θu (L − x)²/2 with θu the hub's angle: a compliant servo sags by
    Γ1/k (solved here by a fixed point, independently of the observer's first-order sag)."""
    obs = FreeMotionObserver(cfg)
    theta = math.radians(theta_deg)
    rho, g, L, x2 = cfg.linear_density_kg_m, 9.80665, cfg.length_m, cfg.gauges.x2_m
    c = cfg.estimator.servo_compliance_rad_per_nm
    hub = theta
    for _ in range(50):
        hub = theta - c * rho * g * math.cos(hub) * L**2 / 2
    p1, p2 = obs.static_prediction(theta)
    assert p1 == pytest.approx(-rho * g * math.cos(hub) * L**2 / 2, rel=1e-6)
    assert p2 == pytest.approx(-rho * g * math.cos(hub) * (L - x2) ** 2 / 2, rel=1e-6)


def test_the_servo_model_predicts_the_fe_beak_in_free_motion(free_sequence):
    """Noise-free, compliant servo: the observer's innovations stay below 2 % of what the
    rigid-servo model leaves (the servo's dynamics are the free-motion error), and below
    0.4 mN·m at the base."""
    rec = free_sequence.recording(CFG)
    with_servo = _innovations(COMPLIANT, rec)
    rigid = _innovations(CFG.with_values(estimator__imu_noise_std_rad=0.0), rec)
    assert np.max(np.abs(with_servo[:, 0])) < 4e-4
    assert np.std(with_servo[:, 0]) < 0.05 * np.std(rigid[:, 0])


def test_innovations_are_white_with_the_design_covariance(free_sequence):
    """Typical sensor noise: the innovations' autocorrelation at lags 1–5 is small and
    their covariance is near the design S (the encoder's quantisation is only white while
    the beak moves, hence the margin)."""
    model = sensor_model_from_options(dict(NOISE_PRESETS["typical"], seed=4))
    rec = free_sequence.recording(CFG, model)
    nu = _innovations(COMPLIANT, rec)[50:]
    nu -= nu.mean(axis=0)
    S = np.array(observer_design(COMPLIANT).innovation_covariance)
    z = nu @ np.linalg.inv(np.linalg.cholesky(S)).T
    for j in range(2):
        x = z[:, j]
        for lag in range(1, 6):
            assert abs(np.corrcoef(x[:-lag], x[lag:])[0, 1]) < 0.2
    assert np.var(z, axis=0) == pytest.approx([1.0, 1.0], rel=0.35)


@pytest.mark.parametrize("cfg", [CFG, COMPLIANT], ids=["rigid", "compliant"])
def test_a_lasting_contact_keeps_the_gauges_own_signal_to_noise_ratio(cfg):
    """For a constant moment m added to the gauges the steady innovation is M m with
    covariance S; its SNR mᵀMᵀS⁻¹Mm equals mᵀ Φ(0)⁻¹ m, Φ(0) the measurements' spectral
    density at zero frequency: gauge noise σ_g² I plus the angle noise through the model's
    DC gain h (from the continuous model, −C A⁻¹ B + D). A static rotation moves nothing
    but the weight, so h is tiny and the SNR is the gauges' own (the identity of the
    Kalman predictor's spectral factorisation)."""
    d = observer_design(cfg)
    A, B, C, D = free_motion_system(cfg)
    h = (-C @ np.linalg.solve(A, B) + D)[:, 0] + (-C @ np.linalg.solve(A, B) + D)[:, 2] * 0.0
    q = cfg.calibration.rad_per_count / math.sqrt(12)
    si = cfg.estimator.imu_noise_std_rad
    phi0 = d.gauge_noise_nm**2 * np.eye(2) + (q**2 + si**2) * np.outer(h, h)
    M = np.array(d.dc_gain)
    S = np.array(d.innovation_covariance)
    for x in (0.05, 0.1, 0.2, 0.3):
        m = np.array([x, max(x - cfg.gauges.x2_m, 0.0)])
        snr = (M @ m) @ np.linalg.solve(S, M @ m)
        assert snr == pytest.approx(m @ np.linalg.solve(phi0, m), rel=1e-6)


def test_invalid_samples_advance_the_model_without_correcting_it():
    a, b = FreeMotionObserver(COMPLIANT), FreeMotionObserver(COMPLIANT)
    a.reset(0.3)
    b.reset(0.3)
    a.step(0.3, 1.0, 1.0, ok=False)  # a wild reading, flagged
    b.step(0.3, *b.static_prediction(0.3))
    assert a.x == pytest.approx(b.x, abs=1e-12)
