"""ROS 2 conventions of the MCAP files, checked with an independent reader (rosbags).

Every MCAP the program writes (``convert``, ``estimate --out`` in each reading mode, a live
recording) is read with ``rosbags``: its type store starts empty and learns every message
type from the definitions stored in the file, and every message is deserialised. The
wrench's line of action, r = F × τ / |F|² (computed here with NumPy, not by beaksense), must
pass through the published contact point and the event's x_c, and that x_c must be the
simulated grasp's true contact point.
"""

from __future__ import annotations

import errno
import io
import itertools
import math
import re
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import beaksense
from beaksense.cli.main import cli
from beaksense.compat import tomllib
from beaksense.config import SensorConfig
from beaksense.io import mcap_io
from beaksense.io.formats import write_recording
from beaksense.io.protocol import encode_sample
from beaksense.synthetic import synthetic_grasp

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "ros2" / "beaksense_msgs"
X_TRUE = 0.20


@pytest.fixture(scope="module")
def grasp_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rec = synthetic_grasp(SensorConfig(), X_TRUE, noise_nm=2e-4, seed=1).recording
    path = tmp_path_factory.mktemp("ros") / "grasp.csv"
    write_recording(rec, path, SensorConfig())  # it carries its configuration
    return path


def read_with_rosbags(path: Path) -> dict[str, list[tuple[int, object]]]:
    """topic -> [(log time ns, deserialised message)], types only from the file."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    out: dict[str, list[tuple[int, object]]] = {}
    with Reader(path) as reader:
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
            out.setdefault(conn.topic, [])
        n = 0
        for conn, stamp, raw in reader.messages():
            out[conn.topic].append((stamp, store.deserialize_cdr(raw, conn.msgtype)))
            n += 1
        assert n == reader.message_count
    return out


def _stamp_s(msg: object) -> float:
    st = msg.header.stamp  # type: ignore[attr-defined]
    return st.sec + st.nanosec * 1e-9


def check_conventions(msgs: dict[str, list[tuple[int, object]]]) -> float:
    """The checks every beaksense MCAP must pass; returns the last event's x_c."""
    # /tf_static: the fixed frames, unit quaternions; the mount first
    ((_, tf),) = msgs["/tf_static"]
    first, *rest = tf.transforms  # type: ignore[attr-defined]
    assert (first.header.frame_id, first.child_frame_id) == (
        mcap_io.PARENT_FRAME_ID,
        "lower_mandible",
    )
    for tr in (first, *rest):
        q = tr.transform.rotation
        assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0)
    assert all(tr.header.frame_id == "beak_base" for tr in rest)
    # every sample stamped in beak_base
    assert msgs["/beaksense/samples"]
    assert all(m.header.frame_id == "beak_base" for _, m in msgs["/beaksense/samples"])
    # /tf: beak_base turned by the sample's θm about -y, stamped like the sample
    check_tf_follows_theta_m(msgs)
    # wrenches: line of action through the published contact point, torque = r × F
    points = {_stamp_s(m): m.point for _, m in msgs["/beaksense/contact_point"]}
    estimates = {_stamp_s(m): m for _, m in msgs["/beaksense/estimate"]}
    wrenches = msgs["/beaksense/contact_force"]
    assert wrenches, "no valid estimate was written"
    assert len(wrenches) == len(points) == len(estimates)
    line_x = []
    for _, m in wrenches:
        w = m.wrench  # type: ignore[attr-defined]
        f = np.array([w.force.x, w.force.y, w.force.z])
        tau = np.array([w.torque.x, w.torque.y, w.torque.z])
        r = np.cross(f, tau) / f.dot(f)  # the point of the line of action nearest the origin
        p = points[_stamp_s(m)]
        np.testing.assert_allclose(r, [p.x, p.y, p.z], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(tau, np.cross([p.x, p.y, p.z], f), rtol=1e-12, atol=1e-15)
        e = estimates[_stamp_s(m)]
        assert e.contact_point_m == p.x and e.force_n == f[2]
        line_x.append(r[0])
    check_force_arrow(msgs)
    # events: typed ContactEvent messages
    events = [m for _, m in msgs["/beaksense/events"]]
    assert len(events) == 1
    ev = events[0]
    assert ev.valid and ev.reason == "ok" and ev.impact_index >= 0
    assert ev.contact_point_m == pytest.approx(line_x[-1], rel=1e-12)
    assert ev.contact_point_std_m > 0 and ev.force_std_n > 0
    return float(ev.contact_point_m)


def check_force_arrow(msgs: dict[str, list[tuple[int, object]]]) -> int:
    """/beaksense/force_arrow: one ARROW marker in beak_base per valid estimate, stamped
    (and logged) like it, its head at the estimate's contact point (x_c, 0, 0) and its tail
    k F_c below it (head − tail = k F of the wrench, k = FORCE_ARROW_M_PER_N, its length
    k |F_c| by NumPy's norm); one DELETE (no points) at the first sample after the last
    estimate of a run of them, stamped like that sample. Returns the number of DELETEs."""
    k = mcap_io.FORCE_ARROW_M_PER_N
    estimates = {(lt, _stamp_s(m)): m for lt, m in msgs["/beaksense/estimate"]}
    wrenches = {(lt, _stamp_s(m)): m.wrench for lt, m in msgs["/beaksense/contact_force"]}
    samples = [(lt, _stamp_s(m)) for lt, m in msgs["/beaksense/samples"]]
    markers = msgs["/beaksense/force_arrow"]
    keyed = [((lt, _stamp_s(m)), m) for lt, m in markers]
    adds = [(key, m) for key, m in keyed if m.action == 0]
    assert [key for key, _ in adds] == list(estimates)  # one per estimate, in order
    for key, m in adds:
        e, w = estimates[key], wrenches[key]
        assert m.header.frame_id == "beak_base" and m.type == 0  # ARROW
        assert (m.ns, m.id) == ("beaksense/force", 0)
        assert m.pose.orientation.w == 1.0 and m.lifetime.sec == m.lifetime.nanosec == 0
        tail, head = (np.array([p.x, p.y, p.z]) for p in m.points)
        assert head.tolist() == [e.contact_point_m, 0.0, 0.0]
        f = np.array([w.force.x, w.force.y, w.force.z])
        np.testing.assert_allclose(head - tail, k * f, rtol=1e-15, atol=0)
        assert np.linalg.norm(head - tail) == pytest.approx(k * abs(e.force_n), rel=1e-15)
        assert m.scale.x > 0 and m.scale.y > 0 and m.color.a == 1.0
    # removals: after an ADD, at the first sample without an estimate
    order = {key: i for i, key in enumerate(samples)}
    shown = False
    deletes = 0
    for key, m in keyed:
        if m.action == 0:
            shown = True
            continue
        assert m.action == 2 and not m.points and m.header.frame_id == "beak_base"
        assert shown, "a DELETE with no arrow shown"
        i = order[key]
        assert key not in estimates and samples[i - 1] in estimates
        shown = False
        deletes += 1
    # every run of estimates that is followed by a sample ends with a DELETE
    has = [key in estimates for key in samples]
    runs_ended = sum(1 for a, b in itertools.pairwise(has) if a and not b)
    assert deletes == runs_ended
    return deletes


def check_tf_follows_theta_m(msgs: dict[str, list[tuple[int, object]]]) -> int:
    """Each sample with a finite θm has one /tf message of equal stamp and log time:
    lower_mandible → beak_base, no translation, a rotation whose rotation vector (SciPy's)
    is θm along the URDF's joint axis. Returns the number of samples checked."""
    from scipy.spatial.transform import Rotation

    axis = np.array(urdf_joint()["axis"])
    tfs = {}
    for log_time, m in msgs["/tf"]:
        (tr,) = m.transforms  # type: ignore[attr-defined]
        tfs.setdefault((log_time, _stamp_s(tr)), []).append(tr)
    n = 0
    for log_time, sample in msgs["/beaksense/samples"]:
        if not math.isfinite(sample.theta_m):  # type: ignore[attr-defined]
            continue
        (tr,) = tfs.pop((log_time, _stamp_s(sample)))
        assert (tr.header.frame_id, tr.child_frame_id) == ("lower_mandible", "beak_base")
        t, q = tr.transform.translation, tr.transform.rotation
        assert (t.x, t.y, t.z) == (0.0, 0.0, 0.0)
        rotvec = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_rotvec()
        angle = float(rotvec @ axis)
        np.testing.assert_allclose(rotvec - angle * axis, 0.0, atol=1e-15)
        assert angle == pytest.approx(sample.theta_m, abs=1e-14)  # type: ignore[attr-defined]
        n += 1
    assert not tfs, "a /tf message without its sample"
    return n


def urdf_joint(path: Path | None = None) -> dict[str, object]:
    """The motor joint of the URDF, read with xml.etree: name, parent, child, axis."""
    root = ET.parse(path or ROOT / "ros2" / "beaksense_description" / "urdf" / "beak.urdf")
    (joint,) = [j for j in root.getroot().iter("joint") if j.get("type") == "revolute"]
    return {
        "name": joint.get("name"),
        "parent": joint.find("parent").get("link"),
        "child": joint.find("child").get("link"),
        "axis": [float(v) for v in joint.find("axis").get("xyz").split()],
    }


def test_interface_package_is_a_rosidl_package() -> None:
    from rosbags.typesys import get_types_from_msg

    root = ET.parse(PKG / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "beaksense_msgs"
    assert root.findtext("member_of_group") == "rosidl_interface_packages"
    assert {e.text for e in root.findall("buildtool_depend")} >= {
        "ament_cmake",
        "rosidl_default_generators",
    }
    cmake = (PKG / "CMakeLists.txt").read_text()
    listed = re.findall(r'"msg/(\w+)\.msg"', cmake)
    files = sorted(p.stem for p in (PKG / "msg").glob("*.msg"))
    assert sorted(listed) == files == sorted(mcap_io.BEAKSENSE_MSGS)
    assert "rosidl_generate_interfaces(${PROJECT_NAME}" in cmake
    for name, body in mcap_io.BEAKSENSE_MSGS.items():
        text = (PKG / "msg" / f"{name}.msg").read_text()
        # the .msg file is what the writer embeds, once comments and blank lines are gone
        lines = [ln.split("#")[0].rstrip() for ln in text.splitlines()]
        stripped = "".join(ln + "\n" for ln in lines if ln)
        assert re.sub(r" +", " ", stripped) == body, name
        # and an independent parser reads the commented file
        types = get_types_from_msg(text, f"beaksense_msgs/msg/{name}")
        assert f"beaksense_msgs/msg/{name}" in types
        # every field documents its unit or meaning in a comment
        for ln in text.splitlines():
            if ln and not ln.startswith("#") and "=" not in ln and "header" not in ln:
                assert "#" in ln, f"{name}: {ln!r} has no comment"


@pytest.mark.parametrize("how", ["convert", "blocks", "streaming", "batch"])
def test_every_written_mcap_reads_with_rosbags(tmp_path: Path, grasp_csv: Path, how: str) -> None:
    out = tmp_path / "out.mcap"
    if how == "convert":
        args = ["convert", str(grasp_csv), str(out)]
    else:
        args = ["estimate", str(grasp_csv), "--out", str(out), f"--{how}"]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    msgs = read_with_rosbags(out)
    assert len(msgs["/beaksense/samples"]) == 481
    # sample-time stamps: header.stamp = t, log time = t in ns
    for stamp, m in msgs["/beaksense/samples"][:50]:
        assert _stamp_s(m) == pytest.approx(m.t, abs=1e-9)
        assert stamp == round(m.t * 1e9)
    if how != "convert":
        x_c = check_conventions(msgs)
        assert x_c == pytest.approx(X_TRUE, abs=2e-3)  # the simulated grasp's true contact
    meta = mcap_io.mcap_metadata(out)
    assert meta["software_version"] == meta["beaksense.version"] == beaksense.__version__
    assert meta["time_base"] == "sample"
    assert tomllib.loads(meta["beaksense.config"])["beam"]["length_m"] == 0.3
    cfg = mcap_io.read_mcap_config(out)
    assert (cfg.beam, cfg.gauges, cfg.estimator) == (
        SensorConfig().beam,
        SensorConfig().gauges,
        SensorConfig().estimator,
    )


def _board_bytes(cfg: SensorConfig, x_c: float) -> tuple[bytes, np.ndarray]:
    from beaksense.io.emulator import board_fields

    rec = synthetic_grasp(cfg, x_c, noise_nm=2e-4, seed=2).recording
    t_us = np.round((rec.t - rec.t[0]) * 1e6).astype(int)
    data = b"".join(
        encode_sample(i, int(t_us[i]), *fields) for i, fields in enumerate(board_fields(cfg, rec))
    )
    return data, t_us


def test_live_recording_is_stamped_with_host_time(tmp_path: Path) -> None:
    from beaksense.runner import LiveSession

    cfg = SensorConfig()
    data, t_us = _board_bytes(cfg, X_TRUE)
    host0 = 1_765_000_000.0  # a host clock far from the board's, as on a real robot
    ticks = iter(host0 + 0.005 * k for k in range(10_000))
    out = tmp_path / "live.mcap"
    sink = mcap_io.LiveMcapSink(out, cfg, "test-port", clock=lambda: next(ticks))
    session = LiveSession(cfg, sinks=[sink])
    for k in range(0, len(data), 97):  # arbitrary chunking of the byte stream
        session.feed(data[k : k + 97])
    session.finish()
    msgs = read_with_rosbags(out)
    samples = msgs["/beaksense/samples"]
    extras = msgs["/beaksense/sample_extras"]
    assert len(samples) == len(extras) == len(t_us)
    # the session's counters follow the MCAP recorder as they follow the CSV one
    st = session.stats
    assert st.recorded == st.acknowledged == st.durable == len(t_us) == st.received
    names = mcap_io.mcap_metadata(out)
    assert names["time_base"] == "host"
    assert names["extras"] == '["gauge1_raw", "gauge2_raw", "encoder_counts", "seq", "t_board_s"]'
    for k, ((stamp, m), (_, e)) in enumerate(zip(samples, extras, strict=True)):
        host = host0 + 0.005 * k  # one clock reading per sample, in order
        assert _stamp_s(m) == pytest.approx(host, abs=1e-6)
        assert stamp == pytest.approx(host * 1e9, abs=1e3)
        assert m.t == t_us[k] * 1e-6  # the board's time axis
        assert e.values[3] == k and e.values[4] == t_us[k] * 1e-6  # seq, board time
    assert check_conventions(msgs) == pytest.approx(X_TRUE, abs=2e-3)
    # read back as a recording: the board time axis, the extras by name
    rec = mcap_io.read_mcap(out)
    assert np.array_equal(rec.t, t_us * 1e-6)
    assert np.array_equal(rec.extras["seq"], np.arange(len(t_us)))


def test_live_recording_default_clock_is_the_host_clock(tmp_path: Path) -> None:
    from beaksense.runner import LiveSession

    cfg = SensorConfig()
    data, _ = _board_bytes(cfg, X_TRUE)
    out = tmp_path / "live.mcap"
    before = time.time()
    session = LiveSession(cfg, sinks=[mcap_io.LiveMcapSink(out, cfg)])
    session.feed(data[:4000])
    session.finish()
    after = time.time()
    stamps = [_stamp_s(m) for _, m in read_with_rosbags(out)["/beaksense/samples"]]
    assert stamps and before <= stamps[0] <= stamps[-1] <= after


def test_killed_live_mcap_keeps_every_acknowledged_sample(tmp_path: Path) -> None:
    """A live MCAP recording acknowledges what it wrote at each flush; a kill at any moment
    (the file's bytes copied while it is open: no summary, maybe a partial chunk) keeps at
    least the acknowledged samples, exactly, with a warning that it was cut short."""
    from beaksense.errors import BeaksenseWarning
    from beaksense.runner import LiveSession

    cfg = SensorConfig()
    data, t_us = _board_bytes(cfg, X_TRUE)
    out = tmp_path / "live.mcap"
    sink = mcap_io.LiveMcapSink(out, cfg, fsync_interval_s=0.0, ack_interval_s=0.0)
    assert out.stat().st_size > 0  # header and metadata on disk before the first sample
    session = LiveSession(cfg, sinks=[sink])
    snapshots = []
    step = 1500
    for k in range(0, len(data) // 2, step):
        session.feed(data[k : k + step])
        session.flush()
        st = session.stats
        assert st.acknowledged == st.recorded == st.durable  # fsync interval 0: every flush
        snapshots.append((st.acknowledged, out.read_bytes()))
        session.feed(data[k + step : k + step + 97])  # more samples, not acknowledged
        snapshots.append((st.acknowledged, out.read_bytes()))
    assert snapshots[-1][0] > 100
    session.feed(data[k + step + 97 :])  # the rest, from where the last feed ended
    session.finish()
    full = mcap_io.read_mcap(out)
    assert len(full) == len(t_us)
    for i, (acked, raw) in enumerate(snapshots):
        cut = tmp_path / f"cut{i}.mcap"
        cut.write_bytes(raw)
        if acked == 0:
            continue
        with pytest.warns(BeaksenseWarning, match="cut short"):
            rec = mcap_io.read_mcap(cut)
        n = len(rec)
        assert n >= acked
        assert np.array_equal(rec.t, full.t[:n])
        assert np.array_equal(rec.gamma1, full.gamma1[:n])
        for name in mcap_io.LIVE_EXTRAS:
            assert np.array_equal(rec.extras[name], full.extras[name][:n]), name


class _FillingDisk(io.FileIO):
    """A file on a disk that fills up after ``room`` bytes (writes then fail with ENOSPC)."""

    def __init__(self, path: Path, room: int) -> None:
        super().__init__(path, "w")
        self.room = room

    def write(self, data) -> int:  # type: ignore[override]
        if self.tell() + len(data) > self.room:
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(data)


def test_a_full_disk_stops_a_live_mcap_recording_keeping_the_acknowledged_samples(
    tmp_path: Path,
) -> None:
    """The disk fills up mid-session: one message, the file is cut back to its last
    acknowledged chunk (readable, every acknowledged sample exact), the session goes on."""
    from beaksense.errors import BeaksenseWarning
    from beaksense.runner import LiveSession

    cfg = SensorConfig()
    data, t_us = _board_bytes(cfg, X_TRUE)
    out = tmp_path / "live.mcap"
    said: list[str] = []
    sink = mcap_io.LiveMcapSink(
        _FillingDisk(out, room=60_000), cfg, ack_interval_s=0.0, on_error=said.append
    )
    session = LiveSession(cfg, sinks=[sink])
    for k in range(0, len(data), 800):
        session.feed(data[k : k + 800])
        session.flush()
    events = session.finish()
    assert sink.failed == "the disk is full" and len(said) == 1
    assert "cut back to its last acknowledged chunk" in said[0]
    assert session.stats.received == len(t_us)  # estimation went on to the end
    assert len(events) == 1 and events[0].valid
    kept = sink.acknowledged
    assert 0 < kept < len(t_us) and session.stats.recorded == kept
    with pytest.warns(BeaksenseWarning, match="cut short"):
        rec = mcap_io.read_mcap(out)
    assert len(rec) >= kept
    assert np.array_equal(rec.t, t_us[: len(rec)] * 1e-6)


def test_live_mcap_acknowledges_at_most_every_ack_interval(tmp_path: Path) -> None:
    from beaksense.runner import LiveSession

    cfg = SensorConfig()
    data, _ = _board_bytes(cfg, X_TRUE)
    sink = mcap_io.LiveMcapSink(
        tmp_path / "a.mcap", cfg, fsync_interval_s=3600, ack_interval_s=3600
    )
    session = LiveSession(cfg, sinks=[sink])
    session.feed(data[:3000])
    session.flush()
    st = session.stats
    assert st.recorded > 0 and st.acknowledged == st.durable == 0  # not due yet
    sink.flush(sync=True)
    session.flush()
    assert st.acknowledged == st.durable == st.recorded


def test_live_acks_are_printed_for_an_mcap_recording(tmp_path: Path, monkeypatch) -> None:
    """The live loop prints 'ack N' for an MCAP recorder as for the CSV one."""
    import io

    from beaksense.io import live
    from beaksense.runner import LiveSession

    cfg = SensorConfig()
    data, t_us = _board_bytes(cfg, X_TRUE)
    pieces = [data[k : k + 2000] for k in range(0, len(data), 2000)]

    class Port:
        in_waiting = 0

        def read(self, n: int) -> bytes:
            return pieces.pop(0) if pieces else b""

        def close(self) -> None:
            pass

    monkeypatch.setattr(live, "open_port", lambda *a: Port())
    sink = mcap_io.LiveMcapSink(tmp_path / "a.mcap", cfg, ack_interval_s=0.0)
    session = LiveSession(cfg, sinks=[sink])
    acks = io.StringIO()
    live.run_serial(session, "port", ack_stream=acks, should_stop=lambda: not pieces)
    session.finish()
    lines = acks.getvalue().split()
    counts = [int(v) for v in lines[1::2]]
    assert lines[0] == "ack" and len(counts) >= 3
    assert counts == sorted(counts) and 0 < counts[-1] <= len(t_us)


def test_live_events_are_stamped_with_their_sample(tmp_path: Path) -> None:
    """A released contact's event carries its release sample's host stamp (and log
    time), an open one the last sample's, as ContactEvent.msg says; the clock is read once
    per sample only."""
    from beaksense.io.emulator import board_fields
    from beaksense.recording import Recording
    from beaksense.runner import LiveSession

    cfg = SensorConfig()
    grasp = synthetic_grasp(cfg, X_TRUE, noise_nm=2e-4, seed=2).recording
    # the grasp, then the grasp backwards (the beak opens again along the same path: the
    # load drops, a release; every signal continuous, the motor within the servo's reach),
    # then its start again: a second contact stays open at the end
    cols = [np.concatenate([c, c[::-1], c[:180]]) for c in grasp.columns().values()][1:5]
    rec = Recording.from_arrays(np.arange(len(cols[0])) * cfg.estimator.sample_period_s, *cols)
    t_us = np.round(rec.t * 1e6).astype(int)
    data = b"".join(
        encode_sample(i, int(t_us[i]), *f) for i, f in enumerate(board_fields(cfg, rec))
    )
    host0 = 1_765_000_000.123456789
    ticks = iter(host0 + 0.005 * k for k in range(10_000))
    out = tmp_path / "live.mcap"
    sink = mcap_io.LiveMcapSink(out, cfg, clock=lambda: next(ticks))
    session = LiveSession(cfg, sinks=[sink])
    session.feed(data)
    events = session.finish()
    assert [e.release_index is not None for e in events] == [True, False]
    msgs = read_with_rosbags(out)
    samples = [(stamp, _stamp_s(m)) for stamp, m in msgs["/beaksense/samples"]]
    assert len(samples) == len(t_us)
    got = msgs["/beaksense/events"]
    assert len(got) == len(events)
    for (stamp, m), e in zip(got, events, strict=True):
        k = e.release_index if e.release_index is not None else len(t_us) - 1
        assert m.released == (e.release_index is not None)
        assert (stamp, _stamp_s(m)) == samples[k]


def test_stamp_and_log_time_are_one_nanosecond_value(tmp_path: Path) -> None:
    """For epoch-scale host times the float seconds are split exactly: ``header.stamp``
    and the MCAP log time agree to the nanosecond on every topic."""
    from beaksense.runner import LiveSession

    cfg = SensorConfig()
    data, _ = _board_bytes(cfg, X_TRUE)
    ticks = iter(1_765_000_000.0 + 0.0051234567 * k for k in range(10_000))
    out = tmp_path / "live.mcap"
    session = LiveSession(cfg, sinks=[mcap_io.LiveMcapSink(out, cfg, clock=lambda: next(ticks))])
    session.feed(data)
    session.finish()
    n = 0
    for topic, items in read_with_rosbags(out).items():
        for stamp, m in items:
            header = (
                m.transforms[0].header
                if topic in ("/tf", "/tf_static")
                else getattr(m, "header", None)
            )
            if header is not None:
                assert stamp == header.stamp.sec * 10**9 + header.stamp.nanosec, topic
                n += 1
    assert n > 1000
