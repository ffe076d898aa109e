"""Closed loop on the FE beak: the stepped simulator, and one test per force-control target.

The stepped simulator is checked against the whole-run simulator (same FE model, one
``run_kernel`` call per sample with the state carried over). The targets are measured on
the simulator's ground-truth contact force, compliant servo, ``typical`` sensor noise,
fixed seeds, on a reduced set of runs (the full study is ``beaksense control-report``).
Each test states the target and the margin it had when it was written.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.report.control import (
    TARGET_OVERSHOOT,
    TARGET_SETTLING_S,
    TARGET_STEADY_ERROR,
    GraspMetrics,
    moving_metrics,
    run_grasp,
    step_metrics,
)
from beaksense.sim.closed_loop import SteppedBeak, simulate_force_control
from beaksense.sim.servo import ServoParams, Trajectory
from beaksense.sim.simulator import BeakModel, Obstacle, SimulationParams

CFG = SensorConfig()
THETA_C = math.radians(10.0)


@pytest.fixture(scope="module")
def compliant_model() -> BeakModel:
    return BeakModel(CFG, SimulationParams())


@pytest.mark.parametrize("rigid", [False, True])
def test_stepped_beak_reproduces_the_whole_run(rigid):
    """A beam thrown onto the object under a constant command: the per-sample stepping
    (state carried, acceleration recovered from the velocities) equals one long run."""
    params = SimulationParams(servo=ServoParams(rigid=rigid), n_elements=40)
    model = BeakModel(CFG, params)
    th0 = math.radians(10.2)
    q0 = model.static_state(th0, 0.0, THETA_C)
    v0 = -1.0 * model.mesh.rigid_rotation()[model.free]  # closing at 1 rad/s
    if not rigid:
        v0[0] = -1.0
    n = 60
    raw = model.run(
        Trajectory.hold(th0),
        0.0,
        n * CFG.estimator.sample_period_s,
        Obstacle(0.2, THETA_C),
        initial_state=(q0, v0),
        reference_rad=THETA_C,
    )
    beak = SteppedBeak(
        CFG,
        params,
        initial_command_rad=th0,
        contact_angle_rad=THETA_C,
        contact_point_m=0.2,
        model=model,
    )
    beak.q, beak.v = q0.copy(), v0.copy()
    beak.a = model._initial_acceleration(q0, v0, th0 - THETA_C, 0.0, 0.0, 0.0, THETA_C)
    out = [beak.advance(th0) for _ in range(n)]
    g1 = np.array([s.gamma1_nm for s in out])
    force = np.array([s.contact_force_n for s in out])
    assert raw.contact_force_n.max() > 0.05  # it did hit the object
    scale = np.max(np.abs(raw.gamma1_nm))
    assert np.max(np.abs(g1 - raw.gamma1_nm[1:])) < 1e-6 * scale
    assert np.max(np.abs(force - raw.contact_force_n[1:])) < 1e-6 * raw.contact_force_n.max()
    assert beak.first_contact_time_s == pytest.approx(raw.first_contact_time_s, abs=1e-9)


def grasp(x: float, f: float, seed: int, model: BeakModel) -> GraspMetrics:
    return GraspMetrics.of(run_grasp(CFG, x, f, seed, model), x, f, seed)


@pytest.fixture(scope="module")
def runs(compliant_model) -> list[GraspMetrics]:
    """A reduced grid: both ends of the grasp zone and the middle, small and large setpoints."""
    cases = [(0.09, 0.6, 0), (0.15, 0.3, 1), (0.21, 0.3, 2), (0.29, 0.1, 3)]
    return [grasp(x, f, s, compliant_model) for x, f, s in cases]


def test_steady_state_error(runs):
    """≤ 5 % of F_ref; written at ≤ 1.0 % on these runs."""
    worst = max(r.steady_error for r in runs)
    assert worst <= TARGET_STEADY_ERROR, worst


def test_settling_after_impact(runs):
    """≤ 0.30 s to ±5 %; written at ≤ 0.26 s on these runs."""
    worst = max(r.settling_s for r in runs)
    assert worst <= TARGET_SETTLING_S, worst


def test_overshoot(runs):
    """≤ 10 % over F_ref on the 5 ms samples; written at ≤ 4 % on these runs."""
    worst = max(r.overshoot for r in runs)
    assert worst <= TARGET_OVERSHOOT, worst


def test_force_limit_is_never_exceeded(compliant_model):
    """A limit just above the setpoint, where the gain is highest: the force on every
    internal step of the integrator stays below it (and the setpoint is capped at 80 %)."""
    cfg = CFG.with_values(control__force_limit_n=0.32, control__force_n=0.3)
    r = run_grasp(cfg, 0.09, 0.3, 4, compliant_model)
    assert r.force_peak_n.max() < 0.32
    assert np.mean(r.force_true_n[-40:]) == pytest.approx(0.8 * 0.32, rel=0.05)


def test_setpoint_steps_up_and_down(compliant_model):
    """The same targets after a step up and a step down; written at ≤ 0.21 s, ≤ 7 %."""
    m = step_metrics(CFG, 0.19, 5, compliant_model)
    assert m.up_settling_s <= TARGET_SETTLING_S and m.down_settling_s <= TARGET_SETTLING_S
    assert m.up_overshoot <= TARGET_OVERSHOOT and m.down_overshoot <= TARGET_OVERSHOOT
    assert m.steady_error <= TARGET_STEADY_ERROR


def test_object_moving_along_the_beak(compliant_model):
    """±5 mm during the hold: still in contact, back within 5 % after; the deviation while
    it moves is bounded (written at 17 %)."""
    m = moving_metrics(CFG, 0.26, 6, compliant_model)
    assert not m.released
    assert m.steady_error <= TARGET_STEADY_ERROR
    assert m.max_deviation <= 0.25


def test_rigid_servo_closes_the_loop_too():
    r = run_grasp(CFG, 0.2, 0.3, 7, rigid=True)
    assert abs(np.mean(r.force_true_n[-40:]) / 0.3 - 1) <= TARGET_STEADY_ERROR


def test_object_before_the_grasp_zone_never_gets_pushed(compliant_model):
    """At x_c = 50 mm (before the second gauge) every estimate is invalid: the command
    never closes faster than the approach, holds once the force estimate passes the
    confirmation level, then the controller releases."""
    params = SimulationParams(servo=compliant_model.params.servo)
    r = simulate_force_control(CFG, 0.05, 0.3, params=params, model=compliant_model, duration_s=2.2)
    assert "invalid_estimates" in r.faults
    after = r.t_s >= (r.detect_time_s or 0.0)
    steps = np.diff(r.command_rad[after])
    approach_step = CFG.control.closing_rate_rad_s * CFG.estimator.sample_period_s
    assert np.all(steps >= -approach_step - 1e-12)
    assert np.max(steps) > 0.0  # it opened
    assert r.force_peak_n.max() < 0.2  # what the approach and the confirmation left
    assert r.force_true_n[-1] == 0.0
