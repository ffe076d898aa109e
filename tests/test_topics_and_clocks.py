"""Topics and clocks of ROS 2 recordings: ``--topic`` for namespaced bags and MCAP files,
the topics ``info`` lists, and ``--stamp-start`` for MCAP outputs written from files.

The bags are written by ``rosbags`` (as ``ros2 bag record`` of a namespaced node would);
the MCAP stamps are read back with the ``mcap`` library and its ROS 2 decoder, not with
beaksense's reader, and compared with the exact sum UNIX_S + t (rational arithmetic).
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from beaksense.cli.main import cli
from beaksense.config import SensorConfig
from beaksense.errors import BeaksenseWarning, LogFormatError, UsageError
from beaksense.io.formats import iter_blocks, iter_samples, read_recording, write_recording
from beaksense.io.mcap_io import SAMPLE_DEF, write_mcap
from beaksense.io.topics import resolve_samples_topic, sibling_topic
from beaksense.synthetic import synthetic_grasp

pytest.importorskip("rosbags")
pytest.importorskip("mcap_ros2")

CORE = ("t", "gamma1", "gamma2", "theta_m", "theta_l")


@pytest.fixture(scope="module")
def grasp():
    return synthetic_grasp(SensorConfig(), 0.22, noise_nm=2e-4, seed=3).recording


@pytest.fixture(scope="module")
def other_grasp():
    return synthetic_grasp(SensorConfig(), 0.15, noise_nm=2e-4, seed=5).recording


def write_bag(path: Path, streams: list[tuple[str, object]], storage: str = "sqlite3") -> int:
    """A rosbag2 bag with each (topic, recording) of ``streams`` as Sample messages, and a
    ``/chatter`` String every 50th sample of the first; returns the /chatter count."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(SAMPLE_DEF, "beaksense_msgs/msg/Sample"))
    Sample = store.types["beaksense_msgs/msg/Sample"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    String = store.types["std_msgs/msg/String"]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    chatter = 0
    with Writer(path, version=9, storage_plugin=plugin) as w:
        other = w.add_connection("/chatter", String.__msgtype__, typestore=store)
        for k, (topic, rec) in enumerate(streams):
            conn = w.add_connection(topic, Sample.__msgtype__, typestore=store)
            for i in range(len(rec)):
                t = float(rec.t[i])
                ns = 1_700_000_000_000_000_000 + round(t * 1e9)
                msg = Sample(
                    header=Header(
                        stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="beak_base"
                    ),
                    t=t,
                    gamma1=float(rec.gamma1[i]),
                    gamma2=float(rec.gamma2[i]),
                    theta_m=float(rec.theta_m[i]),
                    theta_l=float(rec.theta_l[i]),
                )
                w.write(conn, ns, store.serialize_cdr(msg, Sample.__msgtype__))
                if k == 0 and i % 50 == 0:
                    data = store.serialize_cdr(String(data="hi"), String.__msgtype__)
                    w.write(other, ns, data)
                    chatter += 1
    return chatter


def _same(rec, ref) -> None:
    for c in CORE:
        assert np.array_equal(getattr(rec, c), getattr(ref, c)), c


def _estimate_json(args: list[str]) -> dict:
    res = CliRunner().invoke(cli, ["estimate", *args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


# --- the rule ---------------------------------------------------------------------------


def test_topic_rule_on_names() -> None:
    names = ["/chatter", "/robot1/beaksense/samples", "/robot1/beaksense/sample_extras"]
    assert resolve_samples_topic("f", names, "/robot1") == "/robot1/beaksense/samples"
    assert resolve_samples_topic("f", names, "robot1/") == "/robot1/beaksense/samples"
    assert resolve_samples_topic("f", names, "/chatter") == "/chatter"
    with pytest.warns(BeaksenseWarning, match="reading /robot1/beaksense/samples, the only"):
        assert resolve_samples_topic("f", names) == "/robot1/beaksense/samples"
    both = [*names, "/beaksense/samples"]
    assert resolve_samples_topic("f", both) == "/beaksense/samples"  # the default, exactly
    with pytest.raises(LogFormatError, match="no topic /robot2 nor /robot2/beaksense/samples"):
        resolve_samples_topic("f", names, "/robot2")
    with pytest.raises(LogFormatError, match="is not a topic name"):
        resolve_samples_topic("f", names, " ")
    assert resolve_samples_topic("f", both, "/") == "/beaksense/samples"  # the root namespace
    with pytest.raises(LogFormatError, match="no topic / nor /beaksense/samples"):
        resolve_samples_topic("f", names, "/")  # the root namespace: no fallback
    assert sibling_topic("/robot1/beaksense/samples", "sample_extras") == (
        "/robot1/beaksense/sample_extras"
    )
    assert sibling_topic("/beaksense/samples", "sample_extras") == "/beaksense/sample_extras"


# --- rosbag2 ----------------------------------------------------------------------------


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_namespaced_bag_read_by_topic_and_by_namespace(tmp_path: Path, grasp, storage: str) -> None:
    bag = tmp_path / "bag"
    write_bag(bag, [("/robot1/beaksense/samples", grasp)], storage)
    import warnings

    for topic in ("/robot1/beaksense/samples", "/robot1", "robot1"):
        with warnings.catch_warnings():
            warnings.simplefilter("error", BeaksenseWarning)  # named: no warning
            _same(read_recording(bag, topic=topic), grasp)
            assert sum(len(b) for b in iter_blocks(bag, topic=topic)) == len(grasp)
            assert sum(1 for _ in iter_samples(bag, topic=topic)) == len(grasp)
    with pytest.warns(BeaksenseWarning, match="reading /robot1/beaksense/samples"):
        _same(read_recording(bag), grasp)  # the only namespaced one: taken, and said
    with pytest.raises(LogFormatError, match=r"no topic /robot2 .*/robot1/beaksense/samples"):
        read_recording(bag, topic="/robot2")
    csv = tmp_path / "same.csv"
    write_recording(grasp, csv)
    expect = _estimate_json([str(csv)])
    assert expect["events"], "the grasp has a contact"
    for mode in ("--blocks", "--streaming", "--batch"):
        assert _estimate_json([str(bag), "--topic", "/robot1", mode]) == expect
    res = CliRunner().invoke(cli, ["estimate", str(bag)])
    assert res.exit_code == 0, res.output
    assert "warning:" in res.stderr and "/robot1/beaksense/samples" in res.stderr


def test_namespaced_bag_without_stored_definitions(tmp_path: Path, grasp) -> None:
    from tests.test_rosbag_read import _blank_definitions

    bag = tmp_path / "bag"
    write_bag(bag, [("/robot1/beaksense/samples", grasp)], "sqlite3")
    _blank_definitions(bag, "sqlite3", "unknown")  # read by SQLite, not rosbags
    _same(read_recording(bag, topic="/robot1"), grasp)
    with pytest.raises(LogFormatError, match="no topic /robot2"):
        read_recording(bag, topic="/robot2")


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ambiguous_bag_names_the_candidates(
    tmp_path: Path, grasp, other_grasp, storage: str
) -> None:
    bag = tmp_path / "two"
    write_bag(
        bag,
        [("/robot1/beaksense/samples", grasp), ("/robot2/beaksense/samples", other_grasp)],
        storage,
    )
    with pytest.raises(
        LogFormatError,
        match=r"two: no /beaksense/samples topic, and 2 topics end in /beaksense/samples: "
        r"/robot1/beaksense/samples, /robot2/beaksense/samples; choose one with --topic",
    ):
        read_recording(bag)
    res = CliRunner().invoke(cli, ["estimate", str(bag)])
    assert res.exit_code == 1
    assert "/robot1/beaksense/samples, /robot2/beaksense/samples" in res.output
    assert "Traceback" not in res.output
    res = CliRunner().invoke(cli, ["info", str(bag)])  # the topics to choose from, then the error
    assert res.exit_code == 1
    lines = [line.split() for line in res.stdout.splitlines()]
    for topic, rec in (("/robot1", grasp), ("/robot2", other_grasp)):
        name = f"{topic}/beaksense/samples"
        assert [name, "beaksense_msgs/msg/Sample", str(len(rec))] in lines
    assert "choose one with --topic" in res.stderr
    _same(read_recording(bag, topic="/robot2"), other_grasp)
    _same(read_recording(bag, topic="/robot1/beaksense/samples"), grasp)
    (event,) = _estimate_json([str(bag), "--topic", "/robot2"])["events"]
    assert event["contact_point_m"] == pytest.approx(0.15, abs=3e-3)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_info_lists_the_topics_of_a_bag(tmp_path: Path, grasp, storage: str) -> None:
    bag = tmp_path / "bag"
    chatter = write_bag(bag, [("/robot1/beaksense/samples", grasp)], storage)
    assert chatter == math.ceil(len(grasp) / 50)
    runner = CliRunner()
    res = runner.invoke(cli, ["info", str(bag), "--topic", "/robot1"])
    assert res.exit_code == 0, res.output
    assert f"format rosbag2, {len(grasp)} samples" in res.output
    lines = [line.split() for line in res.output.splitlines()]
    assert ["/chatter", "std_msgs/msg/String", str(chatter)] in lines
    assert ["/robot1/beaksense/samples", "beaksense_msgs/msg/Sample", str(len(grasp))] in lines
    res = runner.invoke(cli, ["info", str(bag), "--topic", "/robot1", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["format"] == "rosbag2" and doc["samples"] == len(grasp)
    assert doc["topics"] == [
        {"topic": "/chatter", "message_type": "std_msgs/msg/String", "messages": chatter},
        {
            "topic": "/robot1/beaksense/samples",
            "message_type": "beaksense_msgs/msg/Sample",
            "messages": len(grasp),
        },
    ]


def test_calibrate_threshold_and_convert_take_the_topic(tmp_path: Path) -> None:
    from beaksense.synthetic import synthetic_free_motion

    free = synthetic_free_motion(SensorConfig(), noise_nm=5e-4, seed=1)
    bag = tmp_path / "free"
    write_bag(bag, [("/robot1/beaksense/samples", free)])
    csv = tmp_path / "free.csv"
    write_recording(free, csv)
    runner = CliRunner()
    by_csv = runner.invoke(cli, ["calibrate-threshold", str(csv), "--json"])
    by_bag = runner.invoke(cli, ["calibrate-threshold", str(bag), "--topic", "/robot1", "--json"])
    assert by_csv.exit_code == 0 and by_bag.exit_code == 0, by_bag.output
    gamma = json.loads(by_csv.stdout)["impact_threshold_nm"]
    assert json.loads(by_bag.stdout)["impact_threshold_nm"] == gamma
    out = tmp_path / "free_copy.csv"
    res = runner.invoke(cli, ["convert", str(bag), str(out), "--topic", "/robot1"])
    assert res.exit_code == 0, res.output
    _same(read_recording(out), free)


# --- MCAP inputs ------------------------------------------------------------------------


def _namespaced_copy(src: Path, dst: Path, namespace: str) -> None:
    """``src`` (a beaksense MCAP) with every topic moved under ``namespace``, as a ROS 2
    recorder of a namespaced node writes it; schemas and metadata kept."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with src.open("rb") as f:
        reader = make_reader(f)
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        msgs = [(s, c.topic, m) for s, c, m in reader.iter_messages(log_time_order=False)]
    with dst.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        for name, data in metadata:
            w.add_metadata(name, data)
        cids: dict[str, int] = {}
        for schema, topic, m in msgs:
            if topic not in cids:
                sid = w.register_schema(schema.name, schema.encoding, schema.data)
                cids[topic] = w.register_channel(namespace + topic, "cdr", sid)
            w.add_message(cids[topic], m.log_time, m.data, m.publish_time)
        w.finish()


def test_namespaced_mcap_reads_its_samples_and_extras(tmp_path: Path, grasp) -> None:
    truth = np.cos(grasp.t) * 0.1
    rec = type(grasp).from_arrays(*(getattr(grasp, c) for c in CORE), extras={"truth": truth})
    plain = tmp_path / "plain.mcap"
    write_mcap(rec, plain)
    ns = tmp_path / "ns.mcap"
    _namespaced_copy(plain, ns, "/robot1")
    for topic in ("/robot1", "/robot1/beaksense/samples"):
        got = read_recording(ns, topic=topic)
        _same(got, grasp)
        assert np.array_equal(got.extras["truth"], truth)  # from the sibling sample_extras
        blocks = list(iter_blocks(ns, topic=topic))
        assert np.array_equal(np.concatenate([b.extras["truth"] for b in blocks]), truth)
    with pytest.warns(BeaksenseWarning, match="reading /robot1/beaksense/samples"):
        _same(read_recording(ns), grasp)
    with pytest.raises(LogFormatError, match="no topic /robot2"):
        read_recording(ns, topic="/robot2")
    expect = _estimate_json([str(plain)])
    assert _estimate_json([str(ns), "--topic", "/robot1"]) == expect
    res = CliRunner().invoke(cli, ["info", str(ns), "--topic", "/robot1", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["samples"] == len(grasp)
    topics = {t["topic"]: t["messages"] for t in doc["topics"]}
    assert topics["/robot1/beaksense/samples"] == len(grasp)
    assert topics["/robot1/beaksense/sample_extras"] == len(grasp)


def test_topic_of_a_csv_is_refused(tmp_path: Path, grasp) -> None:
    csv = tmp_path / "g.csv"
    write_recording(grasp, csv)
    with pytest.raises(UsageError, match=r"--topic /robot1: .*g.csv is csv, which has no topics"):
        read_recording(csv, topic="/robot1")
    res = CliRunner().invoke(cli, ["estimate", str(csv), "--topic", "/robot1"])
    assert res.exit_code == 1 and "has no topics" in res.output


# --- --stamp-start ----------------------------------------------------------------------


def _stamps(path: Path, topic: str) -> list[tuple[int, int, int, float | None]]:
    """(log time, publish time, header.stamp [ns], t or None) of each message on
    ``topic``, read with the mcap library's ROS 2 decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, m, msg in reader.iter_decoded_messages(topics=[topic], log_time_order=False):
            header = msg.transforms[0].header if topic == "/tf_static" else msg.header
            stamp = header.stamp.sec * 10**9 + header.stamp.nanosec
            out.append((m.log_time, m.publish_time, stamp, getattr(msg, "t", None)))
    return out


def _exactly_offset(ns: int, start_ns: int, t: float) -> bool:
    """``ns`` is ``start_ns + t·1e9`` rounded to the nearest nanosecond (within the
    half-nanosecond of that rounding and the 2⁻⁵³ of one double product)."""
    exact = start_ns + Fraction(t) * 10**9
    return abs(Fraction(ns) - exact) <= Fraction(1, 2) + Fraction(1, 10**6)


def test_stamp_start_offsets_the_mcap_clock_and_nothing_else(tmp_path: Path, grasp) -> None:
    csv = tmp_path / "g.csv"
    write_recording(grasp, csv)
    start_s, start_ns = "1700000000.123456789", 1_700_000_000_123_456_789
    runner = CliRunner()
    conv = tmp_path / "conv.mcap"
    res = runner.invoke(cli, ["convert", str(csv), str(conv), "--stamp-start", start_s])
    assert res.exit_code == 0, res.output
    samples = _stamps(conv, "/beaksense/samples")
    assert len(samples) == len(grasp)
    for (log, pub, stamp, t), t_ref in zip(samples, grasp.t.tolist(), strict=True):
        assert t == t_ref  # the t field is the sample time, unchanged
        assert log == pub == stamp
        assert _exactly_offset(log, start_ns, t_ref), (log, t_ref)
    assert grasp.t[0] == 0.0 and samples[0][0] == start_ns  # digits kept to the nanosecond
    (tf,) = _stamps(conv, "/tf_static")
    assert tf[0] == tf[2] == start_ns
    _same(read_recording(conv), grasp)  # read back: the same samples

    plain = tmp_path / "plain.mcap"
    stamped = tmp_path / "stamped.mcap"
    expect = _estimate_json([str(csv), "--out", str(plain)])
    assert _estimate_json([str(csv), "--out", str(stamped), "--stamp-start", start_s]) == expect
    assert _estimate_json([str(stamped)]) == expect  # estimates do not depend on the clock
    ests = _stamps(stamped, "/beaksense/estimate")
    ests0 = _stamps(plain, "/beaksense/estimate")
    assert ests and len(ests) == len(ests0)
    for (log, pub, stamp, _), (log0, _, stamp0, _) in zip(ests, ests0, strict=True):
        assert log == pub == stamp and stamp0 == log0
        assert log - log0 == start_ns  # the same instants, on the UNIX clock
    assert _stamps(plain, "/beaksense/samples")[0][0] == 0  # default: the sample times


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("-1", "is negative"),
        ("nan", "is not a finite number"),
        ("inf", "is not a finite number"),
        ("1e10", "the last second a ROS 2 builtin_interfaces/Time holds"),
        ("soon", "is not a number of seconds"),
    ],
)
def test_stamp_start_refuses_bad_times(tmp_path: Path, grasp, value: str, message: str) -> None:
    csv = tmp_path / "g.csv"
    write_recording(grasp, csv)
    out = tmp_path / "o.mcap"
    for args in (["convert", str(csv), str(out)], ["estimate", str(csv), "--out", str(out)]):
        res = CliRunner().invoke(cli, [*args, "--stamp-start", value])
        assert res.exit_code == 2, res.output
        assert "--stamp-start" in res.output and message in res.output
        assert not out.exists()


def test_stamp_start_needs_an_mcap_output(tmp_path: Path, grasp) -> None:
    csv = tmp_path / "g.csv"
    write_recording(grasp, csv)
    runner = CliRunner()
    res = runner.invoke(cli, ["estimate", str(csv), "--stamp-start", "1700000000"])
    assert res.exit_code == 2 and "give --out" in res.output
    res = runner.invoke(cli, ["convert", str(csv), str(tmp_path / "c.csv"), "--stamp-start", "1"])
    assert res.exit_code == 2 and "an MCAP DST" in res.output
    from beaksense.io.mcap_io import McapRecordingWriter

    with pytest.raises(UsageError, match="negative"):
        McapRecordingWriter(tmp_path / "w.mcap", stamp_start_ns=-1)
    with pytest.raises(UsageError, match="not to host time"):
        McapRecordingWriter(tmp_path / "w.mcap", time_base="host", stamp_start_ns=1)
