"""The live session: the board's byte stream through the runner (:class:`LiveSession`),
with its terminal sink (:class:`EchoSink`) and its recorder's (:class:`RecorderSink`)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, cast

from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.estimation.gain_check import GainCheckSink
from beaksense.estimation.pipeline import ContactEvent, Phase, StreamingPipeline
from beaksense.runner.core import BaseSink, Runner

if TYPE_CHECKING:  # the live transport is imported by the live session only (start-up)
    from beaksense.io.live import LiveSample, LiveStats, Recorder

_VALID = Reason.VALID
_SETTLING, _ESTIMATING = Phase.SETTLING, Phase.ESTIMATING


class EchoSink(BaseSink):
    """Status lines for a terminal: impacts, an estimate every ``print_every_s``, events.

    Parameters
    ----------
    echo : callable
        Receives each line.
    print_every_s : float
        Interval between printed estimates while estimating [s].
    """

    def __init__(self, echo: Callable[[str], None], print_every_s: float = 0.5) -> None:
        self.echo = echo
        self.print_every_s = print_every_s
        self._last_phase = Phase.NO_DATA
        self._next_print = -math.inf

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        phase = out.phase
        if phase != self._last_phase:
            if phase == _SETTLING:
                event = out.current_event
                t = event.impact_time_s if event is not None else sample[0]
                self.echo(f"impact at t = {t:.3f} s")
            self._last_phase = phase
        t = sample[0]
        if phase == _ESTIMATING and out.reason == _VALID and t >= self._next_print:
            self._next_print = t + self.print_every_s
            self.echo(
                f"t = {t:.3f} s: x_c = {out.contact_point_m * 1e3:.1f} mm, "
                f"F_c = {out.force_n:.4f} N"
            )

    def on_event(self, e: ContactEvent) -> None:
        if e.release_time_s is not None:
            what = f"released at t = {e.release_time_s:.3f} s"
        else:
            what = "open at the end"
        if e.valid:
            assert e.contact_point_m is not None and e.force_n is not None
            self.echo(
                f"contact {what}: impact {e.impact_time_s:.3f} s, "
                f"x_c = {e.contact_point_m * 1e3:.1f} mm, F_c = {e.force_n:.4f} N"
            )
        else:
            self.echo(f"contact {what}: impact {e.impact_time_s:.3f} s, no valid estimate")


class RecorderSink(BaseSink):
    """Every sample a live board sent (not the gap markers) into a :class:`Recorder`."""

    def __init__(self, recorder: Recorder) -> None:
        self.recorder = recorder

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        board = getattr(sample, "board", None)
        if board is not None:  # a LiveSample
            self.recorder.add(sample[0], board, cast("LiveSample", sample).t_board_s)

    def close(self) -> None:
        self.recorder.close()


class LiveSession:
    """Bytes from the board in; samples recorded and run through the pipeline; events out.

    Feed with :meth:`feed`, acknowledge with :meth:`flush`, end with :meth:`finish`.

    Parameters
    ----------
    cfg : SensorConfig
    recorder : Recorder, optional
    echo : callable, optional
        Receives one human-readable line per contact event / estimate / status.
    print_every_s : float
        Interval between printed estimates while estimating.
    max_fill_samples : int
        At most this many NaN samples mark a gap for the pipeline.
    pipeline : StreamingPipeline, optional
        A (fresh or reset) pipeline to use instead of a new one.
    sinks : sequence of sinks, optional
        More sinks (e.g. an MCAP recorder or a live view) after the echo and recorder.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        recorder: Recorder | None = None,
        echo: Callable[[str], None] | None = None,
        print_every_s: float = 0.5,
        max_fill_samples: int = 200,
        pipeline: StreamingPipeline | None = None,
        sinks: Sequence[Any] = (),
    ) -> None:
        from beaksense.io.live import LiveReader  # start-up: only a live session needs it

        self.echo = echo or (lambda _s: None)
        self.reader = LiveReader(cfg, self.echo, max_fill_samples)
        self.recorder = recorder
        self.pipeline = pipeline if pipeline is not None else StreamingPipeline(cfg)
        # the gauges' gains against the beam's weight moment, as estimate checks a file:
        # a warning naming the gauge, once, as soon as the free motion tells
        self.gains = GainCheckSink(cfg, "live", self.echo)
        sink_list: list[Any] = [EchoSink(self.echo, print_every_s), self.gains]
        if recorder is not None:
            sink_list.append(RecorderSink(recorder))
        self.runner = Runner(self.pipeline, [*sink_list, *sinks])
        #: What the ``recorded``/``acknowledged``/``durable`` counters follow: the CSV
        #: recorder, else a recording sink (an MCAP recorder) among ``sinks``.
        self._counted: Any = recorder
        if recorder is None:
            self._counted = next((s for s in sinks if hasattr(s, "durable")), None)
        #: The recording sinks (an MCAP recorder) flushed with the recorder.
        self._flushed = [s for s in sinks if hasattr(s, "durable") and hasattr(s, "flush")]

    @property
    def stats(self) -> LiveStats:
        """The session's counters."""
        return self.reader.stats

    def status_line(self) -> str:
        """The reader's counters as one line (printed while running)."""
        return self.reader.status_line()

    def feed(self, data: bytes) -> None:
        """Process received bytes (any chunking); never raises on bad input."""
        push = self.runner.push
        for sample in self.reader.feed(data):
            push(sample)
        self.stats.events = len(self.pipeline.events)
        if self._counted is not None:
            self.stats.recorded = self._counted.recorded

    def flush(self) -> None:
        """Flush the recorder and the recording sinks (acknowledge what they hold, fsync on
        their cadence) and update the counters."""
        if self.recorder is not None:
            self.recorder.flush()
        for sink in self._flushed:
            sink.flush()
        if self._counted is not None:
            self._count_recorder()

    def _count_recorder(self) -> None:
        st, rec = self.stats, self._counted
        assert rec is not None
        st.recorded, st.acknowledged, st.durable = rec.recorded, rec.acknowledged, rec.durable

    def finish(self) -> list[ContactEvent]:
        """Close the open event and the recorder; return all events."""
        push = self.runner.push
        for sample in self.reader.finish():
            push(sample)
        events = self.runner.finish()
        self.stats.events = len(events)
        if self._counted is not None:
            self._count_recorder()
        return events

    def summary_json(self, events: list[ContactEvent]) -> str:
        """Counters, warnings (a gauge's gain) and events as one JSON document."""
        return json.dumps(
            {
                "stats": self.stats.to_json(),
                "warnings": list(self.gains.reported),
                "events": [e.to_json() for e in events],
            },
            allow_nan=False,
        )
