"""A late reply on the live path: the host sees it on its clock and does not stack a
second closing step on it (``beaksense.control.live.ReplyTiming``,
``GraspController.command_missed``).

The board takes a reply that missed its read with the next one, and only the newer
counts: the motor stands still a period. A host that stacked its next closing step on the
missed one made the motor make up two steps in one period; the references here are the
board's own motor record and the approach's rate, not the host's code.
"""

from __future__ import annotations

import math

import pytest

from beaksense.config import SensorConfig
from beaksense.control.grasp import ControlSettings, GraspController
from beaksense.control.live import OFFSET_LEAK_S_PER_S, ControlledSession, ReplyTiming
from beaksense.control.settings import approach_rate_rad_s
from beaksense.sim.board import FeBoard
from beaksense.sim.closed_loop import servo_from_config
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.simulator import SimulationParams

T = SensorConfig().estimator.sample_period_s


def test_a_reply_leaving_after_the_boards_next_read_is_late():
    timing = ReplyTiming(T)
    latency = 0.0013  # the host's clock runs 1.3 ms after the board's arrivals
    for k in range(10):
        timing.arrived(k * T, k * T + latency + (0.002 if k % 3 else 0.0))
    t = 9 * T
    # the floor of (arrival − board time) is the 1.3 ms latency: the read at t + T is at
    # host time t + T + 1.3 ms
    assert not timing.late(t, t + T + latency - 1e-6)
    assert timing.late(t, t + T + latency + 1e-6)


def test_the_clock_offset_floor_follows_a_rising_latency_at_its_leak():
    timing = ReplyTiming(T)
    timing.arrived(0.0, 0.001)
    timing.arrived(1.0, 1.0 + 0.011)  # 1 s later the latency is 10 ms more
    # the floor rose by the leak only (1 ms/s): a reply is late from t + T + 2 ms on
    floor = 0.001 + OFFSET_LEAK_S_PER_S * 1.0
    assert not timing.late(1.0, 1.0 + T + floor - 1e-6)
    assert timing.late(1.0, 1.0 + T + floor + 1e-6)


def test_a_missed_approach_step_is_not_made_up_and_an_opening_one_stands():
    cfg = SensorConfig()
    s = ControlSettings.from_config(cfg, force_n=0.2)
    ctrl = GraspController(s, s.open_angle_rad)
    ctrl.start()
    cmds = [ctrl.step(1, 1, math.nan, math.nan, math.nan, math.nan, s.open_angle_rad)]
    for _ in range(30):  # past the approach's 0.1 s speed-up: at its full rate
        cmds.append(ctrl.step(1, 1, math.nan, math.nan, math.nan, math.nan, cmds[-1]))
    step = approach_rate_rad_s(s, s.force_n) * T
    assert cmds[-2] - cmds[-1] == pytest.approx(step, rel=1e-9)
    assert ctrl.command_missed() == 1.0  # the approach never closes faster than its rate
    assert ctrl.command_rad == cmds[-2]
    nxt = ctrl.step(1, 1, math.nan, math.nan, math.nan, math.nan, cmds[-2])
    assert cmds[-2] - nxt == pytest.approx(step, rel=1e-9)  # one step from the kept target
    ctrl.release()
    ctrl.step(1, 1, math.nan, math.nan, math.nan, math.nan, nxt)
    opened = ctrl.command_rad
    assert ctrl.command_missed() == 0.0
    assert ctrl.command_rad == opened


def _grasp(late_ms: float | None, x_mm: float = 285.0):
    """The live host against the FE board (the loopback's loop), the reply to one sample
    ``late_ms`` after the first contact leaving after the board's next read."""
    cfg = SensorConfig().with_values(estimator__servo_compliance_rad_per_nm=1.0 / 0.6)
    params = SimulationParams(
        servo=servo_from_config(cfg),
        sensors=sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": 1}),
    )
    board = FeBoard(cfg, x_mm * 1e-3, params=params)
    clock = {"now": 0.0}
    host = ControlledSession(cfg, 0.2, 1.0, 0.1, clock=lambda: clock["now"])
    late = None
    to_board = held = b""
    for i in range(round(1.6 / T)):
        t = board.t_s
        first = board.report.first_contact_s
        if late is None and late_ms is not None and first is not None:
            late = round((first + late_ms * 1e-3) / T)
        data = board.step(to_board)
        clock["now"] = t + 0.001
        host.feed(data)
        host.tick()
        if i == late:
            clock["now"] = t + T + 0.002  # the reply leaves after the board's next read
            held, to_board = host.outgoing(), b""
        else:
            to_board, held = held + host.outgoing(), b""
    return board.report, host, late


def test_after_a_late_reply_the_motor_does_not_make_up_two_steps_in_one():
    rep0, host0, _ = _grasp(None)
    rep, host, late = _grasp(135.0)  # in the force ramp, the motor closing fast
    assert host0.replies_late == 0 and rep0.commands_late == 0
    assert (host.replies_late, host.replies_unstacked, rep.commands_late) == (1, 1, 1)
    m0, m = rep0.motor_rad, rep.motor_rad
    # the board's motor angle at sample k is where the target taken at read k − 1 put it
    assert m[late + 2] == m[late + 1]  # stood still the period after the missed read
    steps0 = [m0[k] - m0[k + 1] for k in range(late - 3, late + 4)]
    catch_up = m[late + 2] - m[late + 3]
    # at 285 mm the contact mode is fast (cos ω1T < 0): the missed step is not made up,
    # so the motor's move after the stall is one step of the undisturbed ramp, not two
    assert 0.5 * min(steps0) < catch_up < 1.2 * max(steps0)
    assert max(rep.force_n) <= max(1.5 * 0.2, 0.25)  # the force bound
    assert host.faults == [] and int(host.controller.mode) == 2  # still holding


def test_a_stalled_reader_is_not_taken_for_late_replies():
    # a reader that comes back with a burst of samples: the link check judges the burst
    from beaksense.sim.board import run_loopback
    from beaksense.sim.faults import Fault

    cfg = SensorConfig().with_values(estimator__servo_compliance_rad_per_nm=1.0 / 0.6)
    params = SimulationParams(
        servo=servo_from_config(cfg),
        sensors=sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": 3}),
    )
    lb = run_loopback(
        cfg, 0.2, 0.2, 3.0, params=params, faults=[Fault("reader_stall", phase="hold")]
    )
    assert lb.session.replies_unstacked == 0
    assert lb.session.controller.fault in ("motor_not_following", "board_stalled")
