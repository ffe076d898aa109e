"""The FE beak as a real-time sensor board that takes motor commands (``emulate --model fe``).

The board side of the live force loop: on a pseudo-terminal (:class:`beaksense.io.emulator.
PtyDevice`) it sends the protocol's sample lines of the FE beak
(:class:`beaksense.sim.closed_loop.SteppedBeak`, ≥ 20× faster than real time) and takes the
host's command lines (``C,<seq>,<target_urad>*CCCC``, docs/live-protocol.md).
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from beaksense.config import SensorConfig
from beaksense.errors import DeviceTimeoutError, UsageError
from beaksense.io import protocol as proto
from beaksense.io.emulator import PtyDevice
from beaksense.io.rawcsv import si_to_raw
from beaksense.sim.closed_loop import SampleReader, SteppedBeak, with_servo_compliance
from beaksense.sim.simulator import SimulationParams

#: Faults of the closed-loop board (``emulate --model fe --faults ...``).
CONTROL_FAULT_KINDS: tuple[str, ...] = ("lost_commands", "stall", "reset")
#: After a reset the board takes no command for this many samples: a command still in
#: flight was computed before the host knew of the reset.
RESET_QUIET_SAMPLES = 4


@dataclass
class FeBoardReport:
    """What the FE board did: samples sent, commands taken and refused, the true force.

    ``t_s``, ``force_n`` (largest true contact force over each sample interval, on the
    integrator's internal steps), ``target_rad`` and ``motor_rad`` have one entry per
    simulated sample (including the samples not sent during a stall).
    """

    sent: int = 0
    commands_taken: int = 0
    commands_rejected: dict[str, int] = field(default_factory=dict)
    commands_stale: int = 0
    commands_missing: int = 0
    commands_dropped: int = 0
    watchdog_trips: int = 0
    resets: int = 0
    stalls: int = 0
    faults: dict[str, float] = field(default_factory=dict)
    t_s: list[float] = field(default_factory=list)
    force_n: list[float] = field(default_factory=list)
    target_rad: list[float] = field(default_factory=list)
    motor_rad: list[float] = field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "sent": self.sent,
            "commands_taken": self.commands_taken,
            "commands_rejected": self.commands_rejected,
            "commands_stale": self.commands_stale,
            "commands_missing": self.commands_missing,
            "commands_dropped": self.commands_dropped,
            "watchdog_trips": self.watchdog_trips,
            "resets": self.resets,
            "stalls": self.stalls,
            "faults": self.faults,
            "t_s": self.t_s,
            "force_n": self.force_n,
            "target_rad": self.target_rad,
            "motor_rad": self.motor_rad,
        }


def emulate_fe(
    cfg: SensorConfig,
    link: str | Path,
    contact_point_m: float,
    duration_s: float,
    *,
    params: object | None = None,
    faults: dict[str, float] | None = None,
    fault_duration_s: float = 0.5,
    open_angle_rad: float = 0.2618,
    contact_angle_rad: float = 0.1745,
    connect_timeout_s: float = 30.0,
    drain_s: float = 0.3,
    ready_file: str | Path | None = None,
) -> FeBoardReport:
    """Run the FE beak in real time as a sensor board with a commanded motor, on a pty.

    Every sample period the board reads the command lines the host wrote
    (:func:`beaksense.io.protocol.parse_command`; a command is taken if its checksum is
    right and its ``seq`` is above the last one taken), moves the motor toward the target at
    most ``[control] max_rate_rad_s`` (the motor's own speed limit), advances the FE beak one
    sample (:class:`beaksense.sim.closed_loop.SteppedBeak`) and sends the sample line. A
    command taken at one sample acts from the next: one sample of delay.

    Safe state: with no command taken for ``[control] command_timeout_s`` after the first one,
    the board's watchdog opens the beak at ``release_rate_rad_s`` to the open angle (it never
    pushes on its own).

    Parameters
    ----------
    faults : dict, optional
        Fault → time [s] at which it is injected (``CONTROL_FAULT_KINDS``):
        ``lost_commands`` drops every command line for ``fault_duration_s``; ``stall`` hangs
        the board for ``fault_duration_s`` (no samples, no commands read, the motor holds);
        ``reset`` reboots it (``B,`` line, ``seq`` and ``t_us`` from 0, the command sequence
        forgotten, the motor target held where the motor is, no command taken for
        :data:`RESET_QUIET_SAMPLES` samples).
    """
    faults = dict(faults or {})
    unknown = [f for f in faults if f not in CONTROL_FAULT_KINDS]
    if unknown:
        raise UsageError(f"unknown fault(s) {unknown}; known: {', '.join(CONTROL_FAULT_KINDS)}")
    sim_params = params if isinstance(params, SimulationParams) else SimulationParams()
    cfg = with_servo_compliance(cfg, sim_params.servo)
    ctl = cfg.control
    T = cfg.estimator.sample_period_s

    def stepped_beak() -> SteppedBeak:
        return SteppedBeak(
            cfg,
            sim_params,
            theta_l_rad=-contact_angle_rad,
            initial_command_rad=open_angle_rad,
            contact_angle_rad=contact_angle_rad,
            contact_point_m=contact_point_m,
        )

    # the first step loads the step kernel (numba's cache, LAPACK): take it on a spare
    # beak before a reader waits, so that samples come at their period from the first
    stepped_beak().advance(open_angle_rad)
    beak = stepped_beak()
    reader = SampleReader(cfg, sim_params)
    cal = cfg.calibration
    rep = FeBoardReport(faults=faults)
    n = max(1, math.ceil(duration_s / T))
    framer = proto.LineFramer()
    dev = PtyDevice(link)
    os.set_blocking(dev.master, False)
    if ready_file is not None:
        Path(ready_file).write_text(str(os.readlink(link)) + "\n")
    if not dev.wait_for_reader(connect_timeout_s):
        dev.close()
        raise DeviceTimeoutError(f"no reader opened {link} within {connect_timeout_s} s")
    motor = target = open_angle_rad
    max_step = ctl.max_rate_rad_s * T
    open_step = ctl.release_rate_rad_s * T
    last_seq = -1
    quiet_until = -1.0
    last_cmd_t: float | None = None
    watchdog = False
    seq = 0
    epoch = 0.0
    sample = beak.initial_sample()
    start = time.monotonic()
    for i in range(n):
        t = i * T
        delay = start + t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        stalled = "stall" in faults and faults["stall"] <= t < faults["stall"] + fault_duration_s
        losing = (
            "lost_commands" in faults
            and faults["lost_commands"] <= t < faults["lost_commands"] + fault_duration_s
        )
        if "reset" in faults and abs(t - faults["reset"]) < 0.5 * T:
            dev.write(proto.encode_boot("fe-board"))
            seq, epoch, last_seq, last_cmd_t, watchdog = 0, t, -1, None, False
            target = motor
            quiet_until = t + RESET_QUIET_SAMPLES * T
            rep.resets += 1
        if stalled:
            rep.stalls = 1  # the board hangs: reads nothing, sends nothing
        else:
            data = b""
            with contextlib.suppress(BlockingIOError, OSError):
                data = os.read(dev.master, 65536)
            for line in framer.feed(data) if data else []:
                cmd = proto.parse_command(line)
                if losing:
                    rep.commands_dropped += 1
                elif isinstance(cmd, str):
                    rep.commands_rejected[cmd] = rep.commands_rejected.get(cmd, 0) + 1
                elif cmd.seq <= last_seq or t < quiet_until:
                    rep.commands_stale += 1  # old, or in flight from before a reset
                else:
                    if last_seq >= 0:
                        rep.commands_missing += cmd.seq - last_seq - 1
                    last_seq = cmd.seq
                    target = cmd.target_rad
                    last_cmd_t = t
                    rep.commands_taken += 1
                    watchdog = False
            if last_cmd_t is not None and t - last_cmd_t > ctl.command_timeout_s:
                if not watchdog:
                    rep.watchdog_trips += 1
                    watchdog = True
                target = min(max(target, motor) + open_step, max(open_angle_rad, motor))
        step = target - motor
        step = max_step if step > max_step else (-max_step if step < -max_step else step)
        if stalled:
            step = 0.0
        motor += step
        rep.t_s.append(t)
        rep.force_n.append(sample.force_peak_n)
        rep.target_rad.append(target)
        rep.motor_rad.append(sample.theta_motor_rad)
        if not stalled:
            g1, g2, tm, tl = reader.read(sample, beak.theta_l_rad)
            r1, r2, counts = si_to_raw(cal, g1, g2, tm)
            t_us = round((t - epoch) * 1e6)
            dev.write(
                proto.encode_sample(seq, t_us, repr(r1), repr(r2), round(counts), repr(tl * 1e3))
            )
            rep.sent += 1
            seq += 1
        sample = beak.advance(motor)
    time.sleep(drain_s)
    dev.close()
    return rep


__all__ = ["CONTROL_FAULT_KINDS", "FeBoardReport", "emulate_fe"]
