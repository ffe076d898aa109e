"""Constant-memory estimation over a sample iterator (``beaksense estimate`` on big files)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.estimation.pipeline import ContactEvent, StreamingPipeline


def stream_estimate(
    cfg: SensorConfig,
    samples: Iterable[tuple[float, float, float, float, float]],
    gravity_compensation: bool = True,
    threshold_nm: float | None = None,
    out_mcap: str | Path | None = None,
    source: str = "",
) -> tuple[int, list[ContactEvent]]:
    """Run :class:`StreamingPipeline` over ``samples``; keep only the events.

    Memory is O(1) in the number of samples (plus O(events)). With ``out_mcap`` the raw
    samples, valid estimates, phase changes and events are streamed into an MCAP
    (``beaksense.io.mcap_io``).

    Returns
    -------
    n_samples : int
    events : list of ContactEvent
        Identical to ``run_streaming(...).events`` on the same samples.
    """
    p = StreamingPipeline(cfg, gravity_compensation, threshold_nm)
    update = p.update
    n = 0
    if out_mcap is None:
        for t, g1, g2, tm, tl in samples:
            update(t, g1, g2, tm, tl)
            n += 1
        return n, p.finish()
    from beaksense.io.mcap_io import McapRecordingWriter

    with McapRecordingWriter(out_mcap, (), source) as w:
        done = 0
        t = 0.0
        for t, g1, g2, tm, tl in samples:
            phase = update(t, g1, g2, tm, tl)
            n += 1
            w.write_sample(t, g1, g2, tm, tl)
            w.write_phase(t, phase)
            if p.reason == Reason.VALID:
                w.write_estimate(t, p.contact_point_m, p.force_n)
            if len(p.events) > done:
                for e in p.events[done:]:
                    w.write_event(t, e.to_json())
                done = len(p.events)
        events = p.finish()
        for e in events[done:]:
            w.write_event(t, e.to_json())
    return n, events
