"""Force control on a live board: samples in, one command line out per sample.

:class:`ControlledSession` wraps :class:`beaksense.runner.LiveSession` (reader, recorder,
streaming pipeline): after each accepted sample it runs the grasp
(:class:`beaksense.control.host.GraspHost`: the controller, its requests and the link's
faults) on the pipeline's estimate and queues the command line
(:func:`beaksense.io.protocol.encode_command`) that :func:`beaksense.io.live.run_serial`
writes back to the port.

Faults end in the safe state — the controller resynchronises on the board-reported motor
angle and opens from there, and never pushes without a fresh valid estimate:

* **board reset** (a ``B,`` line or ``seq`` back to 0): the pipeline's contact is stale, so
  the controller releases;
* **stalled board** (no sample for ``stall_timeout_s``): the controller releases, and the
  host goes on sending the release's commands (opening at the release rate by the host's
  clock) until samples come back;
* **one late reply** (the host read a sample late, or wrote its reply late: it left after
  the board's next read, by the host's clock on the board's — :class:`ReplyTiming`): the
  board takes it with the next one and only the newer counts, so the next command steps
  from the one before the late one (:meth:`beaksense.control.grasp.GraspController.
  command_missed`) and the motor, which stood still a period, does not make up two closing
  steps in one;
* **lost, late, reordered command lines, the board's watchdog, a reader that fell behind**:
  the reported angle leaves the span of the last commands, and the controller
  resynchronises on it (:class:`beaksense.control.safety.MotorTracker`); after
  ``[control] command_timeout_s`` without a command the board's own watchdog opens the
  beak (:class:`beaksense.sim.faults.BoardMotor`).

The host's clock is ``clock`` (default :func:`time.monotonic`): the in-process loopback
(:func:`beaksense.sim.board.run_loopback`) passes its simulated time, so a run does not
depend on the machine's load.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

from beaksense.config import SensorConfig
from beaksense.control.grasp import ControlSettings, GraspController, pipeline_config
from beaksense.control.host import STALL_TIMEOUT_S, GraspHost
from beaksense.estimation.pipeline import StreamingPipeline
from beaksense.io import protocol as proto
from beaksense.runner import LiveSession

#: The host's clock less the board's may rise this fast [s/s] (crystals of 100 ppm, a
#: latency that grows): the lowest offset seen leaks upward at this rate.
OFFSET_LEAK_S_PER_S = 1e-3


class ReplyTiming:
    """Did a reply leave the host after the board's next read?

    The board reads the host's lines at each sample instant t_k and writes sample k right
    after, so a reply to sample k that leaves the host at or after t_k + T is late: the
    board takes it with the next one. The host maps its clock on the board's with the
    lowest (host clock at a sample's arrival − the sample's board time) seen — the
    transport's latency floor plus the two clocks' offset, leaking upward at
    :data:`OFFSET_LEAK_S_PER_S` — so a reply it calls late left at least that floor after
    the board's read: it is late, whatever the link's latency. A reply delayed on its way
    after it left in time is not seen here (the reported angle shows it two samples on).

    Parameters
    ----------
    sample_period_s : float
        T [s].
    """

    __slots__ = ("_last_t", "_offset_s", "period_s")

    def __init__(self, sample_period_s: float) -> None:
        self.period_s = float(sample_period_s)
        self._offset_s = math.inf
        self._last_t = math.nan

    def arrived(self, t_s: float, now_s: float) -> None:
        """A sample of board time ``t_s`` reached the host at ``now_s`` [s]."""
        off = self._offset_s
        dt = t_s - self._last_t
        if off != math.inf and dt > 0.0:
            off += OFFSET_LEAK_S_PER_S * dt
        d = now_s - t_s
        self._offset_s = d if d < off else off
        self._last_t = t_s

    def late(self, t_s: float, now_s: float) -> bool:
        """True if a reply to the sample of board time ``t_s`` leaving at ``now_s`` misses
        the board's next read."""
        return now_s - self._offset_s >= t_s + self.period_s


class ControlledSession:
    """A live session that regulates the grasp force through the board's motor command.

    Parameters
    ----------
    cfg : SensorConfig
        ``[control]`` and ``[estimator]`` (the servo's compliance among them) for the
        controller, exactly as the simulator uses them; the pipeline runs with the fixed
        impact rule (:func:`beaksense.control.grasp.pipeline_config`).
    force_n : float
        Setpoint F_ref [N].
    hold_s : float
        Release this long after the impact was detected [s] (``inf``: hold until the end).
    approach_after_s : float
        Start the approach this long after the first sample (the pipeline learns the gauge
        offsets in the meantime) [s].
    recorder, echo, sinks
        As :class:`beaksense.runner.LiveSession`.
    stall_timeout_s : float
        No sample for this long (host clock) is a stalled board [s].
    clock : callable
        The host's clock [s].
    """

    def __init__(
        self,
        cfg: SensorConfig,
        force_n: float,
        hold_s: float = math.inf,
        approach_after_s: float = 0.3,
        recorder: Any = None,
        echo: Callable[[str], None] | None = None,
        stall_timeout_s: float = STALL_TIMEOUT_S,
        sinks: Sequence[Any] = (),
        clock: Callable[[], float] = time.monotonic,
    ) -> None:

        run_cfg = pipeline_config(cfg)
        self.cfg = run_cfg
        self.echo = echo or (lambda _s: None)
        self.clock = clock
        self.live = LiveSession(
            run_cfg, recorder, self.echo, pipeline=StreamingPipeline(run_cfg), sinks=sinks
        )
        self.settings = ControlSettings.from_config(run_cfg, force_n=force_n)
        self.host = GraspHost(self.settings, hold_s, approach_after_s, stall_timeout_s, self.echo)
        self.stall_timeout_s = stall_timeout_s
        self._out: list[bytes] = []
        self._seq = 0
        self._resets = 0
        self.timing = ReplyTiming(run_cfg.estimator.sample_period_s)
        #: Replies the host knows were late (they left after the board's next read), and
        #: of those the ones whose closing step the next command did not stack on.
        self.replies_late = 0
        self.replies_unstacked = 0
        self._queued_t: float | None = None  # board time of the queued reply's sample
        self._last_late = False  # the last reply out left after the board's next read

    @property
    def controller(self) -> GraspController | None:
        """The grasp controller (made at the first sample)."""
        return self.host.controller

    @property
    def faults(self) -> list[str]:
        """Every fault so far, in order."""
        return self.host.faults

    @property
    def log(self) -> list[tuple[float, float, float, float, int]]:
        """(t, F̂, x̂_c, command, mode) per sample."""
        return self.host.log

    @property
    def stats(self) -> Any:
        """The reader's counters (``LiveStats``)."""
        return self.live.stats

    def _send(self, target_rad: float) -> None:
        self._out.append(proto.encode_command(self._seq, target_rad))
        self._seq += 1

    def feed(self, data: bytes) -> None:
        """Process received bytes; queue one command per accepted sample."""
        live = self.live
        pipe = live.pipeline
        host = self.host
        samples = live.reader.feed(data)
        # more than two samples at once: a reader that stalled; its burst goes through the
        # controller sample by sample (the link check judges it), no late reply is undone
        burst = sum(1 for s in samples if s.board is not None) > 2
        for sample in samples:
            live.runner.push(sample)
            if sample.board is None:  # a gap marker: no command for it
                continue
            now = self.clock()
            self.timing.arrived(sample.t, now)
            if self.stats.resets != self._resets:
                self._resets = self.stats.resets
                host.board_reset(sample.t)
            # the reply to the last sample is late if it has not left yet (this sample
            # came after the board's read) or if it left after that read
            if self._queued_t is not None or self._last_late:
                self.replies_late += 1
                self._last_late = False
                if not burst and host.command_missed() > 0.0:
                    self.replies_unstacked += 1
            self._send(host.sample(sample.t, sample.theta_m, pipe, now))
            self._queued_t = sample.t
        self.stats.events = len(pipe.events)

    def tick(self) -> None:
        """Called by the read loop between reads: a stalled board gets the release's
        commands."""
        cmd = self.host.tick(self.clock())
        if cmd is not None:
            self._send(cmd)

    def outgoing(self) -> bytes:
        """The command lines queued since the last call (written now: the host's clock
        says whether the newest reply leaves after the board's next read)."""
        if self._queued_t is not None:
            self._last_late = self.timing.late(self._queued_t, self.clock())
            self._queued_t = None
        out = b"".join(self._out)
        self._out.clear()
        return out

    def flush(self) -> None:
        """Acknowledge the recorder."""
        self.live.flush()

    def status_line(self) -> str:
        """The live session's status line (counters, and the setpoint's cap if any)."""
        line = self.live.status_line()
        if self.host.cap_reason:
            line += f"; {self.host.status()}"
        return line

    def finish(self) -> list[Any]:
        """Close the open event; return all events."""
        return self.live.finish()

    @property
    def commands_sent(self) -> int:
        """Command lines queued so far."""
        return self._seq

    def summary_json(self, events: list[Any]) -> str:
        """The live session's counters and events plus the control log, as JSON."""

        doc = json.loads(self.live.summary_json(events))
        doc["control"] = {
            **self.host.summary(),
            "commands": self._seq,
            "replies_late": self.replies_late,
            "replies_unstacked": self.replies_unstacked,
        }
        return json.dumps(doc)

    def regulated_force_n(self, last_s: float = 0.5) -> float:
        """Mean estimated force over the last ``last_s`` in contact mode (nan if none)."""
        return self.host.regulated_force_n(last_s)


__all__ = ["OFFSET_LEAK_S_PER_S", "STALL_TIMEOUT_S", "ControlledSession", "ReplyTiming"]
