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
from beaksense.control.schedule import deflection_limited_force_n
from beaksense.errors import SimulationError
from beaksense.report.control import (
    TARGET_OVERSHOOT,
    TARGET_SETTLING_S,
    TARGET_STEADY_ERROR,
    GraspMetrics,
    moving_metrics,
    needs_exact_beam,
    run_grasp,
    run_study,
    step_metrics,
)
from beaksense.sim.closed_loop import (
    SteppedBeak,
    SteppedExactBeak,
    configured_for_servo,
    simulate_force_control,
)
from beaksense.sim.corotational import CorotationalBeak
from beaksense.sim.servo import ServoParams, Trajectory
from beaksense.sim.simulator import BeakModel, Obstacle, SimulationParams

#: The prototype with its compliant servo configured (k_s = 0.6 N·m/rad), as the simulated
#: one; a rigid servo's configuration states no compliance.
CFG = configured_for_servo(SensorConfig(), ServoParams())
RIGID_CFG = configured_for_servo(SensorConfig(), ServoParams(rigid=True))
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


@pytest.mark.parametrize("rigid", [False, True])
def test_stepped_exact_beak_settles_on_the_static_push(rigid):
    """The geometrically exact beak stepped one sample at a time, pushed far past the
    contact (tip deflection ≈ 20–24 % of L) and held: its contact force, moment at the hub
    and contact arc length settle on the exact static equilibrium (an independent Newton
    solve with continuation, no time stepping)."""
    params = SimulationParams(servo=ServoParams(rigid=rigid))
    beam = CorotationalBeak(CFG, params)
    th0, th1, x = math.radians(10.5), math.radians(0.0 if rigid else -20.0), 0.2
    beak = SteppedExactBeak(
        CFG,
        params,
        theta_l_rad=-THETA_C,
        initial_command_rad=th0,
        contact_angle_rad=THETA_C,
        contact_point_m=x,
        model=beam,
    )
    for i in range(1, 101):
        beak.advance(th0 + (th1 - th0) * i / 100)
    for _ in range(200):
        last = beak.advance(th1)
    u, lam, s_c, _ = beam.static_push(Obstacle(x, THETA_C), th1, -THETA_C)
    assert beam.tip_deflection(u) / CFG.length_m > 0.18  # far beyond the linear beam
    assert last.contact_force_n == pytest.approx(lam, rel=1e-6)
    assert last.gamma1_nm == pytest.approx(beam.moment(u, 0.0), rel=1e-6)
    assert beak.contact_arc_length_m == pytest.approx(s_c, abs=1e-7)


def test_object_sliding_off_the_tip_is_listed_as_capped():
    """At 2 mm from the tip a frictionless contact slides off under 0.6 N on the exact beam:
    the study lists the pair with that reason instead of a result."""
    study = run_study(
        CFG,
        seeds=1,
        contact_points_m=(0.298,),
        setpoints_n=(0.6,),
        step_points_m=(),
        moving_points_m=(),
    )
    assert not study.grasps
    assert [c.reason for c in study.capped] == ["the object slides off the tip"]
    with pytest.raises(SimulationError, match="slid off the tip"):
        run_grasp(CFG, 0.298, 0.6, 0, beam="exact")


@pytest.fixture(scope="module")
def exact_model() -> CorotationalBeak:
    return CorotationalBeak(CFG, SimulationParams())


@pytest.mark.parametrize(("x", "f", "seed"), [(0.25, 0.6, 0), (0.17, 1.0, 1)])
def test_large_deflection_grasp_meets_the_targets_on_the_exact_beam(x, f, seed, exact_model):
    """Setpoints far beyond the paper's 10 %-of-L deflection (the old cap), regulated with
    the exact statics on the geometrically exact beam; written at settling ≤ 0.235 s,
    overshoot ≤ 0.7 %, steady error ≤ 0.03 %."""
    assert f > 2 * deflection_limited_force_n(x, CFG.length_m, CFG.flexural_rigidity_nm2)
    assert needs_exact_beam(CFG, x, f)
    r = run_grasp(CFG, x, f, seed, beam="exact", model=exact_model)
    m = GraspMetrics.of(r, x, f, seed)
    assert m.settling_s <= TARGET_SETTLING_S - 0.05, m.settling_s
    assert m.overshoot <= TARGET_OVERSHOOT and m.steady_error <= TARGET_STEADY_ERROR
    assert m.peak_force_n < r.force_limit_n and not r.faults


@pytest.mark.parametrize(("x", "seed"), [(0.17, 2), (0.17, 6), (0.17, 38), (0.29, 3)])
def test_light_setpoint_settles(x, seed, compliant_model):
    """F_ref = 0.1 N, where the ±5 % band (±5 mN) is about one σ of a single force estimate:
    the loop's hold and fast bands follow the estimate's own noise and are decided on the
    mean error. The 170 mm seeds settled in 1.14 s, 0.65 s (fixed bands) and 0.91 s (a
    fast band on the filtered estimate); written at ≤ 0.24 s."""
    m = grasp(x, 0.1, seed, compliant_model)
    assert m.settling_s <= TARGET_SETTLING_S - 0.05, m.settling_s
    assert m.overshoot <= TARGET_OVERSHOOT and m.steady_error <= TARGET_STEADY_ERROR


@pytest.mark.parametrize(("x", "seed"), [(0.09, 6), (0.09, 11)])
def test_light_setpoint_near_the_hub_settles_with_the_mode_damper(x, seed, compliant_model):
    """Near the hub the impact rings the first contact mode (18–25 Hz, ζ ≈ 4 %); these
    seeds settled in 0.35 s without the damper at 0.1 rad/s of approach and a weaker
    damper (K = 0.1); with the setpoint's slower approach and K = 0.25, in 0.215 s (both
    with the damper, and without it too: the slower impact rings less); with the
    innovations detector's earlier impact, in 0.265 s at most."""
    damped = grasp(x, 0.1, seed, compliant_model)
    assert damped.settling_s <= TARGET_SETTLING_S, damped.settling_s
    assert damped.overshoot <= TARGET_OVERSHOOT and damped.steady_error <= TARGET_STEADY_ERROR


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_light_setpoint_at_the_hub_on_a_rigid_servo_stays_within_the_overshoot(seed):
    """x_c = 100 mm, F_ref = 0.05 N, rigid servo: the stiffest plant of the grid (G = 16.8
    N/rad), where the loop's start rang the first contact mode (ω1 = 125 rad/s); ≤ 10 %
    over F_ref on the 5 ms samples and an internal peak ≤ 1.5 F_ref. Written at +4.3 %,
    +8.8 %, +4.1 % with the engagement ramp over one period of ω1 (held-out seeds
    1000–1002 of the grid at this point were +8.3 % before it, +6.2 % after)."""
    model = BeakModel(RIGID_CFG, SimulationParams(servo=ServoParams(rigid=True)))
    r = run_grasp(RIGID_CFG, 0.1, 0.05, seed, model, rigid=True)
    m = GraspMetrics.of(r, 0.1, 0.05, seed)
    assert m.overshoot <= TARGET_OVERSHOOT, m.overshoot
    assert m.impact_spike <= 0.5, m.impact_spike
    assert not r.faults


@pytest.mark.parametrize(("rigid", "factor"), [(True, 0.7), (False, 0.7)])
def test_mode_damper_damps_the_ring(rigid, factor):
    """Noise-free, x_c = 90 mm, 0.1 N: the ring left in the true force 0.2–0.45 s after the
    impact, with and without the damper (written at 15.1 → 8.4 mN rigid, 3.0 → 1.7 mN
    compliant; with the innovations detector, which finds the impact 15 ms sooner,
    3.8 → 2.3 mN compliant)."""
    params = SimulationParams(servo=ServoParams(rigid=rigid), sensors=SimulationParams().sensors)
    model = BeakModel(CFG, params)

    def ring(cfg: SensorConfig) -> float:
        r = simulate_force_control(cfg, 0.09, 0.1, params=params, model=model, duration_s=2.3)
        t0 = r.impact_time_s or 0.0
        sel = (r.t_s > t0 + 0.2) & (r.t_s < t0 + 0.45)
        return float(np.std(r.force_true_n[sel]))

    cfg = RIGID_CFG if rigid else CFG
    damped, undamped = ring(cfg), ring(cfg.with_values(control__mode_damping_gain=0.0))
    assert undamped > 2e-3
    assert damped < factor * undamped, (damped, undamped)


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
    r = run_grasp(RIGID_CFG, 0.2, 0.3, 7, rigid=True)
    assert abs(np.mean(r.force_true_n[-40:]) / 0.3 - 1) <= TARGET_STEADY_ERROR


def test_object_before_the_grasp_zone_is_released_under_the_bound(compliant_model):
    """At x_c = 50 mm (before the second gauge) no estimate can place the contact: once the
    impact's transient has left the fit (15 ms, in which the estimates read as usable
    97 → 89 mm and the loop closes on them) every estimate is invalid; the controller
    holds, then releases, and the force never passes the grasp's bound (0.37 N at most
    against max(1.5 F_ref, F_ref + 0.05 N) = 0.45 N)."""
    params = SimulationParams(servo=compliant_model.params.servo)
    r = simulate_force_control(CFG, 0.05, 0.3, params=params, model=compliant_model, duration_s=2.2)
    assert "invalid_estimates" in r.faults
    after = r.t_s >= (r.detect_time_s or 0.0) + 0.02
    steps = np.diff(r.command_rad[after])
    approach_step = CFG.control.closing_rate_rad_s * CFG.estimator.sample_period_s
    assert np.all(steps >= -approach_step - 1e-12)  # past the transient: never closes
    assert np.max(steps) > 0.0  # it opened
    assert r.force_peak_n.max() < 0.45
    assert r.force_true_n[-1] == 0.0
