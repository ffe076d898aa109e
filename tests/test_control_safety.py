"""The grasp controller's safety layer: one test per invariant (docs/control.md, "Safety
layer"), each written so that it fails if the invariant breaks.

Inputs are hand-built sample sequences (a motor that follows the commands two samples
late, as the board's does, or one that does not), fixed seeds for the random ones.
"""

from __future__ import annotations

import math
import random

import pytest

from beaksense.config import SensorConfig
from beaksense.control import ControlMode, ControlSettings, GraspController, force_bound_n, safety
from beaksense.control.host import GraspHost

CFG = SensorConfig().with_values(estimator__servo_compliance_rad_per_nm=1.0 / 0.6)
T = CFG.estimator.sample_period_s
SETTLING, ESTIMATING, RELEASED, FREE = 2, 3, 4, 1
VALID, UNCERTAIN = 0, 8


def settings(**kw) -> ControlSettings:
    return ControlSettings.from_config(CFG, **{"open_angle_rad": 0.26, **kw})


class Motor:
    """θm as the board reports it: the command of two samples before (``follow``), or
    stuck where it is (a board that takes no command)."""

    def __init__(self, ctrl: GraspController, follow: bool = True) -> None:
        self.ctrl, self.follow = ctrl, follow
        self.sent = [ctrl.command_rad, ctrl.command_rad]
        self.stuck = ctrl.command_rad

    @property
    def theta_m(self) -> float:
        return self.sent[-2] if self.follow else self.stuck

    def step(self, *estimate: float) -> float:
        cmd = self.ctrl.step(*estimate, self.theta_m)
        self.sent.append(cmd)
        return cmd


def engaged(ctrl: GraspController, motor: Motor, force: float, n: int = 60) -> None:
    """Approach, impact, and ``n`` samples of valid estimates at ``force`` (x̂ = 0.2 m)."""
    ctrl.start()
    for _ in range(20):
        motor.step(FREE, 1, math.nan, math.nan, math.nan, math.nan)
    for _ in range(n):
        motor.step(ESTIMATING, VALID, force, 0.2, 0.001, 0.002)
    assert ctrl.mode is ControlMode.CONTACT, ctrl.fault


def test_force_bound_is_the_stated_one():
    assert force_bound_n(0.05, 1.5) == pytest.approx(0.10)  # F_ref + 0.05 N
    assert force_bound_n(0.1, 1.5) == pytest.approx(0.15)
    assert force_bound_n(0.3, 1.5) == pytest.approx(0.45)  # 1.5 F_ref
    assert force_bound_n(1.2, 1.5) == 1.5  # the limit


def test_range_and_rate_hold_for_any_input():
    """Invariants 1 and 2 on 20 000 random samples (phases, reasons, forces with nan, inf,
    1000 N and negatives, a motor that follows, sticks or jumps): every command within
    [min_angle, open_angle], every step within max_rate·T or a resynchronisation onto the
    reported angle; no exception."""
    rng = random.Random(7)
    s = settings()
    ctrl = GraspController(s, 0.2)
    max_step = s.max_rate_rad_s * T
    theta = prev = ctrl.command_rad
    for i in range(20000):
        if i % 400 == 0:
            ctrl.start()
        phase = rng.choice([FREE, SETTLING, ESTIMATING, ESTIMATING, RELEASED])
        reason = rng.choice([VALID, VALID, VALID, UNCERTAIN, 2, 5, 6, 7])
        force = rng.choice([rng.uniform(-0.1, 1.0), math.nan, math.inf, 1000.0, 0.3])
        point = rng.choice([rng.uniform(0.05, 0.3), math.nan, 0.5])
        r = rng.random()
        if r < 0.8:
            theta = prev  # roughly following
        elif r < 0.9:
            theta = rng.uniform(-0.6, 0.6)  # a wild or stuck motor
        elif r < 0.95:
            theta = math.nan
        before = ctrl.resyncs
        cmd = ctrl.step(phase, reason, force, point, 0.002, 0.003, theta)
        assert s.min_angle_rad <= cmd <= s.open_angle_rad
        if ctrl.resyncs == before:
            assert abs(cmd - prev) <= max_step + 1e-12
        else:  # a resynchronisation: onto the reported angle, never closing
            assert cmd >= prev - 1e-15
        prev = cmd


def test_thousand_newton_estimate_opens_and_the_command_stays_in_range():
    """A valid estimate of 1000 N for 4000 samples: a fault at once (not a command that
    climbs to 100 rad), the beak opens to the open angle, never above it."""
    s = settings(force_n=0.3)
    ctrl = GraspController(s, 0.2)
    motor = Motor(ctrl)
    engaged(ctrl, motor, 0.3)
    cmds = [motor.step(ESTIMATING, VALID, 1000.0, 0.2, 0.001, 0.002) for _ in range(4000)]
    assert ctrl.fault == safety.ESTIMATE_OVER_LIMIT
    assert max(cmds) <= s.open_angle_rad
    assert cmds[-1] == s.open_angle_rad and ctrl.mode is ControlMode.IDLE


@pytest.mark.parametrize(
    ("force", "sigma", "opens"),
    [(0.46, 0.0, True), (0.46, 0.01, False), (1.6, 0.5, True), (0.44, 0.0, False)],
)
def test_estimate_beyond_the_bound_opens(force, sigma, opens):
    """Invariant 5: F̂ − 3σ above the bound (0.45 N at 0.3 N), or above force_limit_n
    whatever its σ, is a fault; within 3σ of the bound it is regulated on."""
    ctrl = GraspController(settings(force_n=0.3), 0.2)
    motor = Motor(ctrl)
    engaged(ctrl, motor, 0.43, n=3)  # not yet settled: no jump check
    motor.step(ESTIMATING, VALID, force, 0.2, 0.001, sigma)
    assert (ctrl.fault == safety.ESTIMATE_OVER_LIMIT) is opens
    assert (ctrl.mode is ControlMode.RELEASE) is opens


@pytest.mark.parametrize(("force", "point"), [(-0.5, 0.2), (0.3, 0.45), (0.3, -0.01)])
def test_implausible_estimates_open(force, point):
    """A valid estimate that cannot be (the beak only pushes; x̂_c off the beam)."""
    ctrl = GraspController(settings(force_n=0.3), 0.2)
    motor = Motor(ctrl)
    engaged(ctrl, motor, 0.3)
    motor.step(ESTIMATING, VALID, force, point, 0.001, 0.002)
    assert ctrl.fault == safety.ESTIMATE_IMPLAUSIBLE


def test_a_jump_of_a_settled_estimate_opens():
    """Once the loop holds the setpoint, F̂ falling from 0.3 to 0.1 N in one sample with
    the motor still (a wild sample that upset the estimator) is implausible; the same
    fall spread over many samples is not."""
    ctrl = GraspController(settings(force_n=0.3), 0.2)
    motor = Motor(ctrl)
    engaged(ctrl, motor, 0.3, n=80)
    motor.step(ESTIMATING, VALID, 0.1, 0.2, 0.001, 0.002)
    assert ctrl.fault == safety.ESTIMATE_IMPLAUSIBLE
    slow = GraspController(settings(force_n=0.3), 0.2)
    m2 = Motor(slow)
    engaged(slow, m2, 0.3, n=80)
    for i in range(40):
        m2.step(ESTIMATING, VALID, 0.3 - 0.005 * i, 0.2, 0.001, 0.002)
    assert slow.fault == ""


def test_the_command_never_runs_ahead_of_a_motor_that_does_not_follow():
    """Invariant 3: in light contact the law wants to close; with the motor stuck the
    command stops closing as soon as the motor lags the command it should have reached,
    never leads it by more than LEAD_SAMPLES closing steps plus the tolerance, and after
    TRACKING_SAMPLES outside the span of the commands the controller resynchronises onto
    the reported angle and opens."""
    s = settings(force_n=0.3)
    ctrl = GraspController(s, 0.2)
    motor = Motor(ctrl)
    engaged(ctrl, motor, 0.1, n=30)
    motor.follow, motor.stuck = False, motor.theta_m
    cmds = []
    for _ in range(12):
        cmds.append(motor.step(ESTIMATING, VALID, 0.1, 0.2, 0.001, 0.002))
        if ctrl.mode is not ControlMode.CONTACT:
            break
    lead = max(motor.stuck - c for c in cmds)
    assert lead <= safety.LEAD_SAMPLES * s.max_rate_rad_s * T + s.tracking_tolerance_rad
    assert ctrl.fault == safety.MOTOR_NOT_FOLLOWING and ctrl.resyncs == 1
    assert ctrl.command_rad >= motor.stuck - 1e-15  # from the reported angle, opening


def test_a_resynchronisation_follows_the_watchdog_open_and_never_closes():
    """Invariant 6: the board's watchdog opens the beak (θm rises past the commands):
    the controller resynchronises onto the reported angle (moved on by the motor's own
    motion over the two samples it lags) and opens from there, so when commands resume
    the motor is not sent back into the object."""
    s = settings(force_n=0.3)
    ctrl = GraspController(s, 0.2)
    motor = Motor(ctrl)
    engaged(ctrl, motor, 0.3)
    held = motor.theta_m
    motor.follow = False
    for i in range(1, 6):
        motor.stuck = held + 0.0025 * i  # the watchdog opens at 0.5 rad/s
        cmd = motor.step(ESTIMATING, VALID, 0.25, 0.2, 0.001, 0.002)
        if ctrl.resyncs:
            break
    assert ctrl.resyncs == 1 and ctrl.mode is ControlMode.RELEASE
    assert cmd >= motor.stuck  # never below the reported angle
    motor.follow = True
    motor.sent += [cmd, cmd]
    nxt = [motor.step(FREE, 1, math.nan, math.nan, math.nan, math.nan) for _ in range(20)]
    assert all(b >= a for a, b in zip([cmd, *nxt], nxt, strict=False))  # only opening


def test_board_reset_and_stall_release_from_the_reported_angle():
    """The host's link faults: a board reset releases from the reported angle; a board
    silent for the stall timeout releases and gets no command (its own watchdog opens it
    smoothly; a burst of opening commands read at once would slew it)."""

    class Pipe:
        phase, reason, force_n, contact_point_m = ESTIMATING, VALID, 0.3, 0.2
        contact_point_std_m, force_std_n = 0.001, 0.002

    s = settings(force_n=0.3)
    for kind in ("reset", "stall"):
        host = GraspHost(s, approach_after_s=0.0)
        host.sample(0.0, 0.2, Pipe(), 0.0)
        host.controller.mode = ControlMode.CONTACT
        for i in range(1, 30):
            host.sample(i * T, 0.2, Pipe(), i * T)
        if kind == "reset":
            host.board_reset(30 * T)
            assert host.controller.mode is ControlMode.RELEASE
            assert host.faults[-1] == "board_reset"
        else:
            assert host.tick(30 * T + 0.05) is None and not host.faults
            assert host.tick(30 * T + 0.2) is None
            assert host.faults == ["board_stalled"]
            assert host.controller.mode is ControlMode.RELEASE
        assert host.controller.command_rad >= 0.2


def test_an_approach_on_invalid_inputs_pauses_then_releases():
    """Saturated or non-finite gauges during the approach: the impact detector is blind,
    so the approach pauses, and after invalid_hold_s it releases."""
    s = settings()
    ctrl = GraspController(s, 0.26)
    motor = Motor(ctrl)
    ctrl.start()
    for _ in range(30):
        motor.step(FREE, 1, math.nan, math.nan, math.nan, math.nan)
    held = ctrl.command_rad
    n = round(s.invalid_hold_s / T)
    cmds = [motor.step(FREE, 2, math.nan, math.nan, math.nan, math.nan) for _ in range(n - 1)]
    assert set(cmds) == {held}
    motor.step(FREE, 2, math.nan, math.nan, math.nan, math.nan)
    assert ctrl.fault == "invalid_estimates"
