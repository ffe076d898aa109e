"""One configuration for the simulator and the live board, and a setpoint that is out of
reach said aloud.

The live path here is the live host session on the FE board in process
(``beaksense.sim.board.run_loopback``), on a simulated clock: the same code as
``beaksense live --control force`` against ``beaksense emulate --model fe``, protocol and
reader included, without the machine's timing.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.report.control import settling_after
from beaksense.sim.board import BOARD_CONTACT_ANGLE_RAD, BOARD_OPEN_ANGLE_RAD, run_loopback
from beaksense.sim.closed_loop import (
    servo_from_config,
    servo_mismatch,
    simulate_force_control,
)
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import SimulationParams

PROTO = SensorConfig().with_values(estimator__servo_compliance_rad_per_nm=1.0 / 0.6)


def _params(cfg: SensorConfig, seed: int) -> SimulationParams:
    return SimulationParams(
        servo=servo_from_config(cfg),
        sensors=sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": seed}),
    )


def test_the_simulated_servo_is_the_configured_one():
    assert servo_from_config(SensorConfig()).rigid
    s = servo_from_config(PROTO)
    assert not s.rigid and s.stiffness_nm_rad == pytest.approx(0.6)
    assert servo_mismatch(PROTO, ServoParams()) is None
    assert "set it to 1.667" in servo_mismatch(SensorConfig(), ServoParams())
    assert servo_mismatch(SensorConfig(), ServoParams(rigid=True)) is None


def test_the_simulator_uses_the_configured_compliance_not_the_simulated_servos():
    """The controller schedules on the configuration's compliance: with c = 0 configured
    and a compliant servo simulated, the loop is as slow as it is live (no quiet
    substitution), and settles as fast with the compliance configured."""
    params = _params(PROTO, 5)
    common = {"params": params, "duration_s": 2.6}
    wrong = simulate_force_control(SensorConfig(), 0.15, 0.2, **common)
    right = simulate_force_control(PROTO, 0.15, 0.2, **common)

    def settle(r):
        return settling_after(r.t_s, r.force_true_n, r.impact_time_s, r.t_s[-1] + 1e-9, 0.2)

    assert settle(right) < 0.3 < settle(wrong)


@pytest.mark.parametrize(("x", "seed"), [(0.15, 2), (0.25, 3)])
def test_the_same_grasp_settles_live_as_simulated(x, seed):
    """The same configuration, contact point, setpoint, noise seed and approach start
    (0.1 s after the first sample) settle live within 15 % of the simulated time (written
    at 0.2 %: the protocol's rounding of the readings and of the command is all that
    differs)."""
    sim = simulate_force_control(PROTO, x, 0.2, params=_params(PROTO, seed), duration_s=2.6)
    t_sim = settling_after(sim.t_s, sim.force_true_n, sim.impact_time_s, 2.6 + 1e-9, 0.2)
    lb = run_loopback(PROTO, x, 0.2, 2.6, params=_params(PROTO, seed), approach_after_s=0.1)
    t, f = np.asarray(lb.report.t_s), np.asarray(lb.report.force_true_n)
    t_live = settling_after(t, f, lb.report.first_contact_s, t[-1] + 1e-9, 0.2)
    assert t_live == pytest.approx(t_sim, rel=0.15), (t_live, t_sim)
    assert lb.report.commands_late == 0  # the loopback's host always replies in time


def test_the_simulated_beak_at_the_boards_angles_touches_when_the_board_does():
    """The simulator given the FE board's angles (boot and object) runs the board's grasp:
    the first contact is at the same instant up to the protocol's rounding of the command
    (1 µrad, at most 0.5 µrad on the motor's angle: 0.5 µrad over the closing rate, 5 µs
    at 0.1 rad/s). At the simulator's own angles the object is 33 µrad further open and is
    touched 0.33 ms earlier."""
    x, seed = 0.25, 0
    angles = {"open_angle_rad": BOARD_OPEN_ANGLE_RAD, "contact_angle_rad": BOARD_CONTACT_ANGLE_RAD}
    sim = simulate_force_control(
        PROTO, x, 0.2, params=_params(PROTO, seed), duration_s=1.2, **angles
    )
    lb = run_loopback(PROTO, x, 0.2, 1.2, params=_params(PROTO, seed), approach_after_s=0.1)
    tol = 2 * 0.5e-6 / PROTO.control.closing_rate_rad_s
    assert abs(lb.report.first_contact_s - sim.impact_time_s) <= tol
    own = simulate_force_control(PROTO, x, 0.2, params=_params(PROTO, seed), duration_s=1.2)
    shift = (own.impact_time_s - lb.report.first_contact_s) * PROTO.control.closing_rate_rad_s
    assert shift == pytest.approx(BOARD_CONTACT_ANGLE_RAD - math.radians(10.0), rel=0.1)


def _late_loop(x, seconds, late_write=(), late_read=(), written_late=False):
    """The loopback's loop (board, then host 1 ms later) on sample indices: at a
    ``late_write`` index the host reads in time but its reply reaches the board one read
    late (on the wire, unseen by the host; ``written_late``: written 1 ms after the board's
    next read by the host's clock); at a ``late_read`` index it reads that sample only with
    the next one."""
    from beaksense.control.live import ControlledSession
    from beaksense.sim.board import FeBoard

    board = FeBoard(PROTO, x, params=_params(PROTO, 0))
    clock = {"now": 0.0}
    host = ControlledSession(PROTO, 0.2, math.inf, 0.1, clock=lambda: clock["now"])
    to_board = held = pending = b""
    for i in range(round(seconds / board.period_s)):
        t = board.t_s
        pending += board.step(to_board)
        to_board = b""
        clock["now"] = t + 0.001
        if i in late_read:
            continue
        host.feed(pending)
        pending = b""
        if i in late_write:
            if written_late:
                clock["now"] = t + board.period_s + 0.002
            held = host.outgoing()
        else:
            to_board, held = held + host.outgoing(), b""
    return board.report, host


def test_a_late_reply_is_counted_late_and_a_late_read_as_a_read_without_one():
    """Just after the first contact at 200 mm (sample 215, 1.075 s, the beak still closing
    at the approach's step), one period late:

    * the reply, read in time but delayed on its way: it comes in with the next one, the
      board takes both at one read (one late command, one read without a command; every
      command taken) and the motor, still for a period, makes up two of the controller's
      steps in one — the host could not see it;
    * the reply written late (after the board's next read by the host's clock), and the
      read (the host reads two samples at once and replies to both): the board takes them
      at one read too (one late command, one read without one), but the host saw it, and
      its next command does not stack on the missed approach step: the motor moves one
      step, not two.
    """
    x, k, n = 0.2, 215, 250
    plain, _ = _late_loop(x, n * 0.005)
    late_w, host_w = _late_loop(x, n * 0.005, late_write={k})
    late_s, host_s = _late_loop(x, n * 0.005, late_write={k}, written_late=True)
    late_r, host_r = _late_loop(x, n * 0.005, late_read={k})
    assert plain.first_contact_s < k * 0.005 < plain.first_contact_s + 0.1
    assert (plain.commands_late, plain.reads_without_command) == (0, 0)
    step = plain.target_rad[k + 2] - plain.target_rad[k + 1]  # the controller's step
    for r, steps in ((late_w, 2), (late_s, 1), (late_r, 1)):
        assert (r.commands_late, r.reads_without_command) == (1, 1)
        assert r.commands_taken == plain.commands_taken and r.commands_missing == 0
        # the reply to sample k acts from k + 2: the target and the motor still until then
        assert r.target_rad[k + 1] == plain.target_rad[k]
        assert r.motor_rad[k + 2] == r.motor_rad[k + 1]
        moved = r.target_rad[k + 2] - r.target_rad[k + 1]
        assert step < 0 and (steps + 0.5) * step < moved < (steps - 0.5) * step
    assert (host_w.replies_late, host_s.replies_late, host_r.replies_late) == (0, 1, 1)


def test_an_unreachable_setpoint_is_said_everywhere():
    """0.8 N at 285 mm is beyond the motor's travel: the warning line, the summary JSON
    and the status line give the cap and its cause, in the simulator and live."""
    params = _params(PROTO, 1)
    r = simulate_force_control(PROTO, 0.285, 0.8, params=params, duration_s=3.0, beam="linear")
    assert r.cap_reason == "motor_travel"
    assert 0.5 < r.setpoint_cap_n < 0.8
    lb = run_loopback(PROTO, 0.285, 0.8, 3.0, params=params)
    s = lb.session
    warn = [m for m in lb.messages if m.startswith("warning: setpoint 0.8 N is out of reach")]
    assert warn and "motor's travel" in warn[0], lb.messages
    doc = json.loads(s.summary_json(s.finish()))["control"]
    assert doc["setpoint_capped"] and doc["cap_reason"] == "motor_travel"
    assert doc["setpoint_cap_n"] == pytest.approx(r.setpoint_cap_n, rel=0.05)
    assert "capped at" in s.status_line() and "motor's travel" in s.host.status()
    assert not math.isnan(s.regulated_force_n())
