"""The FE beak as a sensor board that takes motor commands (``emulate --model fe``).

The board side of the live force loop. :class:`FeBoard` is the board one sample period at
a time, with no clock of its own: it reads the host's command lines
(``C,<seq>,<target_urad>*CCCC``, docs/live-protocol.md), moves its motor
(:class:`beaksense.sim.faults.BoardMotor`), advances the FE beak
(:class:`beaksense.sim.stepped.SteppedBeak`) and writes the protocol's sample line. It
injects the faults of :mod:`beaksense.sim.faults` on those lines. Two drivers run it:

* :func:`emulate_fe` on a pseudo-terminal (:class:`beaksense.io.emulator.PtyDevice`) in
  real time, for ``beaksense live --control force`` in another process;
* :func:`run_loopback` in process with the host's :class:`beaksense.control.live.
  ControlledSession` — the live code path, protocol and reader included — on a simulated
  clock, so that a run is the same on any machine and under any load (the tests' and the
  fault matrix's harness).
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from beaksense.config import SensorConfig
from beaksense.control.live import ControlledSession
from beaksense.errors import DeviceTimeoutError
from beaksense.io import protocol as proto
from beaksense.io.emulator import PtyDevice
from beaksense.io.rawcsv import si_to_raw
from beaksense.sim.faults import (
    FAULT_KINDS,
    HOST_FAULTS,
    RESET_QUIET_SAMPLES,
    BoardMotor,
    CommandLink,
    Fault,
    FaultSchedule,
    check_kinds,
    object_point,
    sensor_faults,
)
from beaksense.sim.simulator import SimulationParams
from beaksense.sim.stepped import ObjectModel, SampleReader, SteppedBeak

#: Faults of the FE board on a pty (``emulate --model fe --faults ...``); the host's own
#: (a reader that stalls) only in the loopback, where the host runs in the same process.
CONTROL_FAULT_KINDS: tuple[str, ...] = tuple(k for k in FAULT_KINDS if k not in HOST_FAULTS)
#: The FE board's motor angle at boot and the beak angle of the object's surface [rad]:
#: the simulator's defaults (15° and 10°) rounded, the object 33 µrad further closed than
#: the simulator's (touched 0.33 ms later in an approach at 0.1 rad/s).
BOARD_OPEN_ANGLE_RAD = 0.2618
BOARD_CONTACT_ANGLE_RAD = 0.1745


@dataclass
class FeBoardReport:
    """What the FE board did: samples sent, commands taken and refused, the true force.

    ``t_s``, ``force_n`` (largest true contact force over each sample interval, on the
    integrator's internal steps), ``force_true_n`` (the true contact force at the sample,
    as :attr:`beaksense.sim.closed_loop.ClosedLoopResult.force_true_n`), ``target_rad``
    and ``motor_rad`` have one entry per simulated sample (including the samples not sent
    during a stall).

    ``reads_without_command``: the board's reads, after its first command, at which no
    command line had come (the host's reply to the last sample missed it: the motor held
    its target for that period). ``commands_late``: commands taken at a read that took a
    newer one too — a reply that missed its read and came in with the next one; the motor
    then makes up two steps in one. Every such command still counts in
    ``commands_taken``.
    """

    sent: int = 0
    commands_taken: int = 0
    commands_rejected: dict[str, int] = field(default_factory=dict)
    commands_stale: int = 0
    commands_late: int = 0
    reads_without_command: int = 0
    commands_missing: int = 0
    commands_dropped: int = 0
    commands_ignored: int = 0
    commands_delayed: int = 0
    commands_duplicated: int = 0
    commands_reordered: int = 0
    watchdog_trips: int = 0
    resets: int = 0
    stalls: int = 0
    faults: list[str] = field(default_factory=list)
    first_contact_s: float | None = None
    t_s: list[float] = field(default_factory=list)
    force_n: list[float] = field(default_factory=list)
    force_true_n: list[float] = field(default_factory=list)
    target_rad: list[float] = field(default_factory=list)
    motor_rad: list[float] = field(default_factory=list)

    def to_json(self) -> dict:
        return {
            k: getattr(self, k)
            for k in (
                "sent",
                "commands_taken",
                "commands_rejected",
                "commands_stale",
                "commands_late",
                "reads_without_command",
                "commands_missing",
                "commands_dropped",
                "commands_ignored",
                "commands_delayed",
                "commands_duplicated",
                "commands_reordered",
                "watchdog_trips",
                "resets",
                "stalls",
                "faults",
                "first_contact_s",
                "t_s",
                "force_n",
                "force_true_n",
                "target_rad",
                "motor_rad",
            )
        }


class FeBoard:
    """The FE beak as a board, one sample period per :meth:`step` (no clock, no port).

    Parameters
    ----------
    cfg : SensorConfig
        The sensor (beam, gauges, calibration) and ``[control]`` (the motor's rate limit,
        the watchdog's timeout and opening rate).
    contact_point_m : float
        Where the object is, x_c [m].
    params : SimulationParams, optional
        Servo, damping, sensor noise (with its seed).
    faults : sequence of Fault
        Faults to inject (:data:`CONTROL_FAULT_KINDS`; the loopback also runs the host's).
    open_angle_rad, contact_angle_rad : float
        The motor angle at boot and the angle at which the beam touches the object [rad]
        (:data:`BOARD_OPEN_ANGLE_RAD`, :data:`BOARD_CONTACT_ANGLE_RAD`; to simulate the
        grasp the board runs, pass them to
        :func:`beaksense.sim.closed_loop.simulate_force_control`).
    obj : ObjectModel, optional
        The object's compliance (default rigid).
    boot_id : str
        What the ``B,`` line of a reset says.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        contact_point_m: float,
        *,
        params: SimulationParams | None = None,
        faults: Sequence[Fault] = (),
        open_angle_rad: float = BOARD_OPEN_ANGLE_RAD,
        contact_angle_rad: float = BOARD_CONTACT_ANGLE_RAD,
        obj: ObjectModel | None = None,
        boot_id: str = "fe-board",
        host_faults: bool = False,
    ) -> None:
        allowed = FAULT_KINDS if host_faults else CONTROL_FAULT_KINDS
        check_kinds([f.kind for f in faults], allowed, "the FE board")
        self.cfg = cfg
        self.params = params if isinstance(params, SimulationParams) else SimulationParams()
        self.schedule = s = FaultSchedule(faults)
        self.period_s = T = cfg.estimator.sample_period_s
        self.boot_id = boot_id
        x0 = float(contact_point_m)

        def point_at(t_s: float) -> float:
            return object_point(s, t_s, x0)

        self.beak = SteppedBeak(
            cfg,
            self.params,
            theta_l_rad=-contact_angle_rad,
            initial_command_rad=open_angle_rad,
            contact_angle_rad=contact_angle_rad,
            contact_point_m=point_at if "object_moved" in s.kinds else x0,
            obj=obj,
        )
        self.reader = SampleReader(cfg, self.params)
        ctl = cfg.control
        self.motor = BoardMotor(
            ctl.max_rate_rad_s,
            ctl.release_rate_rad_s,
            ctl.command_timeout_s,
            open_angle_rad,
            T,
            open_angle_rad,
        )
        self.link: CommandLink[proto.CommandLine] = CommandLink(s, T)
        self.report = FeBoardReport(faults=[f.label for f in faults])
        self._framer = proto.LineFramer()
        self._inbox = b""
        self._sample = self.beak.initial_sample()
        self._seq = 0
        self._epoch_s = 0.0
        self._removed = False
        self._stalled = False
        self._angle = open_angle_rad
        self.index = 0

    @property
    def t_s(self) -> float:
        """Board time of the next sample [s]."""
        return self.index * self.period_s

    def step(self, incoming: bytes = b"") -> bytes:
        """One sample period: the bytes the host wrote since the last call in, the bytes
        the board writes out (its sample line; a ``B,`` line at a reset).
        :meth:`emit` then :meth:`advance`."""
        out = self.emit(incoming)
        self.advance()
        return out

    def emit(self, incoming: bytes = b"") -> bytes:
        """The board at its sample instant: reads the host's bytes, takes the commands,
        moves the motor's target and returns what it writes (its sample line; a ``B,``
        line at a reset). The beak's step to the next sample is :meth:`advance`, after the
        line is out (a real-time driver writes the line first, so that the FE step does not
        eat into the host's reply time)."""
        s, rep, motor = self.schedule, self.report, self.motor
        T = self.period_s
        t = self.t_s
        sample = self._sample
        s.note(t, motor.motor_rad, sample.contact_fraction > 0.0)
        if rep.first_contact_s is None and self.beak.first_contact_time_s is not None:
            rep.first_contact_s = self.beak.first_contact_time_s
        if not self._removed and s.fired("object_removed", t):
            self.beak.remove_object(t)
            self._removed = True
        stalled = s.active("stall", t)
        forced = s.active("watchdog", t)
        out = b""
        if s.active("reset", t, T):
            out += proto.encode_boot(self.boot_id)
            self._seq, self._epoch_s = 0, t
            motor.reset(t)
        if stalled and not self._stalled:
            rep.stalls += 1  # the board hangs: reads nothing, sends nothing
        self._stalled = stalled
        self._inbox += incoming
        if not stalled:
            data, self._inbox = self._inbox, b""
            for line in self._framer.feed(data) if data else []:
                cmd = proto.parse_command(line)
                if isinstance(cmd, str):
                    rep.commands_rejected[cmd] = rep.commands_rejected.get(cmd, 0) + 1
                else:
                    self.link.send(cmd, t - 0.5 * T)  # written after the last sample
            arrived = self.link.receive(t)
            if not arrived and rep.commands_taken > 0:
                rep.reads_without_command += 1  # no reply to the last sample in time
            taken = 0
            for cmd in arrived:
                taken += motor.take(cmd.seq, cmd.target_rad, t, forced)
            if taken > 1:  # all but the newest missed the read before this one
                rep.commands_late += taken - 1
        self._angle = motor.advance(t, stalled, forced)
        rep.t_s.append(t)
        rep.force_n.append(sample.force_peak_n)
        rep.force_true_n.append(sample.contact_force_n)
        rep.target_rad.append(motor.target_rad)
        rep.motor_rad.append(sample.theta_motor_rad)
        if not stalled:
            cfg = self.cfg
            g1, g2, tm, tl = self.reader.read(sample, self.beak.theta_l_rad)
            g1, g2 = sensor_faults(s, t, T, g1, g2, cfg.gauges.range_nm)
            r1, r2, counts = si_to_raw(cfg.calibration, g1, g2, tm)
            t_us = round((t - self._epoch_s) * 1e6)
            out += proto.encode_sample(
                self._seq, t_us, repr(r1), repr(r2), round(counts), repr(tl * 1e3)
            )
            rep.sent += 1
            self._seq += 1
        self._count()
        return out

    def advance(self) -> None:
        """The beak's step to the next sample, the motor moving to the angle :meth:`emit`
        set."""
        self._sample = self.beak.advance(self._angle)
        self.index += 1

    def _count(self) -> None:
        rep, c, link = self.report, self.motor.counters, self.link
        rep.commands_taken, rep.commands_stale = c.taken, c.stale
        rep.commands_missing, rep.commands_ignored = c.missing, c.ignored
        rep.watchdog_trips, rep.resets = c.watchdog_trips, c.resets
        rep.commands_dropped, rep.commands_delayed = link.dropped, link.delayed
        rep.commands_duplicated, rep.commands_reordered = link.duplicated, link.reordered


def emulate_fe(
    cfg: SensorConfig,
    link: str | Path,
    contact_point_m: float,
    duration_s: float,
    *,
    params: object | None = None,
    faults: Sequence[Fault] = (),
    open_angle_rad: float = BOARD_OPEN_ANGLE_RAD,
    contact_angle_rad: float = BOARD_CONTACT_ANGLE_RAD,
    obj: ObjectModel | None = None,
    connect_timeout_s: float = 30.0,
    drain_s: float = 0.3,
    ready_file: str | Path | None = None,
) -> FeBoardReport:
    """Run the FE beak in real time as a sensor board with a commanded motor, on a pty.

    Every sample period the board reads the command lines the host wrote
    (:func:`beaksense.io.protocol.parse_command`; a command is taken if its checksum is
    right and its ``seq`` is above the last one taken), moves the motor toward the target at
    most ``[control] max_rate_rad_s`` (the motor's own speed limit), sends the sample line
    and then advances the FE beak one sample (:class:`FeBoard`: :meth:`FeBoard.emit`, the
    write, :meth:`FeBoard.advance`), so the host has the whole period to reply. A command
    taken at one sample acts from the next: one sample of delay. A reply that misses the
    next read is taken with the one after it and counted in ``commands_late``.

    Safe state: with no command taken for ``[control] command_timeout_s`` after the first one,
    the board's watchdog opens the beak at ``release_rate_rad_s`` to the open angle (it never
    pushes on its own). ``faults``: :data:`CONTROL_FAULT_KINDS` (after a ``reset`` the board
    takes no command for :data:`RESET_QUIET_SAMPLES` samples).
    """
    sim_params = params if isinstance(params, SimulationParams) else SimulationParams()
    # the first step loads the step kernel (numba's cache, LAPACK): take it on a spare
    # board before a reader waits, so that samples come at their period from the first
    FeBoard(cfg, contact_point_m, params=sim_params).step()
    board = FeBoard(
        cfg,
        contact_point_m,
        params=sim_params,
        faults=faults,
        open_angle_rad=open_angle_rad,
        contact_angle_rad=contact_angle_rad,
        obj=obj,
    )
    T = board.period_s
    n = max(1, math.ceil(duration_s / T))
    dev = PtyDevice(link)
    os.set_blocking(dev.master, False)
    if ready_file is not None:
        Path(ready_file).write_text(str(os.readlink(link)) + "\n")
    if not dev.wait_for_reader(connect_timeout_s):
        dev.close()
        raise DeviceTimeoutError(f"no reader opened {link} within {connect_timeout_s} s")
    start = time.monotonic()
    for i in range(n):
        delay = start + i * T - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        data = b""
        with contextlib.suppress(BlockingIOError, OSError):
            data = os.read(dev.master, 65536)
        out = board.emit(data)
        if out:
            dev.write(out)  # the sample goes out at its instant, then the FE step
        board.advance()
    time.sleep(drain_s)
    dev.close()
    return board.report


@dataclass
class LoopbackResult:
    """A loopback run: the board's report and the host's session."""

    report: FeBoardReport
    session: Any
    messages: list[str]


def run_loopback(
    cfg: SensorConfig,
    contact_point_m: float,
    force_n: float,
    duration_s: float,
    *,
    host_cfg: SensorConfig | None = None,
    params: SimulationParams | None = None,
    faults: Sequence[Fault] = (),
    hold_s: float = math.inf,
    approach_after_s: float = 0.3,
    obj: ObjectModel | None = None,
    host_latency_s: float = 0.001,
) -> LoopbackResult:
    """The live force loop in one process on a simulated clock: :class:`FeBoard` ↔ the
    host's :class:`beaksense.control.live.ControlledSession` (reader, pipeline, controller,
    protocol).

    Each sample period the board runs, its bytes reach the host ``host_latency_s`` later
    (the host's clock), the host reads them, ticks and writes its commands, which the board
    reads at its next period. A ``reader_stall`` fault pauses the host (no read, no tick,
    no command) for its window; what the board sent meanwhile reaches it at once after.

    Parameters
    ----------
    cfg : SensorConfig
        The board's sensor and ``[control]``.
    host_cfg : SensorConfig, optional
        The host's configuration (default ``cfg``).
    force_n, hold_s, approach_after_s
        As ``beaksense live --control force --force-n --hold-s --approach-after``.
    """

    board = FeBoard(cfg, contact_point_m, params=params, faults=faults, obj=obj, host_faults=True)
    clock = {"now": 0.0}
    messages: list[str] = []
    session = ControlledSession(
        host_cfg or cfg,
        force_n,
        hold_s,
        approach_after_s,
        echo=messages.append,
        clock=lambda: clock["now"],
    )
    T = board.period_s
    n = max(1, math.ceil(duration_s / T))
    to_board = b""
    to_host = b""
    for _ in range(n):
        t = board.t_s
        to_host += board.step(to_board)
        to_board = b""
        clock["now"] = t + host_latency_s
        if board.schedule.active("reader_stall", t):
            continue  # the host is paused: nothing read, nothing sent
        if to_host:
            session.feed(to_host)
            to_host = b""
        session.tick()
        to_board = session.outgoing()
    session.finish()
    return LoopbackResult(board.report, session, messages)


__all__ = [
    "BOARD_CONTACT_ANGLE_RAD",
    "BOARD_OPEN_ANGLE_RAD",
    "CONTROL_FAULT_KINDS",
    "RESET_QUIET_SAMPLES",
    "FeBoard",
    "FeBoardReport",
    "LoopbackResult",
    "emulate_fe",
    "run_loopback",
]
