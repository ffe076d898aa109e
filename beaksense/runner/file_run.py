"""A recording file through the runner: :func:`estimate_file` and what it found
(:class:`FileRun`)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from beaksense.config import SensorConfig
from beaksense.errors import OutputError, UsageError
from beaksense.estimation.gain_check import GainCheckSink
from beaksense.estimation.pipeline import (
    BatchPipeline,
    ContactEvent,
    PipelineResult,
    StreamingPipeline,
)
from beaksense.io.formats import iter_blocks, iter_samples, read_recording, recorded_config
from beaksense.io.output import write_error_reason
from beaksense.recording import Recording
from beaksense.runner.core import Runner
from beaksense.runner.file_sinks import ArraySink, McapSink, SamplesSink
from beaksense.runner.plausibility import PlausibilitySink, contact_warnings

#: How a file is run: in blocks through the batch pipeline (constant memory, the default),
#: sample by sample through the streaming pipeline, or whole in memory.
FILE_MODES: tuple[str, ...] = ("blocks", "streaming", "whole")


@dataclass
class FileRun:
    """What :func:`estimate_file` found: the sample count and the events (and, with
    ``keep``, the whole recording and its per-sample outputs), and the plausibility
    warnings (samples beyond the gauges' range, angles beyond ±π, gauges on a flat top, a
    gauge's gain against the beam's weight moment)."""

    n_samples: int
    events: list[ContactEvent]
    recording: Recording | None = None
    result: PipelineResult | None = None
    warnings: list[str] = field(default_factory=list)


def estimate_file(
    path: str | Path,
    cfg: SensorConfig | None = None,
    mode: str = "blocks",
    gravity_compensation: bool = True,
    threshold_nm: float | None = None,
    out_mcap: str | Path | None = None,
    keep: bool = False,
    samples_path: str | Path | None = None,
    sinks: Sequence[Any] = (),
    config_recorded: bool = True,
    topic: str | None = None,
    stamp_start_ns: int = 0,
) -> FileRun:
    """Run a recording file (any format) through the pipeline.

    Parameters
    ----------
    path : path
    cfg : SensorConfig, optional
        Default: the configuration the recording carries, else the prototype (to check
        a user's configuration against the recording's, see
        :func:`beaksense.io.provenance.check_config_agrees`).
    mode : str
        ``"blocks"`` (default): blocks through :class:`BatchPipeline`, constant memory;
        ``"streaming"``: sample by sample through :class:`StreamingPipeline`;
        ``"whole"``: the whole file in memory through the batch pipeline. Same results.
    gravity_compensation, threshold_nm
        As for the pipelines.
    out_mcap : path, optional
        Also write an MCAP with the samples, phases, valid estimates and events.
    keep : bool
        Keep the whole recording and the per-sample outputs in memory (for plots).
    samples_path : path, optional
        Also write the per-sample outputs (:class:`SamplesSink`, CSV or Parquet).
    sinks : sequence of sinks, optional
        More sinks (e.g. a live view of a replay).
    config_recorded : bool
        Record ``cfg`` in the outputs' metadata; False for a recording that carries no
        configuration and was given none (the outputs then carry none either, rather than
        the prototype's as if it had been recorded).
    topic : str, optional
        An MCAP or rosbag2 recording's samples topic or its namespace
        (:func:`beaksense.io.formats.read_recording`).
    stamp_start_ns : int
        The UNIX time [ns] ``out_mcap``'s stamps start at (:class:`McapSink`); 0: the
        sample times. The estimates do not depend on it.
    """

    if mode not in FILE_MODES:
        raise UsageError(f"mode {mode!r} is not one of {', '.join(FILE_MODES)}")
    if cfg is None:
        cfg = recorded_config(path) or SensorConfig()
    check = PlausibilitySink(cfg, str(path))
    gains = GainCheckSink(cfg, str(path))
    array_sink = ArraySink() if keep else None
    own: list[Any] = [check, gains]  # first: its close() fails a run before outputs are kept
    if array_sink is not None:
        own.append(array_sink)
    if mode == "streaming":
        pipeline: StreamingPipeline | BatchPipeline = StreamingPipeline(
            cfg, gravity_compensation, threshold_nm
        )
        source: Iterable[Any] = iter_samples(path, cfg, topic=topic)
    else:
        pipeline = BatchPipeline(cfg, gravity_compensation, threshold_nm)
        if mode == "whole":
            source = [read_recording(path, cfg, topic=topic)]
        else:
            source = iter_blocks(path, cfg, topic=topic)
    try:
        recorded = cfg if config_recorded else None
        if out_mcap is not None:
            own.append(McapSink(out_mcap, str(path), recorded, stamp_start_ns))
        if samples_path is not None:
            own.append(SamplesSink(samples_path, recorded))
        runner = Runner(pipeline, [*own, *sinks])  # the caller's sinks last
        events = runner.run(source, blocks=mode != "streaming")
    except BaseException as exc:
        for sink in own:
            if hasattr(sink, "abort"):
                sink.abort()
        if isinstance(exc, OSError) and exc.filename is None:  # a write of an output failed
            reason = write_error_reason(exc)
            outs = ", ".join(str(s.path) for s in own if hasattr(s, "abort"))
            raise OutputError(
                f"{outs}: {reason}; nothing written, the files are as they were"
            ) from exc
        raise
    run = FileRun(
        runner.n_samples,
        events,
        warnings=check.warnings + contact_warnings(pipeline, str(path)) + gains.warnings,
    )
    if array_sink is not None:
        run.recording, run.result = array_sink.recording(), array_sink.result()
        run.result.events = events
    return run
