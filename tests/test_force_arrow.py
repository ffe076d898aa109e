"""The force arrow (``/beaksense/force_arrow``): a ``visualization_msgs/msg/Marker`` in the
MCAP files and the same arrow as a ``foxglove.SceneUpdate`` on the live server.

The Marker's definition is checked against ``rosbags``' own ROS 2 Jazzy type store (not
the file's text), the written messages are decoded with ``rosbags`` and compared with the
estimate and wrench topics of the same file (:func:`check_force_arrow`), and the removal of
the arrow when the estimates stop is checked on a grasp whose load drops and comes back.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from beaksense.config import SensorConfig
from beaksense.io import mcap_io
from beaksense.recording import Recording
from beaksense.synthetic import synthetic_grasp

pytest.importorskip("rosbags")

from tests.test_ros_conventions import check_force_arrow, read_with_rosbags

X_TRUE = 0.20
HEADER = {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "beak_base"}


def _fields(store: object, name: str) -> object:
    """The constants and the fields of a rosbags message type, nested types expanded."""
    consts, fields = store.fielddefs[name][:2]  # type: ignore[attr-defined]

    def kind(node: tuple) -> object:
        nodetype, detail = node
        if nodetype.name == "NAME":
            return _fields(store, detail)
        if nodetype.name in ("ARRAY", "SEQUENCE"):
            return (nodetype.name, kind(detail[0]), detail[1])
        return detail

    return list(consts), [(fname, kind(node)) for fname, node in fields]


def test_marker_definition_is_ros2_jazzys() -> None:
    """The embedded definition has the fields of Jazzy's Marker, and what the writer's
    encoder makes is decoded by rosbags' Jazzy types (the layout a ROS 2 node expects)."""
    from mcap_ros2._dynamic import serialize_dynamic
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    name = "visualization_msgs/msg/Marker"
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    ours = get_typestore(Stores.EMPTY)
    ours.register(get_types_from_msg(mcap_io.MARKER_DEF, name))
    assert _fields(ours, name) == _fields(jazzy, name)
    encode = serialize_dynamic(name, mcap_io.MARKER_DEF)[name]
    m = jazzy.deserialize_cdr(encode(mcap_io.force_arrow_marker(HEADER, 0.2, 0.5)), name)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (
        12,
        345,
        "beak_base",
    )
    assert (m.type, m.action) == (m.ARROW, m.ADD)
    # closed form: k = 0.1 m/N, F_c = 0.5 N -> 5 cm below the contact point at 0.2 m
    assert [(p.x, p.y, p.z) for p in m.points] == [(0.2, 0.0, -0.05), (0.2, 0.0, 0.0)]
    gone = jazzy.deserialize_cdr(encode(mcap_io.force_arrow_marker(HEADER)), name)
    assert gone.action == gone.DELETE and len(gone.points) == 0
    assert (gone.ns, gone.id) == (m.ns, m.id)  # the same marker


def test_fixed_arrow_layout_is_the_generic_cdr_encoding(tmp_path: Path) -> None:
    """The writer's hand-laid Marker bytes = mcap_ros2's encoder of force_arrow_marker, for
    pushes, a pull, a zero force (a DELETE) and a sample without an estimate (a DELETE)."""
    from mcap_ros2._dynamic import serialize_dynamic

    name = "visualization_msgs/msg/Marker"
    encode = serialize_dynamic(name, mcap_io.MARKER_DEF)[name]
    cases = [(0.25, 0.3), (0.1, 1.25), (0.2, -0.4), (0.2, 0.0), None, (0.3, 1e-9)]
    path = tmp_path / "a.mcap"
    with mcap_io.McapRecordingWriter(path) as w:
        for i, case in enumerate(cases):
            t = 1.0 + 0.005 * i
            w.write_sample(t, 0.01, 0.005, 0.0, 0.0)
            if case is None:
                w.write_no_estimate(t)
            else:
                w.write_estimate(t, *case)
    channels: dict[int, str] = {}
    seen = []
    for r in mcap_io.iter_records(path):
        if type(r).__name__ == "Channel":
            channels[r.id] = r.topic
        elif (
            isinstance(r, mcap_io.RawMessage) and channels[r.channel_id] == "/beaksense/force_arrow"
        ):
            seen.append(bytes(r.data))
    # the zero force deletes the arrow; the sample after it has none to delete
    expect = [cases[0], cases[1], cases[2], (), cases[5]]
    assert len(seen) == len(expect)
    for i, (got, case) in enumerate(zip(seen, expect, strict=True)):
        k = [0, 1, 2, 3, 5][i]
        header = {"stamp": {"sec": 1, "nanosec": round(0.005 * k * 1e9)}, "frame_id": "beak_base"}
        assert got == encode(mcap_io.force_arrow_marker(header, *case)), case


def test_force_arrow_points() -> None:
    k = mcap_io.FORCE_ARROW_M_PER_N
    assert k == 0.1
    tail, head = mcap_io.force_arrow_points(0.25, 2.0)
    assert head == (0.25, 0.0, 0.0) and tail == (0.25, 0.0, -0.2)
    tail, head = mcap_io.force_arrow_points(0.25, -1.0)  # a pull: the arrow points down
    assert head == (0.25, 0.0, 0.0) and tail == (0.25, 0.0, 0.1)
    for x, f in ((0.2, 0.0), (math.nan, 1.0), (0.2, math.inf)):
        assert mcap_io.force_arrow_points(x, f) is None
        assert mcap_io.force_arrow_marker(HEADER, x, f)["action"] == 2  # DELETE


def _load_drop_recording(cfg: SensorConfig) -> Recording:
    """A grasp, then its start again: the load drops (the estimates stop) and a second
    contact follows (they start again)."""
    grasp = synthetic_grasp(cfg, X_TRUE, noise_nm=2e-4, seed=2).recording
    cols = [np.concatenate([c, c[:180]]) for c in grasp.columns().values()][1:5]
    t = np.arange(len(cols[0])) * cfg.estimator.sample_period_s
    return Recording.from_arrays(t, *cols)


@pytest.mark.parametrize("how", ["streaming", "blocks"])
def test_estimate_out_draws_the_arrow_and_removes_it(tmp_path: Path, how: str) -> None:
    from beaksense.cli.main import cli
    from beaksense.io.formats import write_recording

    cfg = SensorConfig()
    csv, out = tmp_path / "g.csv", tmp_path / "out.mcap"
    write_recording(_load_drop_recording(cfg), csv, cfg)
    res = CliRunner().invoke(cli, ["estimate", str(csv), "--out", str(out), f"--{how}"])
    assert res.exit_code == 0, res.output
    msgs = read_with_rosbags(out)
    assert check_force_arrow(msgs) == 1  # one drop of the load
    adds = [m for _, m in msgs["/beaksense/force_arrow"] if m.action == 0]
    assert len(adds) == len(msgs["/beaksense/estimate"]) > 100
    # the arrow of the held grasp: at the true contact point, as long as k F_c
    last = adds[-1]
    assert last.points[1].x == pytest.approx(X_TRUE, abs=2e-3)


def test_live_mcap_draws_the_arrow_and_removes_it(tmp_path: Path) -> None:
    from beaksense.io.emulator import board_fields
    from beaksense.io.protocol import encode_sample
    from beaksense.runner import LiveSession

    cfg = SensorConfig()
    rec = _load_drop_recording(cfg)
    t_us = np.round(rec.t * 1e6).astype(int)
    data = b"".join(
        encode_sample(i, int(t_us[i]), *f) for i, f in enumerate(board_fields(cfg, rec))
    )
    ticks = iter(1_765_000_000.0 + 0.005 * k for k in range(10_000))
    out = tmp_path / "live.mcap"
    session = LiveSession(cfg, sinks=[mcap_io.LiveMcapSink(out, cfg, clock=lambda: next(ticks))])
    session.feed(data)
    session.finish()
    msgs = read_with_rosbags(out)
    assert check_force_arrow(msgs) == 1
    stamps = [lt for lt, _ in msgs["/beaksense/force_arrow"]]
    assert stamps[0] >= 1_765_000_000 * 10**9  # host time, as every topic of the file
