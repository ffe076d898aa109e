"""The grasp controller and its gain schedule, sample by sample (no simulator in the loop).

The gain schedule is checked against a static FE solve of the spring-clamped beam (an
independent model: Hermite elements, a unit force at x_c); the controller's safety rules
(rate limit, force guard, hold on invalid estimates, anti-windup, release on lost contact)
against hand-built estimate sequences.
"""

from __future__ import annotations

import dis
import math

import numpy as np
import pytest

from beaksense.config import SensorConfig, config_from_mapping
from beaksense.control import (
    ControlMode,
    ControlSettings,
    GraspController,
    deflection_limited_force_n,
    plant_gain_n_per_rad,
)
from beaksense.control import grasp as grasp_mod
from beaksense.control.damping import ModeDamper, phase_table
from beaksense.control.schedule import DEFLECTION_LIMIT_FRACTION
from beaksense.errors import ConfigError
from beaksense.estimation.contact import DEFLECTION_LIMIT_FRACTION as ESTIMATOR_LIMIT
from beaksense.estimation.large_deflection import MAX_DEFLECTION
from beaksense.sim.fem import build_mesh

CFG = SensorConfig()
EI = CFG.flexural_rigidity_nm2
T = CFG.estimator.sample_period_s
SETTLING, ESTIMATING, RELEASED, FREE = 2, 3, 4, 1
VALID, UNCERTAIN, DEFLECTION = 0, 8, 5


def fe_point_flexibility(x_c: float, compliance: float, n: int = 48) -> tuple[float, float]:
    """(deflection at x_c, tip deflection) [m/N] of the FE beam clamped by a rotational
    spring of compliance c (rigid: c = 0) under a unit force at x_c."""
    mesh = build_mesh(n, CFG.length_m, EI, CFG.linear_density_kg_m)
    K = mesh.stiffness.copy()
    free = np.arange(1, mesh.n_dofs)  # v(0) = 0; the slope DOF 1 is the hub angle
    if compliance == 0:
        free = np.arange(2, mesh.n_dofs)
    else:
        K[1, 1] += 1.0 / compliance
    f = mesh.displacement_row(x_c)
    u = np.zeros(mesh.n_dofs)
    u[free] = np.linalg.solve(K[np.ix_(free, free)], f[free])
    return float(f @ u), float(mesh.displacement_row(CFG.length_m) @ u)


@pytest.mark.parametrize("x_c", [0.09, 0.19, 0.2875])
@pytest.mark.parametrize("compliance", [0.0, 1.0 / 0.6])
def test_plant_gain_matches_the_fe_statics(x_c, compliance):
    # a motor push Δθ moves the unloaded beam by x_c Δθ at x_c; the object takes it back
    # with F = x_c Δθ / flexibility, so G = x_c / flexibility
    flex, _ = fe_point_flexibility(x_c, compliance)
    # (48 elements; a load between nodes costs the FE ~1e-5 relative)
    assert plant_gain_n_per_rad(x_c, EI, compliance) == pytest.approx(x_c / flex, rel=1e-4)


def test_plant_gain_spans_the_grasp_zone_as_stated():
    rigid = plant_gain_n_per_rad(0.09, EI) / plant_gain_n_per_rad(0.29, EI)
    compliant = plant_gain_n_per_rad(0.09, EI, 1 / 0.6) / plant_gain_n_per_rad(0.29, EI, 1 / 0.6)
    assert rigid == pytest.approx((0.29 / 0.09) ** 2)
    assert 4.5 < compliant < 5.5


@pytest.mark.parametrize("x_c", [0.1, 0.2, 0.29])
def test_deflection_limited_force_deflects_the_tip_by_the_limit(x_c):
    assert DEFLECTION_LIMIT_FRACTION == ESTIMATOR_LIMIT
    f = deflection_limited_force_n(x_c, CFG.length_m, EI)
    _, tip = fe_point_flexibility(x_c, 0.0)
    assert f * tip == pytest.approx(DEFLECTION_LIMIT_FRACTION * CFG.length_m, rel=1e-4)


def settings(**kw) -> ControlSettings:
    base = {"compliance_rad_per_nm": 1 / 0.6, "open_angle_rad": 0.26}
    return ControlSettings.from_config(CFG, **{**base, **kw})


def in_contact(ctrl: GraspController, command: float = 0.2) -> None:
    """Put the controller in contact, engaged by one valid estimate at the setpoint."""
    ctrl.command_rad = command
    ctrl.mode = ControlMode.CONTACT
    ref = ctrl.capped_setpoint_n(0.2)
    ctrl.step(ESTIMATING, VALID, ref, 0.2, 0.001, 0.003, command)
    assert ctrl.command_rad == pytest.approx(command, abs=1e-15)
    ctrl._force_filtered = math.nan


class FollowingMotor:
    """θm as a board that takes every command reports it: the command of two samples
    before (one sample of transport, one of motion)."""

    def __init__(self, ctrl: GraspController) -> None:
        self.ctrl = ctrl
        self.sent = [ctrl.command_rad, ctrl.command_rad]

    @property
    def theta_m(self) -> float:
        return self.sent[-2]

    def step(self, *estimate: float) -> float:
        cmd = self.ctrl.step(*estimate, self.theta_m)
        self.sent.append(cmd)
        return cmd


def test_approach_ramps_to_the_closing_rate_and_enters_contact_on_impact():
    s = settings()
    ctrl = GraspController(s, 0.26)
    ctrl.start()
    motor = FollowingMotor(ctrl)
    cmds = [motor.step(FREE, 1, math.nan, math.nan, math.nan, math.nan) for _ in range(60)]
    rates = -np.diff(cmds) / T
    assert rates[0] < 0.2 * s.closing_rate_rad_s
    assert rates[-1] == pytest.approx(s.closing_rate_rad_s)
    # impact detected, no force estimate at all: hold (never push blind); an estimate not
    # usable yet but finite and under the confirmation level (min(CONFIRM_FORCE_N, half
    # the setpoint)): the approach goes on at its rate (never faster); above it, or after
    # CONFIRM_S, it holds
    step = s.closing_rate_rad_s * T
    nxt = motor.step(SETTLING, 1, math.nan, math.nan, math.nan, math.nan)
    assert ctrl.mode is ControlMode.CONTACT
    assert nxt == cmds[-1]
    nxt2 = motor.step(ESTIMATING, DEFLECTION, 0.01, 0.2, 0.01, 0.003)
    assert nxt - nxt2 == pytest.approx(step)
    confirm = min(grasp_mod.CONFIRM_FORCE_N, grasp_mod.CONFIRM_SETPOINT_FRACTION * s.force_n)
    held = motor.step(ESTIMATING, DEFLECTION, confirm + 0.001, 0.2, 0.01, 0.003)
    assert held == nxt2
    n = round(grasp_mod.CONFIRM_S / T)
    late = [motor.step(ESTIMATING, DEFLECTION, 0.01, 0.2, 0.01, 0.003) for _ in range(n)]
    assert late[-1] == late[-2]  # no longer after CONFIRM_S


def test_valid_estimate_step_is_the_scheduled_integral_law():
    s = settings(force_n=0.3)
    ctrl = GraspController(s, 0.2)
    in_contact(ctrl)
    x, f = 0.2, 0.25
    cmd = ctrl.step(ESTIMATING, VALID, f, x, 0.002, 0.003, 0.2)
    g = plant_gain_n_per_rad(x, EI, s.compliance_rad_per_nm)
    expected = 0.2 - (T / s.loop_time_constant_s) * (0.3 - f) / g
    assert cmd == pytest.approx(expected, rel=1e-12)


def test_uncertain_point_uses_the_high_gain_end():
    s = settings(force_n=0.3)
    a, b = GraspController(s, 0.2), GraspController(s, 0.2)
    in_contact(a)
    in_contact(b)
    ca = a.step(ESTIMATING, UNCERTAIN, 0.2, 0.25, 0.02, 0.003, 0.2)
    cb = b.step(ESTIMATING, VALID, 0.2, 0.21, 0.002, 0.003, 0.2)  # x̂ − 2σ = 0.21
    assert ca == pytest.approx(cb, rel=1e-12)


def test_rate_limit_caps_the_command_step():
    s = settings(force_n=1.0)
    ctrl = GraspController(s, 0.2)
    in_contact(ctrl)
    f = grasp_mod.SOFT_LANDING_FORCE_N + 0.01  # above the soft landing's range
    cmd = ctrl.step(ESTIMATING, VALID, f, 0.29, 0.002, 0.003, 0.2)
    assert 0.2 - cmd == pytest.approx(s.max_rate_rad_s * T)


@pytest.mark.parametrize("force", [0.0, 0.002, 0.01, 0.025])
def test_soft_landing_closes_in_proportion_to_the_force(force):
    """A light (or lost) contact is not closed on at the full rate: at most max_rate ·
    F / F_soft with F a lower bound of the force (the first estimate's own low-pass is
    itself, less SOFT_LANDING_SIGMAS σ_F), never slower than the approach; opening is
    never slowed."""
    s = settings(force_n=1.0)
    ctrl = GraspController(s, 0.2)
    in_contact(ctrl)
    sigma = 0.003
    cmd = ctrl.step(ESTIMATING, VALID, force, 0.29, 0.002, sigma, 0.2)
    lower = force - grasp_mod.SOFT_LANDING_SIGMAS * sigma
    approach = grasp_mod.approach_rate_rad_s(s, 1.0)
    limit = max(s.max_rate_rad_s * lower / grasp_mod.SOFT_LANDING_FORCE_N, approach)
    assert 0.2 - cmd == pytest.approx(limit * T)
    ctrl.set_force(0.05)  # far above it now: opens at the full rate
    ctrl.command_rad, ctrl._force_filtered = 0.2, math.nan
    assert ctrl.step(ESTIMATING, VALID, 0.6, 0.29, 0.002, 0.003, 0.2) - 0.2 == pytest.approx(
        s.max_rate_rad_s * T
    )


def test_force_guard_never_closes_past_the_predicted_limit():
    s = settings(force_n=1.0, force_limit_n=1.1)
    ctrl = GraspController(s, 0.2)
    in_contact(ctrl)
    x, theta_m = 0.09, 0.2
    g = plant_gain_n_per_rad(x, EI, s.compliance_rad_per_nm)
    for f in (0.85, 0.95, 0.99, 1.2):
        ctrl.command_rad = theta_m
        cmd = ctrl.step(ESTIMATING, VALID, f, x, 0.002, 0.004, theta_m)
        predicted = f + 2 * 0.004 + g * (theta_m - cmd)
        assert predicted <= grasp_mod.GUARD_FRACTION * s.force_limit_n + 1e-12 or cmd > theta_m


def test_setpoint_is_capped_by_the_limit_and_the_deflection():
    """Linear statics: the paper's 10 % of L; the exact statics: 80 % of the range of the
    estimator's large-deflection table (its estimates turn invalid at the table's edge)."""
    linear = CFG.with_values(estimator__statics="linear")
    s = ControlSettings.from_config(linear, force_n=1.0, force_limit_n=1.2)
    ctrl = GraspController(s, 0.2)
    assert ctrl.capped_setpoint_n(0.09) == pytest.approx(0.8 * 1.2)
    cap = 0.9 * deflection_limited_force_n(0.29, CFG.length_m, EI)
    assert ctrl.capped_setpoint_n(0.29) == pytest.approx(cap)
    exact = ControlSettings.from_config(CFG, force_n=1.0, moment_range_nm=math.inf)
    assert exact.deflection_limit_fraction == pytest.approx(0.8 * MAX_DEFLECTION)
    ctrl = GraspController(exact, 0.2)
    big = 0.9 * deflection_limited_force_n(0.29, CFG.length_m, EI, 0.8 * MAX_DEFLECTION)
    assert ctrl.capped_setpoint_n(0.29) == pytest.approx(big)
    assert big > 3 * cap


def test_setpoint_is_capped_by_the_gauge_range():
    """A saturated gauge would read a wrong force that looks valid: F x_c ≤ 90 % of the
    range."""
    s = ControlSettings.from_config(CFG, force_n=1.0, moment_range_nm=0.2)
    ctrl = GraspController(s, 0.2)
    for x in (0.21, 0.25, 0.29):
        assert ctrl.capped_setpoint_n(x) * x == pytest.approx(0.9 * 0.2)
    assert ctrl.capped_setpoint_n(0.15) == 1.0


@pytest.mark.parametrize("reason", [DEFLECTION, 2, 4, 7])
def test_invalid_estimate_holds_then_releases(reason):
    s = settings()
    ctrl = GraspController(s, 0.2)
    in_contact(ctrl)
    n_hold = round(s.invalid_hold_s / T)
    cmds = [ctrl.step(ESTIMATING, reason, 0.3, 0.2, 0.001, 0.003, 0.2) for _ in range(n_hold - 1)]
    assert set(cmds) == {0.2}
    assert ctrl.mode is ControlMode.CONTACT
    cmd = ctrl.step(ESTIMATING, reason, 0.3, 0.2, 0.001, 0.003, 0.2)
    assert ctrl.mode is ControlMode.RELEASE and ctrl.fault == "invalid_estimates"
    assert cmd > 0.2  # opening, never pushing


def test_non_finite_inputs_hold_and_never_raise():
    ctrl = GraspController(settings(), 0.2)
    in_contact(ctrl)
    for bad in (math.nan, math.inf):
        assert ctrl.step(ESTIMATING, VALID, bad, 0.2, 0.001, 0.003, 0.2) == 0.2
        assert ctrl.step(ESTIMATING, VALID, 0.2, bad, 0.001, 0.003, 0.2) == 0.2
        assert ctrl.step(ESTIMATING, VALID, 0.2, 0.2, 0.001, 0.003, bad) == 0.2


def test_lost_contact_releases_to_the_open_angle_at_the_release_rate():
    s = settings()
    ctrl = GraspController(s, 0.2)
    in_contact(ctrl)
    motor = FollowingMotor(ctrl)
    first = motor.step(RELEASED, 1, math.nan, math.nan, math.nan, math.nan)
    assert ctrl.fault == "lost_contact"
    cmds = [motor.step(FREE, 1, math.nan, math.nan, math.nan, math.nan) for _ in range(60)]
    steps = np.diff([0.2, first, *cmds])
    assert 0 < steps[0] < 0.1 * s.release_rate_rad_s * T  # speeds up from rest
    assert np.allclose(steps[22:26], s.release_rate_rad_s * T)
    assert cmds[-1] == s.open_angle_rad and ctrl.mode is ControlMode.IDLE


def test_no_windup_at_the_closed_stop():
    s = settings(force_n=1.0, min_angle_rad=0.19)
    ctrl = GraspController(s, 0.2)
    in_contact(ctrl)
    for _ in range(200):  # the force never comes: the command sits at the stop
        cmd = ctrl.step(ESTIMATING, VALID, 0.05, 0.29, 0.002, 0.003, 0.19)
    assert cmd == 0.19
    # the force overshoots: the command opens within the force filter's delay (a wound-up
    # integrator would hold it closed for as long as it took to wind up)
    cmds = [ctrl.step(ESTIMATING, VALID, 1.4, 0.29, 0.002, 0.003, 0.19) for _ in range(3)]
    assert cmds[-1] > 0.19


def test_setpoint_change_takes_effect_and_rejects_bad_values():
    ctrl = GraspController(settings(force_n=0.3), 0.2)
    ctrl.set_force(0.5)
    ctrl.set_force(math.nan)
    ctrl.set_force(-1.0)
    assert ctrl.reference_n == 0.5


def test_per_sample_path_uses_no_numpy():
    names = set()
    for fn in (
        GraspController.step,
        GraspController.capped_setpoint_n,
        GraspController.setpoint_cap_n,
        plant_gain_n_per_rad,
        ModeDamper.step,
    ):
        names |= {
            ins.argval
            for ins in dis.get_instructions(fn)
            if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME")
        }
    assert not names & {"np", "numpy", "scipy"}


def test_mode_damper_is_off_where_its_phase_is_not_identified():
    """The damper's phase is identified for a rigid servo and the prototype's compliant one
    (k_s = 0.6 N·m/rad); for another compliance there is none and the damper stays off."""
    assert phase_table((0.1,), (130.0,), 0.0) is not None
    assert phase_table((0.1,), (130.0,), 1 / 0.6) is not None
    assert phase_table((0.1,), (130.0,), 1 / 0.3) is None
    other = ControlSettings.from_config(CFG, compliance_rad_per_nm=1 / 0.3)
    assert other.mode_damping_gain == 0.0 and not other.mode_phases_rad
    proto = settings()
    assert proto.mode_damping_gain == CFG.control.mode_damping_gain > 0
    off = ControlSettings.from_config(CFG, compliance_rad_per_nm=1 / 0.6, mode_damping_gain=0.0)
    assert off.mode_damping_gain == 0.0


def test_mode_damper_follows_a_ring_and_stays_quiet_under_the_gate():
    """A pure ring at the mode's frequency: the damper's command becomes a sinusoid of the
    same frequency; a ring smaller than GATE_SIGMAS·σ_F gives no command at all."""
    w, T = 116.3, 0.005
    d = ModeDamper((0.09, 0.1), (w, w), (0.0, 0.0), 0.1, T)
    out = [d.step(0.1 + 0.01 * math.sin(w * T * k), 0.001, 0.09, 5.0) for k in range(400)]
    tail = np.array(out[200:])
    assert np.max(np.abs(tail)) == pytest.approx(0.1 * 0.01 / 5.0, rel=0.3)
    spec = np.abs(np.fft.rfft(tail * np.hanning(tail.size), 4096))
    assert np.fft.rfftfreq(4096, T)[np.argmax(spec)] * 2 * math.pi == pytest.approx(w, rel=0.03)
    quiet = ModeDamper((0.09, 0.1), (w, w), (0.0, 0.0), 0.1, T)
    assert all(
        quiet.step(0.1 + 0.002 * math.sin(w * T * k), 0.01, 0.09, 5.0) == 0.0 for k in range(400)
    )


def test_mode_damper_turns_itself_off_when_the_ring_grows_under_it():
    """A ring that grows by 20 % a period while the damper acts (a loop delay its phase was
    not identified for) turns the damper off; a steady ring of the same size does not."""
    w, T = 116.3, 0.005
    period = 2 * math.pi / (w * T)  # samples

    def run(growth: float) -> ModeDamper:
        d = ModeDamper((0.09, 0.1), (w, w), (0.0, 0.0), 0.1, T)
        for k in range(400):
            a = 0.01 * growth ** (k / period)
            d.step(0.1 + a * math.sin(w * T * k), 0.001, 0.09, 5.0)
        return d

    grown = run(1.2)
    assert grown.disabled
    assert grown.step(0.1, 0.001, 0.09, 5.0) == 0.0
    assert not run(1.0).disabled


def test_control_section_loads_and_reports_bad_keys():
    base = {"beam": {}, "gauges": {}, "estimator": {}}
    cfg = config_from_mapping({**base, "control": {"force_n": 0.5, "closing_rate_rad_s": 0.2}})
    assert cfg.control.force_n == 0.5 and cfg.control.closing_rate_rad_s == 0.2
    with pytest.raises(ConfigError, match=r"\[control\] force_limit_n"):
        config_from_mapping({**base, "control": {"force_limit_n": -1.0}})
    with pytest.raises(ConfigError, match=r"force_n = 2\.0 must be < force_limit_n"):
        config_from_mapping({**base, "control": {"force_n": 2.0}})
    with pytest.raises(ConfigError, match=r"unknown key 'gain' in \[control\]"):
        config_from_mapping({**base, "control": {"gain": 1.0}})


def test_gauge_range_cap_follows_the_configured_full_scale():
    """The cap on F x_c is the gauges' own full scale, ``[gauges] range_nm``, the same
    value at which the estimator flags a reading as saturated (one source)."""
    narrow = CFG.with_values(gauges__range_nm=0.2)
    assert ControlSettings.from_config(narrow).moment_range_nm == 0.2
    assert ControlSettings.from_config(CFG).moment_range_nm == CFG.gauges.range_nm


def test_setpoint_capped_by_the_motors_travel_from_the_impact():
    """The servo cannot turn past ``min_angle_rad``: from the command at the impact, the
    largest force is G(x_c) times the travel left (95 % of it is kept)."""
    from beaksense.control.schedule import motor_limited_force_n, plant_gain_n_per_rad

    cfg = CFG.with_values(estimator__servo_compliance_rad_per_nm=1 / 0.6)
    s = ControlSettings.from_config(cfg, force_n=1.0)
    ctl = GraspController(s, 0.3)
    impact = math.radians(10.0)
    travel = impact - s.min_angle_rad
    reach = travel * plant_gain_n_per_rad(0.29, s.flexural_rigidity_nm2, 1 / 0.6)
    assert motor_limited_force_n(0.29, travel, s.flexural_rigidity_nm2, 1 / 0.6) == reach
    assert ctl.setpoint_cap_n(0.29, impact) == pytest.approx(0.95 * reach, rel=1e-12)
    assert ctl.setpoint_cap_n(0.29) > 0.95 * reach  # no impact yet: no motor cap
    assert motor_limited_force_n(0.29, -0.1, s.flexural_rigidity_nm2) == 0.0


def test_engagement_ramps_the_reference_over_one_period_of_the_contact_mode():
    """At the first usable estimate the law tracks a reference ramping from the force then
    to F_ref over 2π/ω1(x̂_c), ω1 the clamped–pinned beam's first mode (here from the
    characteristic equation, :func:`beaksense.model.modes.contact_frequencies`, at a grid
    point of the settings' table): with the force estimate held at F0 the k-th step is
    −(T/τ) k (F_ref − F0) T / (D G) (k = 1, 2, …), and F_ref itself once k T ≥ D."""
    from beaksense.control.schedule import plant_gain_n_per_rad
    from beaksense.model.modes import contact_frequencies

    s = settings(force_n=0.3, mode_damping_gain=0.0)
    x = s.mode_points_m[10]  # 134 mm: ω1 = 165 rad/s, a period of 7.6 samples
    f0 = 0.1
    ctrl = GraspController(s, 0.2)
    ctrl.mode = ControlMode.CONTACT
    g = plant_gain_n_per_rad(x, EI, s.compliance_rad_per_nm)
    duration = 2.0 * math.pi / float(contact_frequencies(CFG, x, 1)[0])
    alpha = T / s.loop_time_constant_s
    cmd = 0.2
    n = int(duration / T)
    for k in range(n + 3):
        new = ctrl.step(ESTIMATING, VALID, f0, x, 0.001, 0.003, cmd)
        target = min(f0 + (k + 1) * (0.3 - f0) * T / duration, 0.3)
        assert cmd - new == pytest.approx(alpha * (target - f0) / g, rel=1e-9, abs=1e-15), k
        cmd = new


def test_invalid_estimates_during_the_ramp_continue_the_approach_under_the_confirmation():
    """A light touch: engaged at 5 mN, the estimates then turn invalid (x̂_c off the beam):
    while the ramp runs and the force is under the confirmation level the command closes
    at the approach's step (never faster), as before the first usable estimate."""
    s = settings(force_n=0.1, mode_damping_gain=0.0)
    ctrl = GraspController(s, 0.2)
    ctrl.mode = ControlMode.CONTACT
    cmd = ctrl.step(ESTIMATING, VALID, 0.005, 0.28, 0.002, 0.003, 0.2)
    step = ctrl._close_step
    nxt = ctrl.step(ESTIMATING, DEFLECTION, 0.005, 0.4, 0.01, 0.003, cmd)
    assert cmd - nxt == pytest.approx(step)
    confirm = min(grasp_mod.CONFIRM_FORCE_N, grasp_mod.CONFIRM_SETPOINT_FRACTION * s.force_n)
    held = ctrl.step(ESTIMATING, DEFLECTION, confirm + 0.001, 0.4, 0.01, 0.003, nxt)
    assert held == nxt  # above the confirmation level: hold


def test_engagement_ramp_restarts_when_the_objects_compliance_lowers_the_gain(monkeypatch):
    """A soft object (20 N/m at 112 mm, rigid servo: G drops 9× once its compliance is
    estimated): at the first sample with the estimate the reference ramps again from the
    force then over one period of the first mode with the object's spring,
    ω² = ω_f² + (ω_p² − ω_f²) / (1 + m_f (ω_p² − ω_f²) C_o); once a contact; and an invalid
    estimate during that ramp holds the command (it is no engagement)."""
    from beaksense.control.schedule import series_gain_n_per_rad
    from beaksense.estimation.compliance import ComplianceEstimator

    s = settings(force_n=0.1, mode_damping_gain=0.0, compliance_rad_per_nm=0.0)
    x = s.mode_points_m[6]
    f0, c_o = 0.03, 0.05
    ctrl = GraspController(s, 0.2)
    ctrl.mode = ControlMode.CONTACT
    cmd = 0.2
    for _ in range(20):  # engaged, its ramp over; no compliance estimate (F̂ constant)
        cmd = ctrl.step(ESTIMATING, VALID, f0, x, 0.001, 0.003, cmd)
    monkeypatch.setattr(ComplianceEstimator, "result", lambda self, *a: (c_o, 0.0))
    wp, wf = s.mode_frequencies_rad_s[6], s.free_frequency_rad_s
    span = wp * wp - wf * wf
    w = math.sqrt(wf * wf + span / (1.0 + s.mode_masses_kg[6] * span * c_o))
    duration = 2.0 * math.pi / w
    g = series_gain_n_per_rad(x, EI, 0.0, c_o)
    assert plant_gain_n_per_rad(x, EI) > 4.0 * g
    alpha = T / s.loop_time_constant_s
    for k in range(3):
        new = ctrl.step(ESTIMATING, VALID, f0, x, 0.001, 0.003, cmd)
        target = f0 + (k + 1) * (0.1 - f0) * T / duration
        assert cmd - new == pytest.approx(alpha * (target - f0) / g, rel=1e-9), k
        cmd = new
    held = ctrl.step(ESTIMATING, DEFLECTION, 0.005, 0.4, 0.01, 0.003, cmd)
    assert held == cmd  # an invalid estimate: hold, not the approach's step


def test_the_controllers_pipeline_codes_are_the_pipelines():
    """The controller reads the pipeline's phase and reason as plain ints (no import on the
    per-sample path): they must be the enums' values."""
    from beaksense.control import modes
    from beaksense.estimation.contact import Reason
    from beaksense.estimation.pipeline import Phase

    assert (modes._SETTLING, modes._ESTIMATING, modes._RELEASED) == (
        Phase.SETTLING,
        Phase.ESTIMATING,
        Phase.RELEASED,
    )
    assert (modes._REASON_VALID, modes._REASON_NON_FINITE, modes._REASON_UNCERTAIN) == (
        Reason.VALID,
        Reason.NON_FINITE_INPUT,
        Reason.UNCERTAIN,
    )
