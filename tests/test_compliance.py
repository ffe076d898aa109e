"""Objects that give way: the simulated spring object against its statics, and the object's
compliance estimate (``beaksense.estimation.compliance``) against the closed form and the
simulator.

References: the static push of a beam (clamped through a servo of compliance c) held at
x_c by a spring k, F = x_c Δθ / (x_c³/3EI + c x_c² + 1/k) — the beam's, the servo's and
the object's compliances in series — and a least-squares line through exact samples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.estimation.compliance import ComplianceEstimator
from beaksense.report.control import run_grasp
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import SimulationParams
from beaksense.sim.stepped import ObjectModel, SteppedBeak

CFG = SensorConfig().with_values(environment__gravity_m_s2=0.0)
EI, L = CFG.flexural_rigidity_nm2, CFG.length_m
T = CFG.estimator.sample_period_s
THETA_C = math.radians(10.0)


def _series_force(x: float, push: float, c: float, k: float) -> float:
    return x * push / (x**3 / (3 * EI) + c * x * x + 1.0 / k)


@pytest.mark.parametrize("rigid", [True, False])
@pytest.mark.parametrize("k", [20.0, 200.0, 2000.0])
def test_spring_object_holds_the_series_statics(rigid, k):
    """The stepped beak pushed 20 mrad past the touch onto a spring k and held: its
    contact force and the moments at both gauges are those of the statics (averaged over
    the last second: on a soft spring the held beam rings for seconds, its Rayleigh
    damping being small at low frequency)."""
    x = 0.19
    beak = SteppedBeak(
        CFG,
        SimulationParams(servo=ServoParams(rigid=rigid)),
        theta_l_rad=-THETA_C,
        initial_command_rad=THETA_C,
        contact_angle_rad=THETA_C,
        contact_point_m=x,
        obj=ObjectModel(k),
    )
    push = 0.02
    for i in range(10):
        beak.advance(THETA_C - push * (i + 1) / 10)
    held = [beak.advance(THETA_C - push) for _ in range(1400)][-200:]
    f = _series_force(x, push, 0.0 if rigid else 1.0 / 0.6, k)
    mean = {
        a: float(np.mean([getattr(h, a) for h in held]))
        for a in ("contact_force_n", "gamma1_nm", "gamma2_nm")
    }
    assert mean["contact_force_n"] == pytest.approx(f, rel=1e-5)
    assert mean["gamma1_nm"] == pytest.approx(f * x, rel=1e-5)
    assert mean["gamma2_nm"] == pytest.approx(f * (x - CFG.gauges.x2_m), rel=1e-5)


def _feed(est: ComplianceEstimator, thetas, forces, x):
    for th, f in zip(thetas, forces, strict=True):
        est.add(th, f, x, True)


def test_the_fit_recovers_the_compliance_of_exact_quasi_static_samples():
    """θm = θ₀ − F (x²/3EI + c x + C_o/x) at a slow ramp of the motor: C_o back to round-off."""
    c, c_o, x = 1.0 / 0.6, 0.01, 0.2
    est = ComplianceEstimator(EI, c, L, T)
    beta = x * x / (3 * EI) + c * x + c_o / x
    forces = np.linspace(0.0, 0.2, 400)  # 0.05 rad/s of motor: quasi-static
    thetas = 0.17 - beta * forces
    _feed(est, thetas, forces, x)
    got, std = est.result(x)
    assert got == pytest.approx(c_o, rel=1e-9, abs=1e-12)
    assert std < 1e-9


def test_noise_on_the_force_estimate_does_not_bias_the_compliance():
    """The force estimate is the noisy variable (σ_F = 10 mN here), the encoder's θm the
    precise one: the fit, F̂ against θm, stays unbiased. Compliant servo (c x = 0.33 rad/N
    of the 0.62 rad/N the line's slope holds), 2000 samples of a slow ramp 0–0.2 N. The
    slope's 1σ in closed form, σ_F / (√n σ_θ) relative to dF/dθ, is 0.4 %, 0.48 mm/N of
    C_o; regressing θm on F̂ instead flattens the slope by σ_F² / var(F) = 3 % (−3.7 mm/N)."""
    c, c_o, x = 1.0 / 0.6, 0.01, 0.2
    beta = x * x / (3 * EI) + c * x + c_o / x
    n, sigma_f = 2000, 0.01
    forces = np.linspace(0.0, 0.2, n)
    thetas = 0.17 - beta * forces
    noisy = forces + np.random.default_rng(7).normal(0.0, sigma_f, n)
    est = ComplianceEstimator(EI, c, L, T)
    _feed(est, thetas, noisy, x)
    got, std = est.result(x)
    sigma_theta = beta * float(np.std(forces))
    expected_std = x * beta * sigma_f / (math.sqrt(n) * sigma_theta * (1.0 / beta))
    assert expected_std == pytest.approx(4.8e-4, rel=0.05)
    assert abs(got - c_o) < 4.0 * expected_std
    assert std == pytest.approx(expected_std, rel=0.1)  # the reported 1σ is the fit's


def test_fast_motion_is_left_out_and_a_force_spread_is_needed():
    c, x = 0.0, 0.2
    beta = x * x / (3 * EI)
    fast = ComplianceEstimator(EI, c, L, T)
    forces = np.linspace(0.0, 0.2, 40)  # 40 samples for 0.2 N: 1.3 rad/s of motor
    _feed(fast, 0.17 - beta * forces, forces, x)
    assert fast.samples == 0 and math.isnan(fast.result(x)[0])
    flat = ComplianceEstimator(EI, c, L, T)
    _feed(flat, np.full(100, 0.1), np.full(100, 0.2), x)
    assert math.isnan(flat.result(x)[0])  # no spread in force: no slope


def test_a_regulated_grasp_reports_the_objects_compliance():
    """Rigid servo, x_c = 100 mm, a 200 N/m object, typical noise: the event's compliance
    within max(10 %, 2 mm/N) of 1/k (measured −0.1 mm/N; the full table is
    benchmarks/compliance-accuracy.md)."""
    cfg = SensorConfig()
    r = run_grasp(cfg, 0.1, 0.2, 1000, rigid=True, obj=ObjectModel(200.0))
    ev = r.events[0]
    assert ev.object_compliance_m_per_n == pytest.approx(1.0 / 200.0, abs=0.002)
    assert ev.object_compliance_std_m_per_n > 0
    assert "object_compliance_m_per_n" in ev.to_json()
