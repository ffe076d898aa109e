"""The ROS 2 node (``beaksense ros2``), run for real over DDS.

``beaksense ros2 replay`` runs in a subprocess on a small simulated grasp; this process
subscribes to its topics as any ROS 2 node would (another DDS participant, on the
loopback, in a domain of its own) and checks what arrives against the file pipeline's
output for the same recording (``estimate_file``): every sample's joint states, every valid
estimate's contact point and wrench, the phase changes and the contact event. The
messages carry float64, so the numbers must be the same to the last bit. The node's
parameters (a TOML's value, replaced by a ``-p`` value) are read back through its
parameter service.

The ROS tests need rclpy and the message packages (the Jazzy wheels of the extra
``[ros2]``, Python 3.12: ``make test-ros2``); elsewhere they are skipped, and only the
command's error without them and the pure helpers are checked.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.io.formats import write_recording
from beaksense.synthetic import synthetic_grasp

ROOT = Path(__file__).resolve().parents[1]
X_TRUE = 0.24


def _has_ros2() -> bool:
    if any(
        importlib.util.find_spec(m) is None
        for m in ("rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "visualization_msgs")
    ):
        return False
    try:  # found is not enough: its libraries must load
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True


HAS_ROS2 = _has_ros2()
needs_ros2 = pytest.mark.skipif(
    not HAS_ROS2,
    reason="rclpy and the ROS 2 message packages are not installed (the extra [ros2]: "
    "the Jazzy wheels on Python 3.12; make test-ros2)",
)


def _has_msgs() -> bool:
    if not HAS_ROS2 or importlib.util.find_spec("beaksense_msgs") is None:
        return False
    try:
        from beaksense_msgs.msg import ContactEvent  # noqa: F401
    except ImportError:
        return False
    return True


HAS_MSGS = _has_msgs()
needs_msgs = pytest.mark.skipif(
    not HAS_MSGS,
    reason="the interface package beaksense_msgs is not installed (built from "
    "ros2/beaksense_msgs: colcon on a ROS 2 install, or make test-ros2)",
)


def test_ros2_is_there_where_required() -> None:
    """``make test-ros2`` sets BEAKSENSE_REQUIRE_ROS2 (and BEAKSENSE_REQUIRE_ROS2_MSGS=1
    where it built beaksense_msgs): there a skip would hide a broken venv."""
    if os.environ.get("BEAKSENSE_REQUIRE_ROS2") and not HAS_ROS2:
        pytest.fail("BEAKSENSE_REQUIRE_ROS2 is set but rclpy or a message package cannot load")
    if os.environ.get("BEAKSENSE_REQUIRE_ROS2_MSGS") == "1" and not HAS_MSGS:
        pytest.fail("BEAKSENSE_REQUIRE_ROS2_MSGS=1 but beaksense_msgs cannot load")


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "beaksense.cli", *args]


def _recording(tmp_path: Path) -> Path:
    rec = synthetic_grasp(SensorConfig(), X_TRUE, noise_nm=2e-4, seed=4).recording
    path = tmp_path / "grasp.csv"
    write_recording(rec, path)
    return path


# --- without ROS 2 (every environment) --------------------------------------------------


def test_missing_rclpy_is_one_line_naming_the_extra(tmp_path: Path, monkeypatch) -> None:
    """Before any work (the config named does not exist: its error would come later)."""
    from beaksense.cli.main import cli

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "rclpy" else real(name, *a)
    )
    csv = _recording(tmp_path)
    for args in (
        ["ros2", "replay", str(csv), "--config", str(tmp_path / "none.toml")],
        ["ros2", "live", "--port", str(tmp_path / "no-port"), "--duration", "1"],
    ):
        res = CliRunner().invoke(cli, args)
        assert res.exit_code == 1, res.output
        lines = res.output.strip().splitlines()
        assert len(lines) == 1, res.output
        assert "rclpy" in lines[0] and "pip install 'beaksense[ros2]'" in lines[0]
        assert "none.toml" not in lines[0]


def test_node_module_imports_without_rclpy() -> None:
    code = (
        "import sys, beaksense.io.ros2_node, beaksense.cli.ros2; "
        "sys.exit('rclpy' in sys.modules or 'std_msgs' in sys.modules)"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    assert subprocess.run([sys.executable, "-c", code], env=env, timeout=60).returncode == 0


def test_ros_arguments_must_follow_ros_args(tmp_path: Path) -> None:
    from beaksense.cli.main import cli

    res = CliRunner().invoke(cli, ["ros2", "replay", str(_recording(tmp_path)), "-p", "x:=1"])
    assert res.exit_code == 2 and "ROS arguments follow --ros-args" in res.output


def test_launch_description_runs_the_command_it_names() -> None:
    """ros2/launch/beaksense.launch.py (launch_ros is not installable here: a full ROS 2
    install has it) compiles, and every option it passes exists."""
    from beaksense.cli.main import cli

    path = ROOT / "ros2" / "launch" / "beaksense.launch.py"
    text = path.read_text(encoding="utf-8")
    compile(text, str(path), "exec")
    for command, options in (("live", ("--port", "--baud")), ("replay", ("--speed",))):
        res = CliRunner().invoke(cli, ["ros2", command, "--help"])
        assert res.exit_code == 0
        for option in (*options, "--stamp"):
            assert f'"{option}"' in text and option in res.output


def test_config_parameters_round_trip() -> None:
    from beaksense.io.ros2_node import apply_parameters, config_parameters

    cfg = SensorConfig()
    params = config_parameters(cfg)
    assert params["estimator.cutoff_rad_s"] == cfg.estimator.cutoff_rad_s
    assert params["beam.length_m"] == cfg.beam.length_m
    assert apply_parameters(cfg, params) is cfg  # nothing differs: nothing changes
    new = apply_parameters(cfg, {**params, "estimator.cutoff_rad_s": 18})  # an int, as -p gives
    assert new.estimator.cutoff_rad_s == 18.0 and new.beam == cfg.beam
    from beaksense.errors import ConfigError

    with pytest.raises(ConfigError, match=r"estimator\.cutoff_rad_s"):
        apply_parameters(cfg, {"estimator.cutoff_rad_s": -1.0})


def test_event_json_has_no_nan() -> None:
    from beaksense.io.ros2_node import event_json

    doc = json.loads(event_json({"force_n": math.nan, "points": [1.0, math.inf], "x": 0.25}))
    assert doc == {"force_n": None, "points": [1.0, None], "x": 0.25}


# --- over DDS ------------------------------------------------------------------------


def _typed_topics(typed: bool, string: type) -> list[tuple[str, type]]:
    if not typed:
        return [("/beaksense/events", string)]
    from beaksense_msgs.msg import ContactEstimate, ContactEvent, Sample

    return [
        ("/beaksense/events", ContactEvent),
        ("/beaksense/samples", Sample),
        ("/beaksense/estimate", ContactEstimate),
    ]


class _Subscriber:
    """A node in this process that keeps every message of the beaksense topics."""

    def __init__(self, domain_id: int, typed: bool = False) -> None:
        import rclpy
        from geometry_msgs.msg import PointStamped, WrenchStamped
        from rclpy.context import Context
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String, UInt8
        from visualization_msgs.msg import Marker

        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("beaksense_test_subscriber", context=self.context)
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE
        )
        self.got: dict[str, list] = {}
        for topic, kind in (
            ("/beaksense/joint_states", JointState),
            ("/beaksense/contact_point", PointStamped),
            ("/beaksense/contact_force", WrenchStamped),
            ("/beaksense/force_arrow", Marker),
            ("/beaksense/phase", UInt8),
            *_typed_topics(typed, String),
        ):
            box = self.got.setdefault(topic, [])
            self.node.create_subscription(kind, topic, box.append, qos)

    def parameters(self, node: str, names: list[str], timeout_s: float = 20.0) -> list:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        client = self.node.create_client(GetParameters, f"{node}/get_parameters")
        assert client.wait_for_service(timeout_sec=timeout_s), f"no {node}/get_parameters"
        future = client.call_async(GetParameters.Request(names=names))
        end = time.monotonic() + timeout_s
        while not future.done() and time.monotonic() < end:
            self.spin(0.05)
        assert future.done(), "get_parameters did not answer"
        return [parameter_value_to_python(v) for v in future.result().values]

    def spin(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def count(self) -> int:
        return sum(len(v) for v in self.got.values())

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@needs_ros2
def test_replay_publishes_what_the_file_pipeline_computes(tmp_path: Path, monkeypatch) -> None:
    from beaksense.io.mcap_io import ns_of, stamp_of_ns
    from beaksense.runner import estimate_file

    csv = _recording(tmp_path)
    toml = tmp_path / "sensor.toml"
    toml.write_text("[estimator]\npoint_memory_s = 0.1\n", encoding="utf-8")
    # the node's parameter (-p) replaces the TOML's value
    cfg = SensorConfig().with_values(estimator__point_memory_s=0.5)
    ref = estimate_file(csv, cfg, keep=True)
    res = ref.result
    rec = ref.recording
    # the parameter matters: the TOML's value alone gives other estimates
    other = estimate_file(csv, SensorConfig().with_values(estimator__point_memory_s=0.1), keep=True)
    valid = res.reason == Reason.VALID
    assert valid.sum() > 100 and len(ref.events) == 1
    assert not np.array_equal(other.result.contact_point_m[valid], res.contact_point_m[valid])

    params = tmp_path / "params.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    config_path: '{toml}'\n", encoding="utf-8")
    domain = 10 + os.getpid() % 90
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    sub = _Subscriber(domain)
    proc = subprocess.Popen(
        _cli(
            "ros2", "replay", str(csv), "--speed", "4", "--stamp", "sample",
            "--wait-for-subscribers", "60",
            # as ros2/launch/beaksense.launch.py runs it: a node name and a parameter file
            "--ros-args", "-r", "__node:=beak_grip", "--params-file", str(params),
            "-p", "estimator.point_memory_s:=0.5", "-p", "beaksense_msgs:=false",
        ),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        values = sub.parameters(
            "/beak_grip", ["config_path", "estimator.point_memory_s", "beam.length_m"]
        )
        assert values == [str(toml), 0.5, SensorConfig().beam.length_m]
        end = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < end:
            sub.spin(0.05)
        quiet = time.monotonic()
        while time.monotonic() - quiet < 1.0:  # what is still in flight
            n = sub.count()
            sub.spin(0.05)
            if sub.count() != n:
                quiet = time.monotonic()
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        sub.close()
    assert proc.returncode == 0, err
    assert f"# {len(rec)} samples replayed, 1 contact event(s)" in out, out + err

    got = sub.got
    expected_stamps = [stamp_of_ns(ns_of(t)) for t in rec.t.tolist()]
    joints = got["/beaksense/joint_states"]
    assert len(joints) == len(rec)  # every sample, none lost
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in joints] == expected_stamps
    assert all(list(m.name) == ["beak_opening", "lower_mandible"] for m in joints)
    assert all(m.header.frame_id == "beak_base" for m in joints)
    assert np.array_equal([m.position[0] for m in joints], rec.theta_m)
    assert np.array_equal([m.position[1] for m in joints], rec.theta_l)
    assert all(len(m.velocity) == 0 and len(m.effort) == 0 for m in joints)

    idx = np.flatnonzero(valid)
    points = got["/beaksense/contact_point"]
    forces = got["/beaksense/contact_force"]
    assert len(points) == len(forces) == idx.size
    want = [expected_stamps[i] for i in idx]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in points] == want
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in forces] == want
    xc, fc = res.contact_point_m[idx], res.force_n[idx]
    assert np.array_equal([m.point.x for m in points], xc)
    assert not any(m.point.y or m.point.z for m in points)
    f = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in forces])
    tq = np.array([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for m in forces])
    assert np.array_equal(f[:, 2], fc) and not f[:, :2].any()
    # torque about the clamp r × F with r = (x_c, 0, 0), F = (0, 0, F_c): one product, exact
    assert np.array_equal(tq, np.cross(np.column_stack([xc, 0 * xc, 0 * xc]), f))
    # and the wrench's line of action (F × τ / |F|²) passes through the contact point
    line = np.cross(f, tq) / np.sum(f * f, axis=1)[:, None]
    np.testing.assert_allclose(line[:, 0], xc, rtol=4 * np.finfo(float).eps)
    # the force arrow: one per estimate, stamped like it, from (x_c, 0, -k F_c) to
    # (x_c, 0, 0); a DELETE at each sample that ends a run of valid estimates
    from beaksense.io.mcap_io import FORCE_ARROW_M_PER_N

    arrows = got["/beaksense/force_arrow"]
    adds = [m for m in arrows if m.action == m.ADD]
    assert len(adds) == idx.size
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in adds] == want
    assert all(m.type == m.ARROW and m.header.frame_id == "beak_base" for m in adds)
    heads = np.array([[m.points[1].x, m.points[1].y, m.points[1].z] for m in adds])
    tails = np.array([[m.points[0].x, m.points[0].y, m.points[0].z] for m in adds])
    assert np.array_equal(heads[:, 0], xc) and not heads[:, 1:].any()
    np.testing.assert_allclose(heads - tails, FORCE_ARROW_M_PER_N * f, rtol=1e-15, atol=0)
    ends = [i + 1 for i in range(len(valid) - 1) if valid[i] and not valid[i + 1]]
    deletes = [m for m in arrows if m.action == m.DELETE]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in deletes] == [
        expected_stamps[i] for i in ends
    ]
    assert all(len(m.points) == 0 for m in deletes)
    # the estimates are near the truth (a check of the recording, not of the transport)
    assert abs(float(np.median(xc)) - X_TRUE) < 0.01

    phases = [m.data for m in got["/beaksense/phase"]]
    changes = [int(res.phase[0])] + [
        int(p) for a, p in zip(res.phase[:-1], res.phase[1:], strict=True) if p != a
    ]
    assert phases == changes

    events = [json.loads(m.data) for m in got["/beaksense/events"]]
    assert events == [json.loads(json.dumps(e.to_json())) for e in ref.events]
    assert events[0]["contact_point_m"] == ref.events[0].contact_point_m


@needs_ros2
@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")
def test_live_publishes_every_sample_the_board_sent(tmp_path: Path, monkeypatch) -> None:
    """An emulated board on a pty → ``beaksense ros2 live`` → this process: one joint state
    per good sample the emulator says it sent (its own account, not the reader's), with
    the angles of its encoder counts and θl, and the grasp's one event near the truth."""
    from beaksense.io.rawcsv import raw_to_si
    from tests.pty_harness import wait_for_pty

    domain = 10 + (os.getpid() + 45) % 90
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    link = tmp_path / "beak0"
    sent_path = tmp_path / "sent.json"
    emu = subprocess.Popen(
        _cli(
            "emulate", "--pty", str(link), "--faults", "", "--seed", "1",
            "--report", str(sent_path), "--connect-timeout", "120", "--speed", "4",
        ),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )  # fmt: skip
    sub = _Subscriber(domain)
    live = None
    try:
        wait_for_pty(link, emu)
        live = subprocess.Popen(
            _cli(
                "ros2", "live", "--port", str(link), "--exit-after-idle", "1.5",
                "--duration", "90", "--wait-for-subscribers", "60",
                "--ros-args", "-p", "beaksense_msgs:=false",
            ),
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        end = time.monotonic() + 150
        while live.poll() is None and time.monotonic() < end:
            sub.spin(0.05)
        quiet = time.monotonic()
        while time.monotonic() - quiet < 1.0:
            n = sub.count()
            sub.spin(0.05)
            if sub.count() != n:
                quiet = time.monotonic()
        out, err = live.communicate(timeout=30)
        emu_out, _ = emu.communicate(timeout=60)
    finally:
        for p in (emu, live):
            if p is not None and p.poll() is None:
                p.kill()
        sub.close()
    assert emu.returncode == 0, emu_out.decode()
    assert live.returncode == 0, err
    sent = json.loads(sent_path.read_text())
    good = sent["good"]
    assert len(good) == sent["sent_good"] > 100
    assert f"# {len(good)} samples received" in out, out + err

    cal = SensorConfig().calibration
    joints = sub.got["/beaksense/joint_states"]
    assert len(joints) == len(good)
    theta_m = [raw_to_si(cal, g1, g2, enc)[2] for _seq, _t, g1, g2, enc, _tl in good]
    assert [m.position[0] for m in joints] == theta_m
    assert [m.position[1] for m in joints] == [tl * 1e-3 for *_, tl in good]
    # stamped with the node's clock (host time), in arrival order
    stamps = np.array([_stamp_s(m.header.stamp) for m in joints])
    assert np.all(np.diff(stamps) >= 0) and abs(stamps[-1] - time.time()) < 600
    events = [json.loads(m.data) for m in sub.got["/beaksense/events"]]
    assert len(events) == 1 and events[0]["valid"]
    assert abs(events[0]["contact_point_m"] - X_TRUE) < 0.01
    points = sub.got["/beaksense/contact_point"]
    assert len(points) > 10
    assert abs(float(np.median([m.point.x for m in points])) - X_TRUE) < 0.01


def _spin_until_done(sub: _Subscriber, proc: subprocess.Popen, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while proc.poll() is None and time.monotonic() < end:
        sub.spin(0.05)
    quiet = time.monotonic()
    while time.monotonic() - quiet < 1.0:  # what is still in flight
        n = sub.count()
        sub.spin(0.05)
        if sub.count() != n:
            quiet = time.monotonic()


@needs_msgs
def test_replay_with_the_beaksense_msgs_types(tmp_path: Path, monkeypatch) -> None:
    """With beaksense_msgs installed, the MCAP writer's own types: every sample, every valid
    estimate with its 1σ, and the event, as the file pipeline computes them."""
    from beaksense.runner import estimate_file

    csv = _recording(tmp_path)
    ref = estimate_file(csv, SensorConfig(), keep=True)
    res, rec = ref.result, ref.recording
    domain = 10 + (os.getpid() + 20) % 90
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    sub = _Subscriber(domain, typed=True)
    proc = subprocess.Popen(
        _cli("ros2", "replay", str(csv), "--speed", "4", "--stamp", "sample",
             "--wait-for-subscribers", "60"),
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        _spin_until_done(sub, proc, 120)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        sub.close()
    assert proc.returncode == 0, err
    assert "/beaksense/events (beaksense_msgs/ContactEvent)" in err
    got = sub.got
    samples = got["/beaksense/samples"]
    assert len(samples) == len(rec)
    for name, column in (
        ("t", rec.t), ("gamma1", rec.gamma1), ("gamma2", rec.gamma2),
        ("theta_m", rec.theta_m), ("theta_l", rec.theta_l),
    ):  # fmt: skip
        assert np.array_equal([getattr(m, name) for m in samples], column), name
    idx = np.flatnonzero(res.reason == Reason.VALID)
    est = got["/beaksense/estimate"]
    assert len(est) == idx.size > 100
    for name in ("contact_point_m", "force_n", "contact_point_std_m", "force_std_n"):
        want = getattr(res, name)[idx]
        assert np.array_equal([getattr(m, name) for m in est], want, equal_nan=True), name
    assert np.isfinite([m.contact_point_std_m for m in est]).all()  # the beaksense method's σ
    (event,) = got["/beaksense/events"]
    (want,) = [e.to_json() for e in ref.events]
    for name, value in want.items():
        if name in ("frequency_consistent", "release_time_s", "release_index"):
            continue
        if not hasattr(event, name):
            continue
        got_value = getattr(event, name)
        if value is None:
            assert got_value == -1 or math.isnan(got_value), name
        elif isinstance(value, list):
            assert list(got_value) == value, name
        else:
            assert got_value == value, name
    assert event.released == (want["release_time_s"] is not None)
    assert event.valid and abs(event.contact_point_m - X_TRUE) < 0.01
