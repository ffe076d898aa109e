"""Source → pipeline → sinks: the one loop every command and the live stream run.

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
default the runner hands it the block's samples one by one.

This package re-exports every name of its modules, each with one job: ``core``
(:class:`Runner`, the :class:`Sink` protocol, :class:`BaseSink`), ``file_sinks``
(:class:`ArraySink`: per-sample outputs in memory, for plots; :class:`SamplesSink`:
per-sample outputs to CSV or Parquet; :class:`McapSink`: an MCAP with samples, phases,
valid estimates and events), ``live_session`` (:class:`LiveSession`, the live board's byte
stream through the same loop, with :class:`EchoSink`, status lines for a terminal, and
:class:`RecorderSink`, the live recorder's CSV), ``plausibility``
(:class:`PlausibilitySink`, :func:`contact_warnings`: what a file's run checks) and
``file_run`` (:func:`estimate_file`, a recording file through the loop). Import the names
from here.

Every sink the package has, and who creates it: the run of a file
(:func:`estimate_file`) makes :class:`PlausibilitySink`,
:class:`~beaksense.estimation.gain_check.GainCheckSink` (a gauge's gain against the beam's
weight moment), and on request :class:`ArraySink`, :class:`McapSink` and
:class:`SamplesSink`; :class:`LiveSession` makes :class:`EchoSink`, a ``GainCheckSink``
and, with a recorder, :class:`RecorderSink`. The sinks that need an optional extra or the
terminal live beside what they talk to, and the commands create them and pass them in
(``sinks=``): :class:`~beaksense.io.foxglove.FoxgloveSink` (the Foxglove WebSocket server)
and :class:`~beaksense.io.plot_live.LivePlotSink` (a matplotlib window), both by
``beaksense.cli.views.view_sinks``; :class:`~beaksense.io.mcap_sink.LiveMcapSink` (a live
session as MCAP) and ``beaksense.cli.live.JsonLinesSink`` (``live --json``) by the ``live``
command; :class:`~beaksense.io.ros2_node.Ros2Sink` by the ``ros2`` commands
(``BeaksenseNode.sink``).
"""

from __future__ import annotations

from beaksense.runner.core import BaseSink, Runner, Sink
from beaksense.runner.file_run import FILE_MODES, FileRun, estimate_file
from beaksense.runner.file_sinks import SAMPLE_COLUMNS, ArraySink, McapSink, SamplesSink
from beaksense.runner.live_session import EchoSink, LiveSession, RecorderSink
from beaksense.runner.plausibility import (
    PERIOD_PROBE,
    PERIOD_TOLERANCE,
    PlausibilitySink,
    contact_warnings,
)

__all__ = [
    "FILE_MODES",
    "PERIOD_PROBE",
    "PERIOD_TOLERANCE",
    "SAMPLE_COLUMNS",
    "ArraySink",
    "BaseSink",
    "EchoSink",
    "FileRun",
    "LiveSession",
    "McapSink",
    "PlausibilitySink",
    "RecorderSink",
    "Runner",
    "SamplesSink",
    "Sink",
    "contact_warnings",
    "estimate_file",
]
