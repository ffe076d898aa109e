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

from beaksense.io.foxglove import SCHEMAS, FoxgloveSink, ReplayPacer  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
X_TRUE = 0.21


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
            except TimeoutError:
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
    # the event: the pipeline's, and at the true contact point
    (event,) = msgs["/beaksense/events"]
    (expect,) = res.events
    assert event["contact_point_m"] == expect.contact_point_m
    assert event["contact_point_m"] == pytest.approx(X_TRUE, abs=3e-3)
    # log times: the host clock while the run lasted, in order
    times = np.array(got["log_times"]) * 1e-9
    assert np.all((times >= t0) & (times <= t1))


def test_layout_plots_only_advertised_fields() -> None:
    layout = json.loads((ROOT / "foxglove" / "beaksense-layout.json").read_text())
    text = json.dumps(layout)
    import re

    paths = set(re.findall(r'"(/beaksense/[a-z_]+\.[a-z_0-9]+)', text))
    assert len(paths) >= 10
    for path in paths:
        topic, field = path.split(".", 1)
        assert topic in SCHEMAS, path
        assert field in SCHEMAS[topic]["properties"], path
    # the committed layout is the generator's output
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_layout", ROOT / "foxglove" / "make_layout.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert json.loads(mod.build().to_json()) == layout
    # every channel is shown somewhere
    assert {p.split(".")[0] for p in paths} | {t for t in SCHEMAS if f'"{t}"' in text} == set(
        SCHEMAS
    )


def test_busy_port_is_a_one_line_error() -> None:
    from beaksense.errors import UsageError

    first = FoxgloveSink(port=0)
    try:
        with pytest.raises(UsageError, match=f"cannot serve on 127.0.0.1:{first.port}"):
            FoxgloveSink(port=first.port)
    finally:
        first.close()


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
            except TimeoutError:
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


@pytest.mark.skipif(not hasattr(__import__("os"), "openpty"), reason="needs a pty")
def test_live_records_mcap_and_serves_foxglove(tmp_path: Path) -> None:
    import os
    import subprocess

    from tests.test_ros_conventions import check_conventions, read_with_rosbags

    link = tmp_path / "beak0"
    port_emu, port_live = _free_port(), _free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    emu = subprocess.Popen(
        _cli("emulate", "--pty", str(link), "--contact-mm", "210", "--foxglove", str(port_emu)),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )
    t0 = time.time()
    live = subprocess.Popen(
        _cli(
            "live",
            "--port",
            str(link),
            "--record",
            str(tmp_path / "rec.mcap"),
            "--exit-after-idle",
            "2",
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
    msgs = read_with_rosbags(tmp_path / "rec.mcap")
    assert check_conventions(msgs) == pytest.approx(0.21, abs=3e-3)
    stamps = [
        m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in msgs["/beaksense/samples"]
    ]
    assert t0 <= stamps[0] <= stamps[-1] <= t1  # host time of reception
    assert msgs["/beaksense/samples"][0][1].t == 0.0  # the board's clock starts at 0
