"""The runner: one loop from a source through a pipeline to sinks, per sample or per block."""

from __future__ import annotations

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.estimation.pipeline import BatchPipeline, StreamingPipeline, run_streaming
from beaksense.recording import Recording
from beaksense.runner import ArraySink, BaseSink, EchoSink, Runner
from tests.test_kernels import two_grasps
from tests.test_pipeline import assert_same

CFG = SensorConfig().with_values(estimator__method="paper")


class EventLog(BaseSink):
    """Records every call it gets."""

    def __init__(self) -> None:
        self.samples = 0
        self.events: list = []
        self.closed = 0

    def on_sample(self, sample, out) -> None:
        self.samples += 1

    def on_event(self, event) -> None:
        self.events.append(event)

    def close(self) -> None:
        self.closed += 1


def _blocks(rec: Recording, size: int) -> list[Recording]:
    return [
        Recording.from_arrays(
            rec.t[a : a + size],
            rec.gamma1[a : a + size],
            rec.gamma2[a : a + size],
            rec.theta_m[a : a + size],
            rec.theta_l[a : a + size],
        )
        for a in range(0, len(rec), size)
    ]


def _samples(rec: Recording) -> list[tuple]:
    cols = (rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)
    return list(zip(*(c.tolist() for c in cols), strict=True))


@pytest.fixture(scope="module")
def rec() -> Recording:
    return two_grasps()


@pytest.mark.parametrize("blocks", [False, True])
def test_array_sink_equals_run_streaming(rec, blocks):
    arrays, log = ArraySink(), EventLog()
    if blocks:
        runner = Runner(BatchPipeline(CFG), [arrays, log])
        events = runner.run(_blocks(rec, 137), blocks=True)
    else:
        runner = Runner(StreamingPipeline(CFG), [arrays, log])
        events = runner.run(_samples(rec), blocks=False)
    reference = run_streaming(CFG, rec)
    result = arrays.result()
    assert_same(reference, result)
    np.testing.assert_array_equal(arrays.recording().gamma2, rec.gamma2)
    # every event handed out once, in time order, the released one before the open one
    assert log.events == events == arrays.events
    assert [e.release_time_s is not None for e in events] == [True, False]
    assert log.samples == len(rec) and log.closed == 1
    assert runner.finish() is events and log.closed == 1  # finishing twice does nothing


def test_echo_sink_prints_impact_estimates_and_events(rec):
    lines: list[str] = []
    Runner(StreamingPipeline(CFG), [EchoSink(lines.append, 0.5)]).run(_samples(rec), False)
    impacts = [s for s in lines if s.startswith("impact at")]
    estimates = [s for s in lines if s.startswith("t = ")]
    released = [s for s in lines if s.startswith("contact released")]
    at_end = [s for s in lines if s.startswith("contact open at the end")]
    assert len(impacts) == 2 and len(released) == 1 and len(at_end) == 1
    points_mm = [float(s.split("x_c = ")[1].split(" mm")[0]) for s in estimates]
    assert points_mm and all(abs(x - 210.0) < 2.0 for x in points_mm)
    assert lines.index(released[0]) < lines.index(impacts[1])
