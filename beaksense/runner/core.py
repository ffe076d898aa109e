"""The runner and the sink protocol: source → pipeline → sinks, the one loop every command
and the live stream run.

A **source** gives samples, one at a time (a live board, ``iter_samples`` of a file) or in
blocks (``iter_blocks`` of a file, a whole :class:`~beaksense.recording.Recording`). The
**pipeline** turns them into phases, estimates and contact events:
:class:`~beaksense.estimation.pipeline.StreamingPipeline` for single samples,
:class:`~beaksense.estimation.pipeline.BatchPipeline` for blocks (same results). **Sinks**
consume the outcome through three calls (:class:`Sink`):

* ``on_sample(sample, out)`` after each sample: ``sample`` as the source gave it (its first
  five items are t, Γ1, Γ2, θm, θl), ``out`` the pipeline's view of it (``phase``,
  ``reason``, ``contact_point_m``, ``force_n``, ``residue_nm`` and the filtered signals);
* ``on_event(event)`` once per contact event, when it is released, or at the end for the
  open one;
* ``close()`` at the end.

A sink may also define ``on_block(block, result)`` to take a whole block at once; by
default the runner hands it the block's samples one by one (:class:`BaseSink`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any, Protocol, cast

from beaksense.estimation.pipeline import (
    BatchPipeline,
    ContactEvent,
    Phase,
    PipelineResult,
    StreamingPipeline,
)
from beaksense.recording import Recording

_RELEASED = Phase.RELEASED


class Sink(Protocol):
    """What the runner calls; see the module docstring."""

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        """After each sample."""

    def on_event(self, event: ContactEvent) -> None:
        """Once per contact event (released, or open at the end)."""

    def close(self) -> None:
        """At the end."""


class BaseSink:
    """A sink that does nothing; subclasses override what they need."""

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        """After each sample (nothing by default)."""

    def on_block(self, block: Recording, result: PipelineResult) -> None:
        """A block and its outputs; by default :meth:`on_sample` per sample."""
        view = _RowView(result)
        cols = (block.t, block.gamma1, block.gamma2, block.theta_m, block.theta_l)
        for i, sample in enumerate(zip(*(c.tolist() for c in cols), strict=True)):
            view.i = i
            self.on_sample(sample, view)

    def on_event(self, event: ContactEvent) -> None:
        """Once per contact event (nothing by default)."""

    def close(self) -> None:
        """At the end (nothing by default)."""


class _RowView:
    """One sample of a :class:`PipelineResult`, with the attributes of a pipeline."""

    current_event = None

    def __init__(self, result: PipelineResult) -> None:
        self._r, self.i = result, 0

    def __getattr__(self, name: str) -> Any:
        value = getattr(self._r, name)[self.i]
        return value.item() if hasattr(value, "item") else value


class Runner:
    """Feeds a pipeline from a source and hands its outcome to sinks.

    Parameters
    ----------
    pipeline : StreamingPipeline or BatchPipeline
        :meth:`push` needs the streaming one, :meth:`push_block` the batch one.
    sinks : sequence of sinks
    """

    def __init__(
        self, pipeline: StreamingPipeline | BatchPipeline, sinks: Sequence[Any] = ()
    ) -> None:
        self.pipeline = pipeline
        self.sinks = list(sinks)
        self._sample_sinks = [s.on_sample for s in self.sinks]
        self.n_samples = 0
        self.finished = False

    def push(self, sample: Sequence[Any]) -> Phase:
        """One sample (t, Γ1, Γ2, θm, θl, ...) through the streaming pipeline."""
        p = cast(StreamingPipeline, self.pipeline)  # push needs the streaming pipeline
        phase = p.update(sample[0], sample[1], sample[2], sample[3], sample[4])
        self.n_samples += 1
        for on_sample in self._sample_sinks:
            on_sample(sample, p)
        if phase == _RELEASED:  # a contact closes on the sample that turns RELEASED
            self._hand_out(p.take_closed_events())
        return phase

    def push_block(self, block: Recording) -> PipelineResult:
        """A block of samples through the batch pipeline; returns its outputs."""
        result = cast(BatchPipeline, self.pipeline).process(
            block.t, block.gamma1, block.gamma2, block.theta_m, block.theta_l
        )
        self.n_samples += len(block)
        for sink in self.sinks:
            if hasattr(sink, "on_block"):
                sink.on_block(block, result)
            else:
                BaseSink.on_block(sink, block, result)  # type: ignore[arg-type]
        self._hand_out(self.pipeline.take_closed_events())
        return result

    def _hand_out(self, events: Iterable[ContactEvent]) -> None:
        for event in events:
            for sink in self.sinks:
                sink.on_event(event)

    def run(self, source: Iterable[Any], blocks: bool) -> list[ContactEvent]:
        """Everything from ``source`` (blocks or samples), then :meth:`finish`."""
        push = self.push_block if blocks else self.push
        for item in source:
            push(item)
        return self.finish()

    def finish(self) -> list[ContactEvent]:
        """Close the open event (handed to the sinks), close the sinks; all events."""
        if self.finished:
            return self.pipeline.events
        self.finished = True
        events = self.pipeline.finish()
        self._hand_out(self.pipeline.take_closed_events())
        for sink in self.sinks:
            sink.close()
        return events
