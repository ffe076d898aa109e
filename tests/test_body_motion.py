"""The body-motion observer and the body's d'Alembert load in the tracker.

References: the analytic second derivative of a sinusoid (the observer), the rigid beam's
inertial moment ρ∫ₓᴸ s (s − x) ds + p ρ∫ₓᴸ (s − x) ds integrated numerically here (the
tracker's arms), and the statics of a point load, F (x_c − x). Statistical checks use fixed
seeds and say their margin.
"""

from __future__ import annotations

import dis
import math

import numpy as np
import pytest

from beaksense.config import load_config
from beaksense.errors import ConfigError
from beaksense.estimation.body_motion import BodyMotionObserver, BodyMotionSettings
from beaksense.estimation.tracking import ContactTracker, TrackerSettings, body_load_arms

T = 0.005
SIGMA = math.radians(0.05)


def run(theta_l, **changes):
    obs = BodyMotionObserver(BodyMotionSettings(T, **changes))
    return obs, np.array([obs.step(float(v)) for v in theta_l])


@pytest.mark.parametrize("f_hz", [3.0, 4.5, 6.0, 11.0])
def test_acceleration_of_a_steady_flapping_is_the_sinusoids_own(f_hz):
    t = np.arange(0.0, 3.0, T)
    w = 2 * math.pi * f_hz
    amp = math.radians(2.0)
    theta = 0.3 + amp * np.sin(w * t + 1.0)
    obs, acc = run(theta)
    late = t > 2.0
    assert obs.frequency_hz == pytest.approx(f_hz, rel=1e-3)
    # no lag: the error is a small fraction of the acceleration's amplitude w² A
    err = np.max(np.abs(acc[late] + w * w * (theta[late] - 0.3)))
    assert err < 0.01 * w * w * amp


def test_acceleration_noise_matches_its_one_sigma():
    # a steady 4 Hz flapping read with the IMU's white noise: the error's RMS against the
    # analytic θ̈ is the observer's stated 1σ (σ √μ ω², module docstring) within 30 %
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 20.0, T)
    w = 2 * math.pi * 4.0
    clean = math.radians(2.0) * np.sin(w * t)
    obs, acc = run(clean + rng.normal(0.0, SIGMA, t.size), imu_noise_std_rad=SIGMA)
    late = t > 3.0
    rms = float(np.sqrt(np.mean((acc[late] + w * w * clean[late]) ** 2)))
    assert rms == pytest.approx(obs.acceleration_std_rad_s2, rel=0.3)


def test_a_still_body_reads_almost_no_acceleration():
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 5.0, T)
    obs, acc = run(0.2 + rng.normal(0.0, SIGMA, t.size), imu_noise_std_rad=SIGMA)
    # a pitch of 1° at 3 Hz accelerates by 6 rad/s²; noise alone gives a few 1σ at most
    assert np.max(np.abs(acc[t > 1.0])) < 6.0 * obs.acceleration_std_rad_s2
    # (in noise the tracked frequency wanders over the band: 1σ at most 5 % of that pitch)
    assert obs.acceleration_std_rad_s2 < 0.05 * (2 * math.pi * 3.0) ** 2 * math.radians(1.0)


def test_settings_reject_a_band_past_nyquist():
    with pytest.raises(ConfigError):
        BodyMotionSettings(T, max_frequency_hz=150.0)


def test_body_motion_observer_uses_no_numpy():
    names = {
        ins.argval
        for ins in dis.get_instructions(BodyMotionObserver.step)
        if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME")
    }
    assert not names & {"np", "numpy", "scipy", "signal"}


# ------------------------------------------------------------------ the load in the tracker
CFG = load_config().with_values(
    estimator__method="beaksense",
    estimator__servo_compliance_rad_per_nm=0.0,
    estimator__body_pivot_m=0.04,
)
L, X2 = CFG.length_m, CFG.gauges.x2_m
RHO = CFG.linear_density_kg_m
RHO_G = RHO * CFG.environment.gravity_m_s2


def rigid_arm(x: float, pivot: float) -> float:
    """ρ∫ₓᴸ (s − x)(s + p) ds by the trapezoid rule on 20001 points."""
    s = np.linspace(x, L, 20001)
    return float(np.trapezoid(RHO * (s - x) * (s + pivot), s))


def test_body_load_arms_are_the_rigid_beams_inertial_moments():
    a1, a2 = body_load_arms(CFG)
    assert a1 == pytest.approx(rigid_arm(0.0, 0.04), rel=1e-8)
    assert a2 == pytest.approx(rigid_arm(X2, 0.04), rel=1e-8)


def grasp_moments(xc, frame):
    """(Γ1, Γ2, θu, θ̈l) of a held contact on a body pitching 3° at 4 Hz: the force rises
    and swings with the pitch; the beam turns with the hub and, for an object held by the
    body, with the object too (the rigid beam's d'Alembert load), or is pinned on an object
    fixed in the world (none of it reaches the gauges: the beam does not follow)."""
    k = np.arange(400)
    w = 2 * math.pi * 4.0
    theta_l = math.radians(3.0) * np.sin(w * k * T)
    acc = -w * w * theta_l
    force = 0.3 + 0.05 * np.sin(w * k * T + 0.7) + 0.1 * k / k.size
    load = (rigid_arm(0.0, 0.04), rigid_arm(X2, 0.04)) if frame == "body" else (0.0, 0.0)
    kei = RHO_G * np.cos(theta_l)
    g1 = force * xc - kei * L * L / 2 - load[0] * acc
    g2 = force * (xc - X2) - kei * (L - X2) ** 2 / 2 - load[1] * acc
    return g1, g2, theta_l, acc


@pytest.mark.parametrize("frame", ["body", "world"])
@pytest.mark.parametrize("xc", [0.12, 0.25])
def test_tracker_removes_the_body_load_at_the_share_the_samples_show(xc, frame):
    tr = ContactTracker(TrackerSettings.from_config(CFG))
    off = ContactTracker(TrackerSettings.from_config(CFG.with_values(estimator__body_load="off")))
    g1, g2, th, acc = grasp_moments(xc, frame)
    for a, b, c, d in zip(g1, g2, th, acc, strict=True):
        point = tr.step(float(a), float(b), float(c), 2e-4, True, 0.0, float(d))[0]
        unloaded = off.step(float(a), float(b), float(c), 2e-4, True, 0.0, float(d))[0]
    # the share is shrunk towards 1 by the noise's weight (8 samples of 0.2 mN·m): at
    # 0.25 m the load's moments lie almost along the contact's line (A(0)/A(x2) ≈ x_c/(x_c −
    # x2)), so little of it is seen off the line: 0.06 there, and its load moves the point
    # by tens of µm
    assert tr.body_load_share == pytest.approx(1.0 if frame == "body" else 0.0, abs=0.1)
    assert point == pytest.approx(xc, abs=5e-5)
    if frame == "body":  # without the load the fitted point follows the pitch
        assert abs(unloaded - xc) > 1e-4
