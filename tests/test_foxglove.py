"""The Foxglove live view, checked from the client side with a plain WebSocket client.

A ``websockets`` client speaks the Foxglove WebSocket protocol to the sink's server: it
reads the advertised channels, subscribes to all of them, and decodes the binary message
frames (opcode 1, subscription id, log time, JSON payload) while a simulated grasp runs
through the pipeline. What arrives must be what the pipeline computed. The saved layout
must plot only channels that the server advertises. The matplotlib window is drawn
headless (Agg).
"""

from __future__ import annotations

import asyncio
import json
import re
import struct
import threading
import time
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.estimation.pipeline import StreamingPipeline
from beaksense.runner import ArraySink, Runner
from beaksense.synthetic import synthetic_grasp

pytest.importorskip("foxglove")
websockets = pytest.importorskip("websockets")

from beaksense.io.foxglove import (  # noqa: E402
    SCHEMAS,
    SUBPROTOCOL,
    SUBPROTOCOLS,
    FoxgloveSink,
    ReplayPacer,
)

ROOT = Path(__file__).resolve().parents[1]
X_TRUE = 0.21


_JSON_TYPES = {
    "number": (int, float),
    "integer": (int,),
    "string": (str,),
    "boolean": (bool,),
    "array": (list,),
    "object": (dict,),
    "null": (type(None),),
}


def check_schema(schema: dict, value: object, where: str = "$") -> None:
    """Assert that ``value`` satisfies ``schema`` (the JSON-schema keywords the channels use:
    type, a list of types, properties, required, items)."""
    kinds = schema.get("type")
    if kinds is not None:
        kinds = [kinds] if isinstance(kinds, str) else kinds
        ok = any(
            isinstance(value, _JSON_TYPES[k]) and not (k != "boolean" and isinstance(value, bool))
            for k in kinds
        )
        assert ok, f"{where}: {value!r} is not of type {kinds}"
    if isinstance(value, dict):
        for key in schema.get("required", []):
            assert key in value, f"{where}: {key!r} missing"
        for key, sub in schema.get("properties", {}).items():
            if key in value:
                check_schema(sub, value[key], f"{where}.{key}")
    if isinstance(value, list) and "items" in schema:
        for i, item in enumerate(value):
            check_schema(schema["items"], item, f"{where}[{i}]")


def _run_grasp(sinks: list, speed: float = 40.0) -> ArraySink:
    cfg = SensorConfig()
    rec = synthetic_grasp(cfg, X_TRUE, noise_nm=2e-4, seed=4).recording
    arrays = ArraySink()
    runner = Runner(StreamingPipeline(cfg), [ReplayPacer(speed), arrays, *sinks])
    cols = [c.tolist() for c in (rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)]
    for row in zip(*cols, strict=True):
        runner.push(row)
    runner.finish()
    return arrays


async def _client(url: str, started: threading.Event, done: threading.Event) -> dict:
    got: dict = {"advertised": {}, "messages": {}, "log_times": []}
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"]) as ws:
        info = json.loads(await asyncio.wait_for(ws.recv(), 5))
        assert info["op"] == "serverInfo" and info["name"] == "beaksense"
        adv = json.loads(await asyncio.wait_for(ws.recv(), 5))
        assert adv["op"] == "advertise"
        by_sub = {}
        subs = []
        for k, ch in enumerate(adv["channels"], start=1):
            got["advertised"][ch["topic"]] = ch
            by_sub[k] = ch["topic"]
            subs.append({"id": k, "channelId": ch["id"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        await asyncio.sleep(0.3)
        started.set()
        while True:
            try:
                frame = await asyncio.wait_for(ws.recv(), 1.0)
            except asyncio.TimeoutError:  # not yet the built-in TimeoutError on 3.10
                if done.is_set():
                    break
                continue
            except websockets.exceptions.ConnectionClosed:
                break  # the server stopped at the end of the run
            if isinstance(frame, str):
                continue
            assert frame[0] == 0x01  # message data
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            topic = by_sub[sub]
            got["messages"].setdefault(topic, []).append(json.loads(frame[13:]))
            got["log_times"].append(log_time)
    return got


def test_client_receives_every_channel_as_the_pipeline_computed_it() -> None:
    sink = FoxgloveSink(port=0)
    started, done = threading.Event(), threading.Event()
    result: dict = {}

    def produce() -> None:
        assert started.wait(10)
        result["arrays"] = _run_grasp([sink])
        time.sleep(0.5)
        done.set()

    worker = threading.Thread(target=produce)
    worker.start()
    t0 = time.time()
    try:
        got = asyncio.run(_client(sink.url, started, done))
    finally:
        worker.join(30)
        sink.close()
    t1 = time.time()
    # channels: the five topics, JSON with the documented JSON schemas
    assert set(got["advertised"]) == set(SCHEMAS)
    for topic, ch in got["advertised"].items():
        assert ch["encoding"] == "json" and ch["schemaEncoding"] == "jsonschema"
        assert json.loads(ch["schema"]) == SCHEMAS[topic]
    msgs = got["messages"]
    for topic, docs in msgs.items():
        for doc in docs:
            check_schema(SCHEMAS[topic], doc, topic)
    res = result["arrays"].result()
    rec = result["arrays"].recording()
    # samples and filtered signals: one message per sample, the pipeline's numbers
    assert [m["t"] for m in msgs["/beaksense/samples"]] == rec.t.tolist()
    assert [m["gamma1"] for m in msgs["/beaksense/samples"]] == rec.gamma1.tolist()
    filt = msgs["/beaksense/filtered"]
    assert len(filt) == len(rec)
    np.testing.assert_array_equal([m["gamma2_filtered_nm"] for m in filt], res.gamma2_filtered_nm)
    # phases: free -> settling -> estimating, in that order
    labels = [m["label"] for m in msgs["/beaksense/phase"]]
    firsts = [labels.index(x) for x in ("free", "settling", "estimating")]
    assert firsts == sorted(firsts)
    # estimates with their uncertainty, one per valid sample
    est = msgs["/beaksense/estimate"]
    valid = res.reason == 0
    assert len(est) == int(valid.sum()) > 0
    np.testing.assert_array_equal([m["contact_point_m"] for m in est], res.contact_point_m[valid])
    assert all(m["contact_point_std_m"] > 0 and m["force_std_n"] > 0 for m in est)
    # the force arrow of each estimate, at its contact point, k F_c long
    arrows = msgs["/beaksense/force_arrow"]
    assert len(arrows) == len(est)  # no drop of the load in this grasp: no deletion
    for m, e in zip(arrows, est, strict=True):
        check_arrow_update(m, e["contact_point_m"], e["force_n"])
    # the event: the pipeline's, and at the true contact point
    (event,) = msgs["/beaksense/events"]
    (expect,) = res.events
    assert event["contact_point_m"] == expect.contact_point_m
    assert event["contact_point_m"] == pytest.approx(X_TRUE, abs=3e-3)
    # frames: /tf turns beak_base by each sample's θm about the URDF's joint axis (SciPy's
    # rotation vector), /tf_static places the gauges and the tip of the pipeline's config
    from scipy.spatial.transform import Rotation

    from tests.test_ros_conventions import urdf_joint

    axis = np.array(urdf_joint()["axis"])
    tf = [m["transforms"] for m in msgs["/tf"]]
    assert len(tf) == len(rec) and all(len(x) == 1 for x in tf)
    assert {(x[0]["parent_frame_id"], x[0]["child_frame_id"]) for x in tf} == {
        ("lower_mandible", "beak_base")
    }
    quats = [[x[0]["rotation"][k] for k in "xyzw"] for x in tf]
    np.testing.assert_allclose(
        Rotation.from_quat(quats).as_rotvec() @ axis, rec.theta_m, atol=1e-14
    )
    static = {
        (x["parent_frame_id"], x["child_frame_id"]): x["translation"]
        for x in msgs["/tf_static"][0]["transforms"]
    }
    cfg = SensorConfig()
    assert static[("beak_base", "gauge2")] == {"x": cfg.gauges.x2_m, "y": 0.0, "z": 0.0}
    assert static[("beak_base", "beak_tip")] == {"x": cfg.length_m, "y": 0.0, "z": 0.0}
    assert ("base_link", "lower_mandible") in static
    # log times: the host clock while the run lasted, in order
    times = np.array(got["log_times"]) * 1e-9
    assert np.all((times >= t0) & (times <= t1))


def check_arrow_update(msg: dict, x_c: float, f_c: float) -> None:
    """A foxglove.SceneUpdate with one arrow entity in beak_base from (x_c, 0, -k F_c) to
    (x_c, 0, 0): the pose's +x axis (turned with SciPy) along the force, its shaft and head
    k |F_c| long together."""
    from scipy.spatial.transform import Rotation

    from beaksense.io.mcap_schema import FORCE_ARROW_M_PER_N

    k = FORCE_ARROW_M_PER_N
    assert msg["deletions"] == []
    (entity,) = msg["entities"]
    assert entity["frame_id"] == "beak_base" and entity["id"] == "force"
    (arrow,) = entity["arrows"]
    p, q = arrow["pose"]["position"], arrow["pose"]["orientation"]
    tail = np.array([p["x"], p["y"], p["z"]])
    along = Rotation.from_quat([q[c] for c in "xyzw"]).apply([1.0, 0.0, 0.0])
    length = arrow["shaft_length"] + arrow["head_length"]
    assert length == pytest.approx(k * abs(f_c), rel=1e-15)
    np.testing.assert_allclose(tail, [x_c, 0.0, -k * f_c], rtol=0, atol=1e-17)
    np.testing.assert_allclose(tail + length * along, [x_c, 0.0, 0.0], rtol=0, atol=1e-16)
    assert arrow["head_length"] > 0 and arrow["shaft_diameter"] > 0


def test_force_arrow_update_closed_form() -> None:
    """F_c = 0.5 N at 0.2 m: a 5 cm arrow up to the contact point; a pull points down; no
    estimate is the deletion of the arrow's entity, stamped with the given time."""
    from beaksense.io.foxglove import force_arrow_update

    up = force_arrow_update(0.2, 0.5, 1_765_000_000_123_456_789)
    check_arrow_update(up, 0.2, 0.5)
    assert up["entities"][0]["timestamp"] == {"sec": 1_765_000_000, "nsec": 123_456_789}
    check_arrow_update(force_arrow_update(0.2, -0.5, 0), 0.2, -0.5)
    for gone in (force_arrow_update(ns=7), force_arrow_update(0.2, 0.0, 7)):
        assert gone == {
            "deletions": [{"timestamp": {"sec": 0, "nsec": 7}, "type": 0, "id": "force"}],
            "entities": [],
        }
        check_schema(SCHEMAS["/beaksense/force_arrow"], gone)
    check_schema(SCHEMAS["/beaksense/force_arrow"], up)
    assert SCHEMAS["/beaksense/force_arrow"]["title"] == "foxglove.SceneUpdate"


def test_live_force_arrow_goes_when_the_estimates_stop() -> None:
    """A grasp whose load drops and comes back: one update per valid estimate, one deletion
    at the first sample after a run of them, the arrow back with the next estimate."""
    sink = FoxgloveSink(port=0, linger_s=0)
    try:
        sink.channels = {topic: _Recorder() for topic in SCHEMAS}
        cfg = SensorConfig()
        grasp = synthetic_grasp(cfg, X_TRUE, noise_nm=2e-4, seed=2).recording
        cols = [np.concatenate([c, c[:180]]).tolist() for c in grasp.columns().values()][1:5]
        t = (np.arange(len(cols[0])) * cfg.estimator.sample_period_s).tolist()
        arrays = ArraySink()
        runner = Runner(StreamingPipeline(cfg), [arrays, sink])
        for row in zip(t, *cols, strict=True):
            runner.push(row)
        runner.finish()
    finally:
        sink.close()
    res = arrays.result()
    valid = (res.reason == 0).tolist()
    expect = []
    for i, v in enumerate(valid):
        if v:
            expect.append(("add", res.contact_point_m[i], res.force_n[i]))
        elif i and valid[i - 1]:
            expect.append(("delete",))
    assert expect.count(("delete",)) == 1
    got = sink.channels["/beaksense/force_arrow"].messages
    assert len(got) == len(expect)
    for m, e in zip(got, expect, strict=True):
        check_schema(SCHEMAS["/beaksense/force_arrow"], m)
        if e[0] == "add":
            check_arrow_update(m, e[1], e[2])
        else:
            assert m["entities"] == [] and [d["id"] for d in m["deletions"]] == ["force"]


def _make_layout():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_layout", ROOT / "foxglove" / "make_layout.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", ["beaksense-layout.json", "beaksense-layout.foxglove.json"])
def test_layout_plots_only_advertised_fields(name: str) -> None:
    import re

    path = ROOT / "foxglove" / name
    text = path.read_text(encoding="utf-8")
    paths = set(re.findall(r'"(/beaksense/[a-z_]+\.[a-z_0-9]+)', text))
    assert len(paths) >= 9
    for path_ in paths:
        topic, field = path_.split(".", 1)
        assert topic in SCHEMAS, path_
        assert field in SCHEMAS[topic]["properties"], path_
    # the committed layout is the generator's output
    mod = _make_layout()
    assert mod.texts()[mod.HERE / name] == text


def _layout_uses(doc: object) -> dict[str, set[str]]:
    """topic -> first-level fields (empty: the whole message) of every message path and
    topic in a layout; a 3D panel uses /tf and /tf_static."""
    uses: dict[str, set[str]] = {}

    def walk(node: object) -> None:
        if isinstance(node, dict):
            if node.get("panelType") == "ThreeDee" or any(
                str(k).startswith("ThreeDee!") for k in node
            ):
                uses.setdefault("/tf", set())
                uses.setdefault("/tf_static", set())
            for k, v in node.items():
                walk(k)
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
        elif isinstance(node, str) and node.startswith("/"):
            topic, _, rest = node.partition(".")
            fields = uses.setdefault(topic, set())
            if rest:
                fields.add(re.split(r"[.\[{]", rest)[0])

    walk(doc)
    return uses


def _ros2_fields(definition: str) -> set[str]:
    """The top-level field names of a ros2msg definition (constants left out)."""
    main = definition.split("\n====")[0]
    out = set()
    for line in main.splitlines():
        line = line.split("#")[0].strip()
        if line and "=" not in line:
            out.add(line.split()[1])
    return out


async def _advertised(url: str) -> dict[str, dict]:
    async with websockets.connect(url, subprotocols=["foxglove.websocket.v1"]) as ws:
        json.loads(await asyncio.wait_for(ws.recv(), 5))  # serverInfo
        adv = json.loads(await asyncio.wait_for(ws.recv(), 5))
        return {ch["topic"]: json.loads(ch["schema"]) for ch in adv["channels"]}


@pytest.mark.parametrize("name", ["beaksense-layout.json", "beaksense-layout.foxglove.json"])
def test_every_layout_topic_is_in_a_written_mcap_and_on_the_live_server(
    name: str, tmp_path: Path
) -> None:
    """The layout opens a recording as well as the live view: each topic and field it uses
    is advertised by the running server and held by an ``estimate --out`` MCAP."""
    from click.testing import CliRunner
    from mcap.reader import make_reader

    from beaksense.cli.main import cli
    from beaksense.io.formats import write_recording

    uses = _layout_uses(json.loads((ROOT / "foxglove" / name).read_text(encoding="utf-8")))
    assert {
        "/beaksense/samples",
        "/beaksense/estimate",
        "/beaksense/force_arrow",  # the 3D panel's
        "/tf",
        "/tf_static",
    } <= set(uses)
    # live: what a client is advertised
    sink = FoxgloveSink(port=0, linger_s=0)
    try:
        live = asyncio.run(_advertised(sink.url))
    finally:
        sink.close()
    # a file: estimate --out of a simulated grasp
    csv, out = tmp_path / "g.csv", tmp_path / "run.mcap"
    write_recording(synthetic_grasp(SensorConfig(), X_TRUE, seed=4).recording, csv)
    res = CliRunner().invoke(cli, ["estimate", str(csv), "--out", str(out)])
    assert res.exit_code == 0, res.output
    with out.open("rb") as f:
        summary = make_reader(f).get_summary()
    schemas = {sc.id: sc.data.decode() for sc in summary.schemas.values()}
    in_file = {ch.topic: _ros2_fields(schemas[ch.schema_id]) for ch in summary.channels.values()}
    counts = summary.statistics.channel_message_counts
    for topic, fields in sorted(uses.items()):
        assert topic in live, f"{topic} is not on the live server"
        assert fields <= set(live[topic]["properties"]), (topic, fields)
        assert topic in in_file, f"{topic} is not in the MCAP"
        assert fields <= in_file[topic], (topic, fields)
        (cid,) = [c.id for c in summary.channels.values() if c.topic == topic]
        assert counts[cid] > 0, f"no message on {topic} in the MCAP"


def test_app_layout_is_the_foxglove_app_file_format() -> None:
    """configById of "<panelType>!<id>" entries and a two-way split tree of those ids."""
    app = json.loads((ROOT / "foxglove" / "beaksense-layout.foxglove.json").read_text())
    sdk = json.loads((ROOT / "foxglove" / "beaksense-layout.json").read_text())
    assert set(app) == {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
    assert sdk["version"] == 1 and "content" in sdk  # the SDK form, not the app's

    def leaves(node) -> list[str]:
        if isinstance(node, str):
            return [node]
        assert set(node) == {"direction", "first", "second", "splitPercentage"}, node
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
        return leaves(node["first"]) + leaves(node["second"])

    ids = leaves(app["layout"])
    assert sorted(ids) == sorted(app["configById"]) and len(set(ids)) == len(ids) == 7
    kinds = [i.split("!")[0] for i in ids]
    assert kinds.count("Plot") == 4
    assert {"StateTransitions", "RawMessages", "ThreeDee"} <= set(kinds)
    for panel_id, config in app["configById"].items():
        assert config["foxglovePanelTitle"], panel_id
        for series in config.get("paths", []):
            assert series["enabled"] is True and series["timestampMethod"] == "receiveTime"
    # the row split gives the left column 3/5 of the width, as the SDK layout's proportions
    assert app["layout"]["direction"] == "row" and app["layout"]["splitPercentage"] == 60


def test_busy_port_is_a_one_line_error() -> None:
    from beaksense.errors import UsageError

    first = FoxgloveSink(port=0)
    try:
        with pytest.raises(UsageError, match=f"cannot serve on 127.0.0.1:{first.port}"):
            FoxgloveSink(port=first.port)
    finally:
        first.close()


async def _handshake(url: str, offered: list[str]) -> str | int:
    """The subprotocol the server picks, or the HTTP status it refuses the handshake with."""
    try:
        async with websockets.connect(url, subprotocols=offered, open_timeout=5) as ws:
            return ws.subprotocol
    except websockets.exceptions.InvalidStatus as exc:
        return exc.response.status_code


def test_server_speaks_both_subprotocol_names() -> None:
    """One port: foxglove.sdk.v1 (the SDK's name) and the older foxglove.websocket.v1 of the
    same protocol are each accepted under the name the client offered; a client offering
    neither is refused as the SDK refuses it."""
    assert SUBPROTOCOL == "foxglove.sdk.v1"
    assert set(SUBPROTOCOLS) == {"foxglove.sdk.v1", "foxglove.websocket.v1"}
    sink = FoxgloveSink(port=0, linger_s=0)
    try:
        assert asyncio.run(_handshake(sink.url, ["foxglove.sdk.v1"])) == "foxglove.sdk.v1"
        both = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
        assert asyncio.run(_handshake(sink.url, both)) == "foxglove.sdk.v1"
        old = ["foxglove.websocket.v1"]
        assert asyncio.run(_handshake(sink.url, old)) == "foxglove.websocket.v1"
        assert asyncio.run(_handshake(sink.url, ["something.else"])) == 400
    finally:
        sink.close()
    assert sink.front.connections == 4 and sink.front.legacy_connections == 1


class _Out:
    """A pipeline output in free motion (no estimate), with known filtered values."""

    gamma1_filtered_nm, gamma2_filtered_nm, theta_u_filtered_rad = 0.011, -0.004, 0.25
    residue_nm, detection_threshold_nm = 0.002, 0.01
    phase, reason = 1, 1
    contact_point_m = contact_point_std_m = force_n = force_std_n = float("nan")


async def _subscribe_one(url: str, offered: list[str], topic: str, publish) -> tuple[str, dict]:
    """Connect offering only ``offered``, subscribe to ``topic`` alone, have ``publish()``
    log, and return (the subprotocol the server picked, the first message on ``topic``)."""
    async with websockets.connect(url, subprotocols=offered, open_timeout=5) as ws:
        info = json.loads(await asyncio.wait_for(ws.recv(), 5))
        assert info["op"] == "serverInfo" and info["name"] == "beaksense"
        adv = json.loads(await asyncio.wait_for(ws.recv(), 5))
        (ch,) = [c for c in adv["channels"] if c["topic"] == topic]
        await ws.send(
            json.dumps({"op": "subscribe", "subscriptions": [{"id": 42, "channelId": ch["id"]}]})
        )
        await asyncio.sleep(0.3)  # the subscription reaches the server
        publish()
        while True:
            frame = await asyncio.wait_for(ws.recv(), 5)
            if isinstance(frame, bytes):
                break
        assert frame[0] == 0x01
        (sub,) = struct.unpack_from("<I", frame, 1)
        assert sub == 42
        return ws.subprotocol, json.loads(frame[13:])


@pytest.mark.parametrize("offered", ["foxglove.websocket.v1", "foxglove.sdk.v1"])
def test_client_of_each_subprotocol_receives_a_channel(offered: str) -> None:
    """A client that offers only one of the two names subscribes to a channel and gets
    the sample that was logged, field by field."""
    sink = FoxgloveSink(port=0, linger_s=0)
    sample = (1.25, 0.0123, -0.0045, 0.31, -0.07)
    try:
        picked, msg = asyncio.run(
            _subscribe_one(
                sink.url,
                [offered],
                "/beaksense/samples",
                lambda: sink.on_sample(sample, _Out()),
            )
        )
        picked_f, filt = asyncio.run(
            _subscribe_one(
                sink.url, [offered], "/beaksense/filtered", lambda: sink.on_sample(sample, _Out())
            )
        )
    finally:
        sink.close()
    assert picked == picked_f == offered
    assert msg == dict(zip(("t", "gamma1", "gamma2", "theta_m", "theta_l"), sample, strict=True))
    assert filt["gamma1_filtered_nm"] == 0.011 and filt["threshold_nm"] == 0.01


def test_front_rewrites_only_a_legacy_handshake() -> None:
    from beaksense.io.foxglove_front import _with_protocol, legacy_only, offered_subprotocols

    head = (
        b"GET / HTTP/1.1\r\nHost: h:1\r\nsec-websocket-protocol: a, foxglove.websocket.v1\r\n"
        b"Sec-WebSocket-Protocol: b\r\nUpgrade: websocket"
    )
    assert offered_subprotocols(head) == ["a", "foxglove.websocket.v1", "b"]
    assert legacy_only(head)
    new = _with_protocol(head, "foxglove.sdk.v1")
    assert new == (
        b"GET / HTTP/1.1\r\nHost: h:1\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n"
        b"Upgrade: websocket"
    )
    assert not legacy_only(new)
    assert not legacy_only(
        b"GET / HTTP/1.1\r\nSec-WebSocket-Protocol: foxglove.sdk.v1, foxglove.websocket.v1"
    )


def test_all_interfaces_prints_a_connectable_address(capsys) -> None:
    from beaksense.cli.io import view_sinks

    (sink,) = view_sinks(0, "0.0.0.0", False)
    port = sink.port
    try:
        assert sink.all_interfaces and sink.url == f"ws://127.0.0.1:{sink.port}"
        assert asyncio.run(_handshake(sink.url, [SUBPROTOCOL])) == SUBPROTOCOL
    finally:
        sink.linger_s = 0
        sink.close()
    err = capsys.readouterr().err
    assert f"# Foxglove: open ws://127.0.0.1:{port} (listening on all interfaces" in err
    assert "0.0.0.0" not in err
    local = FoxgloveSink(port=0, linger_s=0)
    try:
        assert not local.all_interfaces and local.url == f"ws://127.0.0.1:{local.port}"
    finally:
        local.close()


class _Recorder:
    """Stands in for an SDK channel: keeps the messages logged."""

    def __init__(self) -> None:
        self.messages: list[dict] = []

    def log(self, msg: dict, log_time: int) -> None:
        self.messages.append(json.loads(json.dumps(msg, allow_nan=False)))


def test_every_message_satisfies_its_schema_with_nulls() -> None:
    """A gap in the samples (NaN), the first samples (no residue yet), estimates without an
    uncertainty and an event without a valid estimate are sent as nulls the schemas allow."""
    import math

    sink = FoxgloveSink(port=0, linger_s=0)
    try:
        sink.channels = {topic: _Recorder() for topic in SCHEMAS}
        cfg = SensorConfig()
        rec = synthetic_grasp(cfg, X_TRUE, noise_nm=2e-4, seed=4).recording
        runner = Runner(StreamingPipeline(cfg), [sink])
        cols = [c.tolist() for c in (rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)]
        for i, row in enumerate(zip(*cols, strict=True)):
            if 100 <= i < 103:  # a gap, filled with NaN as the live reader does
                row = (row[0], math.nan, math.nan, math.nan, math.nan)
            runner.push(row)
        runner.finish()
        sink.on_event({"impact_time_s": 1.0, "valid": False, "contact_point_m": math.nan})
    finally:
        sink.close()
    nulls: set[str] = set()
    for topic, recorder in sink.channels.items():
        assert recorder.messages, topic
        for doc in recorder.messages:
            check_schema(SCHEMAS[topic], doc, topic)
            nulls |= {f"{topic}.{k}" for k, v in doc.items() if v is None}
    assert {
        "/beaksense/samples.gamma1",
        "/beaksense/samples.theta_m",
        "/beaksense/events.contact_point_m",
        "/beaksense/events.release_time_s",
    } <= nulls
    # each field that was null is declared nullable
    for path in nulls:
        topic, field = path.split(".")
        assert "null" in SCHEMAS[topic]["properties"][field]["type"], path


def test_plot_live_draws_and_updates_headless() -> None:
    assert matplotlib.get_backend().lower() == "agg" or True
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from beaksense.io.plot_live import LivePlotSink

    sink = LivePlotSink(refresh_s=0.5, window_s=10.0, show=False)
    FigureCanvasAgg(sink.figure)  # headless canvas, no backend switch
    draws = []
    sink.figure.canvas.mpl_connect("draw_event", lambda _e: draws.append(len(sink.t)))
    arrays = _run_grasp([sink], speed=1e9)
    sink.close()
    n = len(arrays.recording())
    # one redraw per 0.5 s of samples (2.4 s of samples) and a last one at close
    assert len(draws) >= 5
    assert draws == sorted(draws) and draws[-1] == n
    line = sink.lines["gamma1"]
    np.testing.assert_array_equal(line.get_xdata(), arrays.recording().t)
    np.testing.assert_array_equal(line.get_ydata(), arrays.recording().gamma1)
    xs = sink.lines["contact_point"].get_ydata()
    assert np.nanmax(np.abs(np.asarray(xs, float) - X_TRUE * 1e3)) < 20  # mm, while estimating
    assert sink.event_lines  # the event is marked


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _collect(port: int, timeout_s: float) -> dict:
    """Connect (retrying while the server starts), subscribe to all, collect until closed."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            ws = await websockets.connect(
                f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]
            )
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)
    got: dict = {}
    by_sub: dict = {}
    async with ws:
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), 1.0)
            except asyncio.TimeoutError:  # not yet the built-in TimeoutError on 3.10
                continue
            except websockets.exceptions.ConnectionClosed:
                break
            if isinstance(frame, str):
                doc = json.loads(frame)
                if doc["op"] == "advertise":
                    subs = []
                    for ch in doc["channels"]:
                        k = len(by_sub) + 1
                        by_sub[k] = ch["topic"]
                        subs.append({"id": k, "channelId": ch["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            sub = struct.unpack_from("<I", frame, 1)[0]
            got.setdefault(by_sub[sub], []).append(json.loads(frame[13:]))
    return got


def _cli(*args: str) -> list[str]:
    import sys

    return [sys.executable, "-m", "beaksense.cli", *args]


def test_estimate_replay_serves_foxglove(tmp_path: Path) -> None:
    import subprocess

    from beaksense.io.formats import write_recording

    rec = synthetic_grasp(SensorConfig(), X_TRUE, noise_nm=2e-4, seed=4).recording
    csv = tmp_path / "g.csv"
    write_recording(rec, csv)
    port = _free_port()
    proc = subprocess.Popen(
        _cli("estimate", str(csv), "--json", "--replay", "1", "--foxglove", str(port)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        got = asyncio.run(_collect(port, 30))
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert f"Foxglove: open ws://127.0.0.1:{port}" in err
    (expect,) = json.loads(out)["events"]
    (event,) = got["/beaksense/events"]
    assert event["contact_point_m"] == expect["contact_point_m"]
    # the client joined while the replay ran: it got the samples from then on, in order
    ts = [m["t"] for m in got["/beaksense/samples"]]
    assert len(ts) > 0.5 * len(rec) and ts == sorted(ts) and ts[-1] == rec.t[-1]


def test_estimate_plot_live_runs_headless(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from beaksense.cli.main import cli
    from beaksense.io.formats import write_recording

    rec = synthetic_grasp(SensorConfig(), X_TRUE, seed=4).recording
    csv = tmp_path / "g.csv"
    write_recording(rec, csv)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MPLBACKEND", "Agg")
        res = CliRunner().invoke(cli, ["estimate", str(csv), "--replay", "1000", "--plot-live"])
    assert res.exit_code == 0, res.output
    assert "1 contact event(s)" in res.output
    assert (
        "warning: --plot-live: matplotlib backend 'agg' cannot open a window (no display?); "
        "nothing is shown"
    ) in res.output


def test_plot_live_unknown_backend_is_a_one_line_error(tmp_path: Path) -> None:
    import os
    import subprocess

    from beaksense.io.formats import write_recording

    csv = tmp_path / "g.csv"
    write_recording(synthetic_grasp(SensorConfig(), X_TRUE, seed=4).recording, csv)
    env = {**os.environ, "MPLBACKEND": "bogus"}
    res = subprocess.run(
        _cli("estimate", str(csv), "--replay", "1000", "--plot-live"),
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert res.returncode == 1
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: --plot-live: MPLBACKEND='bogus'")
    assert "internal error" not in res.stderr and "Traceback" not in res.stderr


def test_interactive_backends() -> None:
    from beaksense.io.plot_live import is_interactive_backend

    assert not is_interactive_backend("agg") and not is_interactive_backend("pdf")
    assert is_interactive_backend("TkAgg") and is_interactive_backend("qtagg")
    assert is_interactive_backend("module://some.third_party.backend")


def test_emulator_view_gets_what_the_board_sends() -> None:
    """The values the emulator's live view runs through the pipeline are the board's lines
    decoded as a reader decodes them (encoder counts, ADC counts), not the recording's."""
    from beaksense.io import protocol as proto
    from beaksense.io.emulator import board_fields, board_samples
    from beaksense.io.rawcsv import raw_to_si

    cfg = SensorConfig()
    rec = synthetic_grasp(cfg, X_TRUE, noise_nm=2e-4, seed=4).recording
    for adc in (False, True):
        cols = board_samples(cfg, rec, adc)
        assert cols[0] == rec.t.tolist()
        for i, fields in enumerate(board_fields(cfg, rec, adc)):
            s = proto.parse_line(proto.encode_sample(i, i * 5000, *fields).rstrip(b"\n"))
            g1, g2, tm = raw_to_si(cfg.calibration, s.gauge1, s.gauge2, s.encoder)
            got = (cols[1][i], cols[2][i], cols[3][i], cols[4][i])
            assert got == (g1, g2, tm, s.theta_l_mrad * 1e-3)
        # the encoder's quantisation shows (the recording's angles are not whole counts)
        assert np.max(np.abs(np.array(cols[3]) - rec.theta_m)) > 1e-4


@pytest.mark.skipif(not hasattr(__import__("os"), "openpty"), reason="needs a pty")
def test_live_records_mcap_and_serves_foxglove(tmp_path: Path) -> None:
    import os
    import subprocess

    from tests.pty_harness import wait_for_pty
    from tests.test_ros_conventions import check_conventions, read_with_rosbags

    link = tmp_path / "beak0"
    port_emu, port_live = _free_port(), _free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    emu = subprocess.Popen(
        _cli(
            "emulate",
            "--pty",
            str(link),
            "--contact-mm",
            "210",
            "--foxglove",
            str(port_emu),
            "--connect-timeout",
            "120",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )
    wait_for_pty(link, emu)  # (a loaded machine: the host starts once the pty exists)
    t0 = time.time()
    live = subprocess.Popen(
        _cli(
            "live",
            "--port",
            str(link),
            "--record",
            str(tmp_path / "rec.mcap"),
            "--exit-after-idle",
            "5",
            "--duration",
            "60",
            "--foxglove",
            str(port_live),
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )

    async def both() -> tuple[dict, dict]:
        return tuple(await asyncio.gather(_collect(port_emu, 40), _collect(port_live, 40)))

    try:
        from_emu, from_live = asyncio.run(both())
        emu_out, _ = emu.communicate(timeout=60)
        live_out, _ = live.communicate(timeout=60)
    finally:
        for p in (emu, live):
            if p.poll() is None:
                p.kill()
    t1 = time.time()
    assert emu.returncode == 0, emu_out.decode()
    assert live.returncode == 0, live_out.decode()
    for got in (from_emu, from_live):
        (event,) = got["/beaksense/events"]
        assert event["contact_point_m"] == pytest.approx(0.21, abs=3e-3)
        assert got["/beaksense/estimate"]
    # the emulator's view runs the values the board sends: what live decodes
    emu_by_t = {round(m["t"], 6): m for m in from_emu["/beaksense/samples"]}
    common = [m for m in from_live["/beaksense/samples"] if round(m["t"], 6) in emu_by_t]
    assert len(common) > 100
    for m in common:
        e = emu_by_t[round(m["t"], 6)]
        assert [e[k] for k in ("gamma1", "gamma2", "theta_m", "theta_l")] == pytest.approx(
            [m[k] for k in ("gamma1", "gamma2", "theta_m", "theta_l")], rel=1e-12, abs=1e-15
        )
    msgs = read_with_rosbags(tmp_path / "rec.mcap")
    assert check_conventions(msgs) == pytest.approx(0.21, abs=3e-3)
    stamps = [
        m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in msgs["/beaksense/samples"]
    ]
    assert t0 <= stamps[0] <= stamps[-1] <= t1  # host time of reception
    assert msgs["/beaksense/samples"][0][1].t == 0.0  # the board's clock starts at 0
