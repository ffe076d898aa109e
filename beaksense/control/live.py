"""Force control on a live board: samples in, one command line out per sample.

:class:`ControlledSession` wraps :class:`beaksense.runner.LiveSession` (reader, recorder,
streaming pipeline): after each accepted sample it runs the :class:`GraspController` on the
pipeline's estimate and queues the command line
(:func:`beaksense.io.protocol.encode_command`) that :func:`beaksense.io.live.run_serial`
writes back to the port.

Faults end in the safe state — the controller releases (opens at the release rate) and
never pushes without a fresh valid estimate:

* **board reset** (a ``B,`` line or ``seq`` back to 0): the pipeline's contact is stale, so
  the controller releases;
* **stalled board** (no sample for ``stall_timeout_s``): the host sends the open angle as
  the target on every tick until samples come back, then the release continues from them;
* **lost command lines**: the board holds its last target, and after
  ``[control] command_timeout_s`` without a command its watchdog opens the beak (board
  side, :func:`beaksense.sim.board.emulate_fe`); the host sees the force fall and, if the
  contact is lost, releases.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

from beaksense.config import SensorConfig
from beaksense.control.grasp import ControlSettings, GraspController, pipeline_config
from beaksense.io import protocol as proto

#: Host side: no sample for this long is a stalled board [s].
STALL_TIMEOUT_S = 0.1


class ControlledSession:
    """A live session that regulates the grasp force through the board's motor command.

    Parameters
    ----------
    cfg : SensorConfig
        ``[control]`` for the controller; the pipeline runs with the fixed impact rule
        (:func:`beaksense.control.grasp.pipeline_config`).
    force_n : float
        Setpoint F_ref [N].
    hold_s : float
        Release this long after the impact was detected [s] (``inf``: hold until the end).
    approach_after_s : float
        Start the approach this long after the first sample (the pipeline learns the gauge
        offsets in the meantime) [s].
    recorder, echo
        As :class:`beaksense.runner.LiveSession`.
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
    ) -> None:
        from beaksense.estimation.pipeline import StreamingPipeline
        from beaksense.runner import LiveSession

        run_cfg = pipeline_config(cfg)
        self.cfg = run_cfg
        self.echo = echo or (lambda _s: None)
        self.live = LiveSession(
            run_cfg, recorder, self.echo, pipeline=StreamingPipeline(run_cfg), sinks=sinks
        )
        self.settings = ControlSettings.from_config(run_cfg, force_n=force_n)
        self.controller: GraspController | None = None
        self.hold_s = hold_s
        self.approach_after_s = approach_after_s
        self.stall_timeout_s = stall_timeout_s
        self._out: list[bytes] = []
        self._seq = 0
        self._t0: float | None = None
        self._detect_t: float | None = None
        self._started = False
        self._resets = 0
        self._last_sample = time.monotonic()
        self._last_t = math.nan
        self.stalled = 0
        self.log: list[tuple[float, float, float, float, int]] = []  # t, F̂, x̂, cmd, mode
        self.faults: list[str] = []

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
        for sample in live.reader.feed(data):
            live.runner.push(sample)
            if sample.board is None:  # a gap marker: no command for it
                continue
            self._last_sample = time.monotonic()
            self._last_t = sample.t
            ctrl = self.controller
            t, tm = sample.t, sample.theta_m
            if ctrl is None:
                ctrl = self.controller = GraspController(self.settings, tm)
                self._t0 = t
            if self.stats.resets != self._resets:
                self._resets = self.stats.resets
                self._fault("board_reset", t)
            t0 = t if self._t0 is None else self._t0
            if not self._started and t - t0 >= self.approach_after_s:
                ctrl.start()
                self._started = True
            was = ctrl.mode
            cmd = ctrl.step_pipeline(pipe, tm)
            if was == 1 and ctrl.mode == 2:
                self._detect_t = t
                self.echo(f"impact detected at t = {t:.3f} s: regulating to {ctrl.reference_n} N")
            if self._detect_t is not None and t - self._detect_t >= self.hold_s and ctrl.mode == 2:
                ctrl.release()
                self.echo(f"release requested at t = {t:.3f} s")
            if ctrl.fault and ctrl.fault not in self.faults:
                self.faults.append(ctrl.fault)
                self.echo(f"release: {ctrl.fault} at t = {t:.3f} s")
            self.log.append((t, pipe.force_n, pipe.contact_point_m, cmd, int(ctrl.mode)))
            self._send(cmd)
        self.stats.events = len(pipe.events)

    def _fault(self, kind: str, t: float) -> None:
        self.faults.append(kind)
        self.echo(f"fault: {kind} at t = {t:.3f} s; releasing")
        if self.controller is not None:
            self.controller.release(kind)

    def tick(self) -> None:
        """Called by the read loop between reads: a stalled board gets the open target."""
        ctrl = self.controller
        if ctrl is None or ctrl.mode == 0:
            return
        if time.monotonic() - self._last_sample > self.stall_timeout_s:
            if "board_stalled" not in self.faults:
                self.faults.append("board_stalled")
                self.echo(
                    f"fault: no sample for {self.stall_timeout_s:g} s after t = "
                    f"{self._last_t:.3f} s (board stalled or gone); releasing"
                )
                ctrl.release("board_stalled")
                self.stalled += 1
            self._send(self.settings.open_angle_rad)

    def outgoing(self) -> bytes:
        """The command lines queued since the last call."""
        out = b"".join(self._out)
        self._out.clear()
        return out

    def flush(self) -> None:
        """Acknowledge the recorder."""
        self.live.flush()

    def status_line(self) -> str:
        """The live session's status line (counters), for the read loop."""
        return self.live.status_line()

    def finish(self) -> list[Any]:
        """Close the open event; return all events."""
        return self.live.finish()

    @property
    def commands_sent(self) -> int:
        """Command lines queued so far."""
        return self._seq

    def summary_json(self, events: list[Any]) -> str:
        """The live session's counters and events plus the control log, as JSON."""
        import json

        doc = json.loads(self.live.summary_json(events))
        doc["control"] = {
            "force_n": self.settings.force_n,
            "regulated_force_n": self.regulated_force_n(),
            "commands": self._seq,
            "faults": self.faults,
            "log": [[r if r == r else None for r in row] for row in self.log],
        }
        return json.dumps(doc)

    def regulated_force_n(self, last_s: float = 0.5) -> float:
        """Mean estimated force over the last ``last_s`` in contact mode (nan if none)."""
        rows = [r for r in self.log if r[4] == 2 and r[1] == r[1]]
        if not rows:
            return math.nan
        t_end = rows[-1][0]
        sel = [r[1] for r in rows if r[0] >= t_end - last_s]
        return sum(sel) / len(sel)


__all__ = ["STALL_TIMEOUT_S", "ControlledSession"]
