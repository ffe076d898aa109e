"""Unilateral contact: vibration frequency after impact, engage/hold/release, impacts.

The contact-mode frequency seen in the simulated vibration is compared with the core's
re-derived characteristic equation (``beaksense.model.modes.contact_frequencies``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

from beaksense.model.modes import contact_frequencies
from beaksense.model.statics import force_for_base_rotation
from beaksense.sim.integrator import IntegratorParams
from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
from beaksense.sim.servo import QuinticSegment, ServoParams, Trajectory
from beaksense.sim.simulator import DampingParams, SimulationParams

RIGID = SimulationParams(servo=ServoParams(rigid=True))


def damped_cosine(t, c, a, sigma, omega, phase):
    return c + a * np.exp(-sigma * t) * np.cos(omega * t + phase)


@pytest.mark.parametrize("ratio", [0.3, 0.5, 0.78, 1.0])
def test_vibration_after_impact_has_the_contact_mode_frequency(cfg, ratio):
    """Fit a damped cosine to Γ1 after the push ends (beam held on the object)."""
    fine = cfg.with_values(estimator__sample_period_s=5e-4)
    params = SimulationParams(
        servo=ServoParams(rigid=True),
        damping=DampingParams(ratio=0.002),
        integrator=IntegratorParams(max_step_s=1e-4),
    )
    x_c = ratio * cfg.length_m
    man = GraspManoeuvre(hold_s=0.5)
    res = simulate_grasp(fine, x_c, math.radians(10.0), params=params, manoeuvre=man)
    rec = res.recording
    assert np.all(rec.extras["true_contact"][rec.t > res.first_contact_time_s + 0.05] == 1.0)
    t_end_push = rec.t[-1] - man.hold_s
    window = (rec.t > t_end_push + 0.1) & (rec.t < t_end_push + 0.45)
    t = rec.t[window] - rec.t[window][0]
    y = rec.gamma1[window]
    # initial guess from the spectrum (zero padded)
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(y.size), 1 << 16))
    freqs = 2 * np.pi * np.fft.rfftfreq(1 << 16, t[1] - t[0])
    w0 = freqs[np.argmax(spec)]
    p0 = [y.mean(), np.ptp(y) / 2, 1.0, w0, 0.0]
    popt, _ = curve_fit(damped_cosine, t, y, p0=p0, maxfev=20000)
    sigma, omega_d = popt[2], abs(popt[3])
    omega_n = math.sqrt(omega_d**2 + sigma**2)
    assert omega_n == pytest.approx(contact_frequencies(cfg, x_c, 1)[0], rel=5e-3)


def test_contact_engages_holds_and_releases(cfg):
    """Close onto the object, hold, open again: λ ≥ 0, held force static, then free."""
    theta_c, push = math.radians(10.0), math.radians(3.0)
    close = Trajectory.cruise(
        math.radians(20.0), theta_c - push, 0.05, 0.5, math.radians(5.0), push
    )
    t_open = close.end_time_s + 1.0
    reopen = QuinticSegment(t_open, 0.4, theta_c - push, math.radians(20.0))
    traj = Trajectory(close.initial_rad, [*close.segments, reopen])
    params = SimulationParams(servo=ServoParams(rigid=True), damping=DampingParams(ratio=0.05))
    res = simulate_grasp(
        cfg, 0.2, push, params=params, trajectory=traj, duration_s=reopen.end_time_s + 0.3
    )
    rec = res.recording
    force = rec.extras["true_force_n"]
    contact = rec.extras["true_contact"]
    assert np.all(force >= 0.0)
    held = (rec.t > t_open - 0.2) & (rec.t < t_open)
    static = force_for_base_rotation(cfg, 0.2, push)
    np.testing.assert_allclose(force[held], static, rtol=1e-2)
    assert np.all(contact[held] == 1.0)
    # after opening the beam leaves the object for good and the force is zero
    after = rec.t > reopen.end_time_s
    assert np.all(contact[after] == 0.0) and np.all(force[after] == 0.0)
    # before the impact there was no contact
    assert np.all(contact[rec.t < res.first_contact_time_s - 1e-9] == 0.0)


@pytest.mark.parametrize("x_c", [0.09, 0.3])
def test_fast_impact_does_not_blow_up(cfg, x_c):
    """An impact at 5 rad/s: bounded force, bounces die out, static force at the end."""
    push = math.radians(3.0)
    man = GraspManoeuvre(closing_rate_rad_s=5.0, ramp_rad=math.radians(15.0), hold_s=2.0)
    res = simulate_grasp(cfg, x_c, push, params=RIGID, manoeuvre=man)
    rec = res.recording
    force = rec.extras["true_force_n"]
    assert np.all(np.isfinite(force)) and np.all(np.isfinite(rec.gamma1))
    static = force_for_base_rotation(cfg, x_c, push)
    assert force.max() < 50 * static
    # the beam bounced (left the object again after the first contact) …
    after = rec.t > res.first_contact_time_s
    assert np.any(rec.extras["true_contact"][after] == 0.0)
    # … and ends held at the static force (vibration decayed)
    assert force[-1] == pytest.approx(static, rel=2e-2)


def test_first_contact_instant_matches_the_geometry(cfg):
    """Rigid servo, slow steady closing: contact when the command passes θ_c."""
    theta_c = math.radians(10.0)
    man = GraspManoeuvre(closing_rate_rad_s=0.3, ramp_rad=math.radians(5.0))
    params = SimulationParams(servo=ServoParams(rigid=True), damping=DampingParams(ratio=0.05))
    res = simulate_grasp(cfg, 0.24, math.radians(3.0), params=params, manoeuvre=man)
    traj = Trajectory.cruise(
        man.open_angle_rad,
        theta_c - math.radians(3.0),
        man.pre_hold_s,
        0.3,
        math.radians(5.0),
        math.radians(3.0),
    )
    expected = traj.time_at_angle(theta_c)
    assert res.first_contact_time_s == pytest.approx(expected, abs=1e-3)
    assert res.contact_point_m == 0.24
    np.testing.assert_array_equal(res.recording.extras["true_contact_point_m"], 0.24)
