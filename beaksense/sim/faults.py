"""Faults of the closed loop, and the board's motor side that most of them act on.

One fault plan serves both harnesses of the force loop: the closed-loop simulator
(:func:`beaksense.sim.closed_loop.simulate_force_control`, commands handed over directly)
and the FE board (:class:`beaksense.sim.board.FeBoard`: ``beaksense emulate --model fe``
on a pty, and in process through :func:`beaksense.sim.board.run_loopback`), so a fault
means the same in both.

Fault kinds (:data:`FAULT_KINDS`), each injected once for a window of time:

* the command link, host → board (:class:`CommandLink`): ``lost_commands`` (every command
  dropped), ``late_commands`` (each delivered :data:`LATE_SAMPLES` sample periods late),
  ``duplicated_commands`` (each delivered twice), ``reordered_commands`` (consecutive
  commands swapped in pairs);
* the board (:class:`BoardMotor`): ``stall`` (the board hangs: no sample sent, no command
  read, the motor holds), ``reset`` (it reboots: the command ``seq`` forgotten, the motor
  held where it is), ``watchdog`` (its watchdog trips on its own: it opens at the release
  rate and ignores commands for the window);
* the host: ``reader_stall`` (the host's reader pauses: the samples of the window reach it
  in one burst at its end, and no command goes out meanwhile);
* the sensors: ``invalid_estimates`` (both gauges pinned at their full scale ``[gauges]
  range_nm`` for 1 s, longer than ``[control] invalid_hold_s``: every estimate invalid),
  ``saturation`` (gauge 1 pinned at full scale for 0.3 s), ``wild_sample`` (one sample of
  gauge 1 off by half its full scale, inside the range: nothing flags it);
* the object: ``object_removed`` (it is gone from then on), ``object_moved`` (it slides
  :data:`OBJECT_MOVE_M` towards the hub along the beak in :data:`OBJECT_MOVE_S`).

A fault is placed in a *phase* of the grasp (:data:`FAULT_PHASES`): ``approach`` is
:data:`APPROACH_OFFSET_S` after the motor started to close, ``impact`` the first true
contact, ``hold`` :data:`HOLD_OFFSET_S` after it — or at a fixed time. The harness tells the
schedule when the motor moved and when the contact came (:class:`FaultSchedule`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Generic, TypeVar

from beaksense.errors import UsageError

LINK_FAULTS: tuple[str, ...] = (
    "lost_commands",
    "late_commands",
    "duplicated_commands",
    "reordered_commands",
)
BOARD_FAULTS: tuple[str, ...] = ("stall", "reset", "watchdog")
HOST_FAULTS: tuple[str, ...] = ("reader_stall",)
SENSOR_FAULTS: tuple[str, ...] = ("invalid_estimates", "saturation", "wild_sample")
OBJECT_FAULTS: tuple[str, ...] = ("object_removed", "object_moved")
#: Every fault kind, in the order of the fault matrix.
FAULT_KINDS: tuple[str, ...] = (
    *LINK_FAULTS,
    *BOARD_FAULTS,
    *HOST_FAULTS,
    *SENSOR_FAULTS,
    *OBJECT_FAULTS,
)
FAULT_PHASES: tuple[str, ...] = ("approach", "impact", "hold")
#: Length of each fault's window [s] (``reset``, ``wild_sample``: one sample; the object
#: faults last to the end).
DEFAULT_DURATION_S: dict[str, float] = {
    **dict.fromkeys(LINK_FAULTS, 0.5),
    **dict.fromkeys(BOARD_FAULTS, 0.5),
    "reader_stall": 0.5,
    "invalid_estimates": 1.0,
    "saturation": 0.3,
    "wild_sample": 0.0,
    "reset": 0.0,
    **dict.fromkeys(OBJECT_FAULTS, math.inf),
}
#: ``approach``: this long after the motor started closing [s] (the contact comes about
#: 0.9 s after it at the default approach).
APPROACH_OFFSET_S = 0.3
#: ``hold``: this long after the first contact [s].
HOLD_OFFSET_S = 0.8
#: ``late_commands``: extra delay of each command [sample periods].
LATE_SAMPLES = 4
#: ``object_moved``: the object slides this far along the beak, towards the hub [m], in
#: OBJECT_MOVE_S [s] (0.1 m/s: a slip; an instant 5 mm jump would be a 1 m/s blow within
#: one sample, which no controller acting on the motor could soften).
OBJECT_MOVE_M = 0.005
OBJECT_MOVE_S = 0.05
#: ``wild_sample``: gauge 1's error, as a fraction of the full scale ``range_nm``.
WILD_FRACTION = 0.5
#: The motor counts as started once it closed this far below its first angle [rad].
MOTION_START_RAD = 1e-3


@dataclass(frozen=True)
class Fault:
    """One injected fault.

    Attributes
    ----------
    kind : str
        One of :data:`FAULT_KINDS`.
    phase : str, optional
        One of :data:`FAULT_PHASES` (the window starts there); or give ``at_s``.
    at_s : float, optional
        Start of the window [s] on the harness's clock (board time).
    duration_s : float, optional
        Length of the window [s] (default :data:`DEFAULT_DURATION_S`).
    """

    kind: str
    phase: str | None = None
    at_s: float | None = None
    duration_s: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise UsageError(f"unknown fault {self.kind!r}; known: {', '.join(FAULT_KINDS)}")
        if (self.phase is None) == (self.at_s is None):
            raise UsageError(f"fault {self.kind}: give a phase or a time, not both or neither")
        if self.phase is not None and self.phase not in FAULT_PHASES:
            raise UsageError(
                f"fault {self.kind}: unknown phase {self.phase!r}; known: {', '.join(FAULT_PHASES)}"
            )
        if self.at_s is not None and not (math.isfinite(self.at_s) and self.at_s >= 0):
            raise UsageError(f"fault {self.kind}: time {self.at_s} s must be >= 0")
        d = self.duration_s
        if d is not None and not (d >= 0):
            raise UsageError(f"fault {self.kind}: duration {d} s must be >= 0")

    @property
    def length_s(self) -> float:
        """The window's length [s]."""
        return DEFAULT_DURATION_S[self.kind] if self.duration_s is None else self.duration_s

    @property
    def label(self) -> str:
        """``kind@phase`` or ``kind@T``."""
        return f"{self.kind}@{self.phase if self.phase is not None else f'{self.at_s:g}'}"


def parse_faults(text: str, default_at_s: float = 1.5) -> list[Fault]:
    """``KIND[@WHEN][:SECONDS],...`` → faults; WHEN is a phase or a time [s]
    (default ``default_at_s``), SECONDS the window's length.

    Raises
    ------
    UsageError
        An unknown kind or phase, or a time or length that is not a number >= 0.
    """
    out = []
    for item in (f.strip() for f in text.split(",")):
        if not item:
            continue
        head, _, length = item.partition(":")
        kind, _, when = head.partition("@")
        try:
            duration = float(length) if length else None
            if when in FAULT_PHASES:
                out.append(Fault(kind, phase=when, duration_s=duration))
            else:
                at = float(when) if when else default_at_s
                out.append(Fault(kind, at_s=at, duration_s=duration))
        except ValueError:
            raise UsageError(
                f"fault {item!r}: KIND[@PHASE|@SECONDS][:SECONDS], phases {', '.join(FAULT_PHASES)}"
            ) from None
    return out


class FaultSchedule:
    """The windows of a plan on the harness's clock, placed as the run goes.

    The harness calls :meth:`note` every sample with the motor angle and whether the beam
    touches the object; a phase-placed fault gets its start from them.
    """

    def __init__(self, faults: Iterable[Fault] = ()) -> None:
        self.faults: tuple[Fault, ...] = tuple(faults)
        self._start: dict[int, float] = {
            i: f.at_s for i, f in enumerate(self.faults) if f.at_s is not None
        }
        self.motion_s: float | None = None
        self.contact_s: float | None = None
        self._first_motor: float | None = None
        self.kinds = frozenset(f.kind for f in self.faults)

    def note(self, t_s: float, motor_rad: float, in_contact: bool) -> None:
        """Tell the schedule the motor angle and the contact at time t."""
        if self._first_motor is None:
            self._first_motor = motor_rad
        if self.motion_s is None and motor_rad < self._first_motor - MOTION_START_RAD:
            self.motion_s = t_s
            self._place("approach", t_s + APPROACH_OFFSET_S)
        if self.contact_s is None and in_contact:
            self.contact_s = t_s
            self._place("impact", t_s)
            self._place("hold", t_s + HOLD_OFFSET_S)

    def _place(self, phase: str, at_s: float) -> None:
        for i, f in enumerate(self.faults):
            if f.phase == phase:
                self._start[i] = at_s

    def window(self, kind: str) -> tuple[float, float] | None:
        """[start, end) of ``kind``'s window, None while unplaced (or not planned)."""
        for i, f in enumerate(self.faults):
            if f.kind == kind and i in self._start:
                a = self._start[i]
                return a, a + f.length_s
        return None

    def active(self, kind: str, t_s: float, period_s: float = 0.0) -> bool:
        """``kind`` acts at t: inside its window; a zero-length window acts on the one
        sample of period ``period_s`` that contains its start."""
        if kind not in self.kinds:
            return False
        w = self.window(kind)
        if w is None:
            return False
        a, b = w
        if b > a:
            return a - 1e-9 <= t_s < b - 1e-9
        return a - 1e-9 <= t_s < a + period_s - 1e-9

    def fired(self, kind: str, t_s: float) -> bool:
        """``kind``'s window has started by t."""
        w = self.window(kind) if kind in self.kinds else None
        return w is not None and t_s >= w[0] - 1e-9


T = TypeVar("T")


class CommandLink(Generic[T]):
    """The host → board command path, one delivery per board read.

    An item the host sends is delivered at the board's next read (:meth:`receive`), unless a
    link fault acts at the time it was sent: dropped (``lost_commands``), held back
    :data:`LATE_SAMPLES` reads (``late_commands``), delivered twice
    (``duplicated_commands``), or held until the next one is sent and delivered after it
    (``reordered_commands``).
    """

    def __init__(self, schedule: FaultSchedule, period_s: float) -> None:
        self.schedule = schedule
        self.period_s = period_s
        self._queue: list[tuple[float, int, T]] = []  # (due time, order, item)
        self._held: T | None = None
        self._order = 0
        self.dropped = 0
        self.delayed = 0
        self.duplicated = 0
        self.reordered = 0

    def _put(self, due_s: float, item: T) -> None:
        self._queue.append((due_s, self._order, item))
        self._order += 1

    def send(self, item: T, t_s: float) -> None:
        """The host sends ``item`` at time t (due at the first read after t)."""
        s = self.schedule
        due = t_s
        if s.active("lost_commands", t_s):
            self.dropped += 1
            return
        if s.active("late_commands", t_s):
            due = t_s + LATE_SAMPLES * self.period_s
            self.delayed += 1
        if s.active("reordered_commands", t_s):
            if self._held is None:
                self._held = item
                return
            self._put(due, item)
            self._put(due, self._held)
            self._held = None
            self.reordered += 1
            return
        self._put(due, item)
        if s.active("duplicated_commands", t_s):
            self._put(due, item)
            self.duplicated += 1
        if self._held is not None and not s.active("reordered_commands", t_s):
            self._put(due, self._held)  # the window ended on an odd item: it goes late
            self._held = None

    def receive(self, t_s: float) -> list[T]:
        """What reaches the board at its read at time t (sent before t), in arrival order."""
        due = [e for e in self._queue if e[0] < t_s - 1e-9]
        if not due:
            return []
        self._queue = [e for e in self._queue if e[0] >= t_s - 1e-9]
        due.sort(key=lambda e: (e[0], e[1]))
        return [e[2] for e in due]


@dataclass
class MotorCounters:
    """What the board's motor side did with the commands."""

    taken: int = 0
    stale: int = 0
    missing: int = 0
    ignored: int = 0
    watchdog_trips: int = 0
    resets: int = 0


#: After a reset the board takes no command for this many samples: a command still in
#: flight was computed before the host knew of the reset.
RESET_QUIET_SAMPLES = 4


@dataclass
class BoardMotor:
    """The board's motor: takes commands by ``seq``, moves at most ``max_rate`` toward the
    target, opens on its own when commands stop (docs/live-protocol.md).

    A command is taken if its ``seq`` is above the last one taken (a stale, repeated or
    overtaken command is ignored) and the board is not in the quiet time after a reset.
    With no command taken for ``command_timeout_s`` after the first one, the watchdog opens
    the beak at ``release_rate`` to ``open_angle_rad`` (it never closes on its own); a
    command taken ends it.

    Parameters
    ----------
    max_rate_rad_s, release_rate_rad_s, command_timeout_s : float
        ``[control]`` ``max_rate_rad_s``, ``release_rate_rad_s``, ``command_timeout_s``.
    open_angle_rad : float
        The angle the watchdog opens to.
    sample_period_s : float
    motor_rad : float
        Initial motor angle (and target).
    """

    max_rate_rad_s: float
    release_rate_rad_s: float
    command_timeout_s: float
    open_angle_rad: float
    sample_period_s: float
    motor_rad: float
    target_rad: float = math.nan
    counters: MotorCounters = field(default_factory=MotorCounters)
    _last_seq: int = -1
    _last_cmd_s: float | None = None
    _quiet_until_s: float = -math.inf
    _watchdog: bool = False

    def __post_init__(self) -> None:
        if self.target_rad != self.target_rad:
            self.target_rad = self.motor_rad

    @property
    def watchdog_open(self) -> bool:
        """The watchdog has the motor (opening, commands stopped)."""
        return self._watchdog

    def take(self, seq: int, target_rad: float, t_s: float, forced_open: bool = False) -> bool:
        """A command arrives at time t; True if it was taken."""
        c = self.counters
        if forced_open:
            c.ignored += 1
            return False
        if seq <= self._last_seq or t_s < self._quiet_until_s - 1e-9:
            c.stale += 1
            return False
        if self._last_seq >= 0:
            c.missing += seq - self._last_seq - 1
        self._last_seq = seq
        self.target_rad = float(target_rad)
        self._last_cmd_s = t_s
        self._watchdog = False
        c.taken += 1
        return True

    def reset(self, t_s: float) -> None:
        """The board reboots at t: forgets the command ``seq``, holds the motor."""
        self._last_seq, self._last_cmd_s, self._watchdog = -1, None, False
        self.target_rad = self.motor_rad
        self._quiet_until_s = t_s + RESET_QUIET_SAMPLES * self.sample_period_s
        self.counters.resets += 1

    def advance(self, t_s: float, stalled: bool = False, forced_open: bool = False) -> float:
        """The motor angle for the sample period from t (rate-limited toward the target;
        the watchdog's opening; held while ``stalled``)."""
        if stalled:
            return self.motor_rad
        motor = self.motor_rad
        late = self._last_cmd_s is not None and t_s - self._last_cmd_s > self.command_timeout_s
        if late or forced_open:
            if not self._watchdog:
                self.counters.watchdog_trips += 1
                self._watchdog = True
            step_open = self.release_rate_rad_s * self.sample_period_s
            self.target_rad = min(
                max(self.target_rad, motor) + step_open, max(self.open_angle_rad, motor)
            )
        m = self.max_rate_rad_s * self.sample_period_s
        step = self.target_rad - motor
        step = m if step > m else (-m if step < -m else step)
        self.motor_rad = motor + step
        return self.motor_rad


def pinned(value_nm: float, range_nm: float) -> float:
    """A gauge reading driven to its full scale, with the reading's sign (+ for 0)."""
    return range_nm if value_nm >= 0.0 else -range_nm


def sensor_faults(
    schedule: FaultSchedule,
    t_s: float,
    period_s: float,
    gamma1_nm: float,
    gamma2_nm: float,
    range_nm: float,
) -> tuple[float, float]:
    """The gauge readings (Γ1, Γ2) [N·m] with the sensor faults acting at t."""
    if schedule.active("invalid_estimates", t_s):
        return pinned(gamma1_nm, range_nm), pinned(gamma2_nm, range_nm)
    if schedule.active("saturation", t_s):
        gamma1_nm = pinned(gamma1_nm, range_nm)
    if schedule.active("wild_sample", t_s, period_s):
        gamma1_nm = gamma1_nm + WILD_FRACTION * range_nm
    return gamma1_nm, gamma2_nm


def object_point(schedule: FaultSchedule, t_s: float, contact_point_m: float) -> float:
    """x_c [m] with ``object_moved``: from its start the object slides
    :data:`OBJECT_MOVE_M` towards the hub at a constant speed over :data:`OBJECT_MOVE_S`."""
    w = schedule.window("object_moved") if "object_moved" in schedule.kinds else None
    if w is None or t_s < w[0]:
        return contact_point_m
    u = (t_s - w[0]) / OBJECT_MOVE_S
    return contact_point_m - OBJECT_MOVE_M * (u if u < 1.0 else 1.0)


def check_kinds(kinds: Sequence[str], allowed: Sequence[str], where: str) -> None:
    """Refuse fault kinds a harness cannot inject."""
    bad = [k for k in kinds if k not in allowed]
    if bad:
        raise UsageError(f"{where} cannot inject {', '.join(bad)}; it takes {', '.join(allowed)}")


__all__ = [
    "APPROACH_OFFSET_S",
    "BOARD_FAULTS",
    "DEFAULT_DURATION_S",
    "FAULT_KINDS",
    "FAULT_PHASES",
    "HOLD_OFFSET_S",
    "HOST_FAULTS",
    "LATE_SAMPLES",
    "LINK_FAULTS",
    "OBJECT_FAULTS",
    "OBJECT_MOVE_M",
    "OBJECT_MOVE_S",
    "RESET_QUIET_SAMPLES",
    "SENSOR_FAULTS",
    "WILD_FRACTION",
    "BoardMotor",
    "CommandLink",
    "Fault",
    "FaultSchedule",
    "MotorCounters",
    "check_kinds",
    "object_point",
    "parse_faults",
    "pinned",
    "sensor_faults",
]
