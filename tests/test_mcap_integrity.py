"""MCAP integrity and memory: CRCs verified on read, chunk sizes capped, constant memory.

A corrupt file must be an error naming the chunk, never a number: a byte flipped inside
a stored sample is caught by the chunk's CRC-32, a flip in the metadata by the data
section's CRC, and a byte-flip sweep over whole files gives, for every flip, either an
error or exactly the original numbers. Crafted chunks (a huge declared size, a
decompression bomb) are refused before their memory is spent.
"""

from __future__ import annotations

import math
import struct
import tracemalloc
import zlib
from pathlib import Path

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.errors import LogFormatError
from beaksense.io import mcap_io
from beaksense.io.formats import read_recording
from beaksense.recording import Recording

MAGIC = b"\x89MCAP0\r\n"


def _rec(n: int = 400, extras: bool = True) -> Recording:
    t = np.arange(n) * 0.005
    ex = {"truth": np.cos(t) * 0.1} if extras else {}
    return Recording.from_arrays(
        t, 0.01 * np.sin(t), -0.004 * np.cos(3 * t), 0.1 * t, 0 * t, extras=ex
    )


def _write(path: Path, rec: Recording, compression: str = "zstd") -> None:
    extras = list(rec.extras)
    with mcap_io.McapRecordingWriter(
        path, extras, "test", SensorConfig(), compression=compression, chunk_size=4096
    ) as w:
        for i in range(len(rec)):
            w.write_sample(
                float(rec.t[i]),
                float(rec.gamma1[i]),
                float(rec.gamma2[i]),
                float(rec.theta_m[i]),
                float(rec.theta_l[i]),
                [float(rec.extras[k][i]) for k in extras],
            )


def _same(a: Recording, b: Recording, n: int | None = None) -> bool:
    """``a`` equals ``b`` (its first ``n`` samples)."""
    cols = ("t", "gamma1", "gamma2", "theta_m", "theta_l")
    return all(np.array_equal(getattr(a, c), getattr(b, c)[:n]) for c in cols) and all(
        np.array_equal(a.extras[k], b.extras[k][:n]) for k in b.extras
    )


def test_fixed_layout_encoding_is_the_generic_cdr_encoding(tmp_path: Path) -> None:
    """The writer's hand-laid Sample/JointState/SampleExtras/TFMessage bytes = mcap_ros2's
    encoder."""
    from mcap_ros2._dynamic import serialize_dynamic

    path = tmp_path / "a.mcap"
    _write(path, _rec(5))
    enc = {
        name: serialize_dynamic(name, d)[name]
        for name, d in [
            ("beaksense_msgs/msg/Sample", mcap_io.SAMPLE_DEF),
            ("beaksense_msgs/msg/SampleExtras", mcap_io.EXTRAS_DEF),
            ("sensor_msgs/msg/JointState", mcap_io.JOINT_DEF),
            ("tf2_msgs/msg/TFMessage", mcap_io.TF_DEF),
        ]
    }
    channels: dict[int, str] = {}
    seen = {}
    for r in mcap_io.iter_records(path):
        if type(r).__name__ == "Channel":
            channels[r.id] = r.topic
        elif isinstance(r, mcap_io.RawMessage):
            seen.setdefault(channels[r.channel_id], []).append(bytes(r.data))
    rec = _rec(5)
    for i in range(5):
        t = float(rec.t[i])
        sec = int(t)
        header = {"stamp": {"sec": sec, "nanosec": round((t - sec) * 1e9)}, "frame_id": "beak_base"}
        sample = {
            "header": header,
            "t": t,
            "gamma1": float(rec.gamma1[i]),
            "gamma2": float(rec.gamma2[i]),
            "theta_m": float(rec.theta_m[i]),
            "theta_l": float(rec.theta_l[i]),
        }
        joints = {
            "header": header,
            "name": ["beak_opening", "lower_mandible"],
            "position": [float(rec.theta_m[i]), float(rec.theta_l[i])],
            "velocity": [],
            "effort": [],
        }
        extras = {"header": header, "values": [float(rec.extras["truth"][i])]}
        assert seen["/beaksense/samples"][i] == enc["beaksense_msgs/msg/Sample"](sample)
        assert seen["/beaksense/joint_states"][i] == enc["sensor_msgs/msg/JointState"](joints)
        assert seen["/beaksense/sample_extras"][i] == enc["beaksense_msgs/msg/SampleExtras"](extras)
        half = 0.5 * float(rec.theta_m[i])
        tf = {
            "transforms": [
                {
                    "header": {**header, "frame_id": "lower_mandible"},
                    "child_frame_id": "beak_base",
                    "transform": {
                        "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                        "rotation": {
                            "x": 0.0,
                            "y": 0.0 - math.sin(half),
                            "z": 0.0,
                            "w": math.cos(half),
                        },
                    },
                }
            ]
        }
        assert seen["/tf"][i] == enc["tf2_msgs/msg/TFMessage"](tf)


def test_flipped_sample_byte_is_a_crc_error_naming_the_chunk(tmp_path: Path) -> None:
    rec = _rec()
    path = tmp_path / "a.mcap"
    _write(path, rec, compression="none")
    data = bytearray(path.read_bytes())
    target = struct.pack("<d", float(rec.gamma1[300]))
    pos = data.index(target)
    data[pos + 3] ^= 0x10
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    # without a CRC check the flip is a silent different number (mcap's own reader):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with bad.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        g1 = [m.gamma1 for *_, m in reader.iter_decoded_messages(["/beaksense/samples"])]
    assert len(g1) == len(rec) and g1[300] != rec.gamma1[300]
    with pytest.raises(LogFormatError, match=r"bad\.mcap: MCAP chunk \d+ \(at byte \d+\): CRC-32"):
        read_recording(bad)
    with pytest.raises(LogFormatError, match="CRC-32 mismatch"):
        list(mcap_io.iter_mcap_samples(bad))


def test_flipped_metadata_byte_is_a_data_section_crc_error(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    _write(path, _rec())
    data = bytearray(path.read_bytes())
    pos = data.index(b"youngs_modulus_pa = ") + len(b"youngs_modulus_pa = ")
    data[pos] = ord("4") if data[pos] != ord("4") else ord("5")
    path.write_bytes(bytes(data))
    with pytest.raises(LogFormatError, match="data section: CRC-32 mismatch"):
        read_recording(path)


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_byte_flip_sweep_gives_an_error_or_the_same_numbers(
    tmp_path: Path, compression: str
) -> None:
    rec = _rec(200)
    path = tmp_path / "a.mcap"
    _write(path, rec, compression)
    good = read_recording(path)
    assert _same(good, rec)
    data = path.read_bytes()
    errors = same = 0
    step = max(1, len(data) // 300)
    for pos in range(0, len(data), step):
        flipped = bytearray(data)
        flipped[pos] ^= 0x5A
        path.write_bytes(bytes(flipped))
        try:
            got = read_recording(path)
        except LogFormatError:
            errors += 1
            continue
        assert _same(got, rec), f"byte {pos}: different numbers without an error"
        same += 1
    assert errors + same == len(range(0, len(data), step))
    assert errors > 0.5 * (errors + same)  # most bytes of the file are protected


def _file_with_chunk(compression: str, payload: bytes, declared: int, crc: int = 0) -> bytes:
    from mcap.data_stream import RecordBuilder
    from mcap.records import Chunk, DataEnd, Footer, Header

    b = RecordBuilder()
    b.write(MAGIC)
    Header(profile="ros2", library="test").write(b)
    Chunk(
        compression=compression,
        data=payload,
        message_start_time=0,
        message_end_time=0,
        uncompressed_crc=crc,
        uncompressed_size=declared,
    ).write(b)
    DataEnd(data_section_crc=0).write(b)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    b.write(MAGIC)
    return b.end()


def test_huge_declared_chunk_is_refused_before_decompressing(tmp_path: Path) -> None:
    import zstandard

    path = tmp_path / "huge.mcap"
    path.write_bytes(_file_with_chunk("zstd", zstandard.compress(b"\0" * 1000), 3 * 2**30))
    tracemalloc.start()
    try:
        with pytest.raises(LogFormatError, match=r"chunk 0 .*3221225472 bytes uncompressed"):
            read_recording(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5e6


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_decompression_bomb_is_stopped_at_the_declared_size(
    tmp_path: Path, compression: str
) -> None:
    """50 MB of zeros compress to a few kB; a chunk declaring 1 kB must not expand them."""
    big = b"\0" * 50_000_000
    if compression == "zstd":
        import zstandard

        payload = zstandard.compress(big)
    else:
        import lz4.frame

        payload = lz4.frame.compress(big)
    assert len(payload) < 300_000
    path = tmp_path / "bomb.mcap"
    path.write_bytes(_file_with_chunk(compression, payload, 1000, zlib.crc32(big[:1000])))
    tracemalloc.start()
    try:
        with pytest.raises(
            LogFormatError, match=r"chunk 0 .*decompresses to more than the 1000 bytes"
        ):
            read_recording(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5e6


def test_chunk_cap_is_a_parameter_and_names_the_limit(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    _write(path, _rec(2000))
    assert len(read_recording(path)) == 2000
    with pytest.raises(LogFormatError, match="limit of 1000 bytes"):
        mcap_io.read_mcap(path, max_chunk_bytes=1000)


@pytest.mark.parametrize("cut", [20, 200])
def test_file_cut_before_its_first_chunk_is_an_error(tmp_path: Path, cut: int) -> None:
    path = tmp_path / "a.mcap"
    _write(path, _rec())
    path.write_bytes(path.read_bytes()[:cut])
    with pytest.raises(LogFormatError, match=r"a\.mcap: MCAP"):
        read_recording(path)


@pytest.mark.parametrize("cut", [0.3, 0.6])
def test_file_cut_short_gives_its_complete_chunks_with_a_warning(
    tmp_path: Path, cut: float
) -> None:
    """A killed recording has no summary and ends inside a record: the samples of its
    complete chunks are read, exactly, with one warning saying how many."""
    from beaksense.errors import BeaksenseWarning

    rec = _rec()
    path = tmp_path / "a.mcap"
    _write(path, rec)
    data = path.read_bytes()
    path.write_bytes(data[: int(cut * len(data))])
    with pytest.warns(BeaksenseWarning, match=r"a\.mcap: the MCAP was cut short") as caught:
        got = read_recording(path)
    assert len(caught) == 1
    assert f"{len(got)} sample(s) recovered" in str(caught[0].message)
    assert 0 < len(got) < len(rec)
    assert set(got.extras) == set(rec.extras)
    assert _same(got, rec, len(got))
    with pytest.warns(BeaksenseWarning, match="cut short"):
        blocks = list(mcap_io.iter_mcap_blocks(path, block_rows=50))
    assert sum(len(b) for b in blocks) == len(got)


def test_file_cut_short_with_a_bad_chunk_is_still_an_error(tmp_path: Path) -> None:
    """Cut short is no licence for corruption: a complete chunk with a bad CRC is an error."""
    path = tmp_path / "a.mcap"
    _write(path, _rec(), compression="none")
    data = bytearray(path.read_bytes()[: len(path.read_bytes()) // 2])
    pos = data.find(struct.pack("<d", 0.005 * 10))  # a stored sample time
    assert pos > 0
    data[pos] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(LogFormatError, match=r"chunk \d+ .*CRC-32 mismatch"):
        read_recording(path)


def test_complete_file_with_a_record_running_past_its_end_is_an_error(tmp_path: Path) -> None:
    """A file that ends in the MCAP magic was finished: a record that runs past the end
    (a corrupt length) is an error, not a recording cut short."""
    path = tmp_path / "a.mcap"
    _write(path, _rec())
    data = path.read_bytes()
    # cut in the middle of the record that holds the file's midpoint (a cut within its
    # last 8 bytes would let the appended magic complete it, corrupt)
    start, half = 8, len(data) // 2
    while True:
        (length,) = struct.unpack_from("<Q", data, start + 1)
        if start + 9 + length > half:
            break
        start += 9 + length
    cut = start + 9 + length // 2
    path.write_bytes(data[:cut] + MAGIC)
    with pytest.raises(LogFormatError, match="the file ends"):
        read_recording(path)


def test_cut_summary_keeps_the_verified_data(tmp_path: Path) -> None:
    """The data section ends in its CRC; a file cut after it reads the same numbers, and
    the topic counts that ``info`` shows come from the data section."""
    rec = _rec()
    path = tmp_path / "a.mcap"
    _write(path, rec)
    whole = mcap_io.mcap_summary(path)
    path.write_bytes(path.read_bytes()[:-3])
    assert _same(read_recording(path), rec)
    assert mcap_io.mcap_summary(path) == whole
    assert ("/beaksense/samples", "beaksense_msgs/msg/Sample", len(rec)) in whole


def test_summary_of_a_file_cut_short_counts_its_complete_chunks(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    _write(path, _rec())
    path.write_bytes(path.read_bytes()[:6000])
    counts = {topic: n for topic, _, n in mcap_io.mcap_summary(path)}
    with pytest.warns(UserWarning, match="cut short"):
        n = len(read_recording(path))
    assert counts["/beaksense/samples"] >= n > 0


def test_reading_memory_does_not_grow_with_the_file(tmp_path: Path) -> None:
    peaks = []
    for n in (5_000, 40_000):
        path = tmp_path / f"r{n}.mcap"
        _write(path, _rec(n, extras=False))
        tracemalloc.start()
        try:
            count = sum(1 for _ in mcap_io.iter_mcap_samples(path))
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        assert count == n
    # 35 000 more samples: a leak of one float per sample would add 280 kB; allow 64 kB
    # for what other threads of the test process allocate meanwhile (tracemalloc sees them)
    assert peaks[1] < 1.3 * peaks[0] + 65_536, peaks


def test_config_travels_in_the_metadata(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    cfg = SensorConfig().with_values(beam__length_m=0.2, beam__mass_kg=0.004)
    with mcap_io.McapRecordingWriter(path, (), "test", cfg) as w:
        w.write_sample(0.0, 0.0, 0.0, 0.0, 0.0)
    back = mcap_io.read_mcap_config(path)
    assert (back.beam, back.gauges, back.estimator, back.calibration) == (
        cfg.beam,
        cfg.gauges,
        cfg.estimator,
        cfg.calibration,
    )
    plain = tmp_path / "b.mcap"
    with mcap_io.McapRecordingWriter(plain) as w:
        w.write_sample(0.0, 0.0, 0.0, 0.0, 0.0)
    assert mcap_io.read_mcap_config(plain) is None


def test_format_version_1_files_still_read(tmp_path: Path) -> None:
    """Files of the first format: extras as one field per column, written by mcap_ros2
    (the generic decoder path), events as JSON strings."""
    import json

    from mcap_ros2.writer import Writer

    path = tmp_path / "v1.mcap"
    rec = _rec(50)
    with path.open("wb") as f:
        w = Writer(f)
        s = w.register_msgdef("beaksense_msgs/msg/Sample", mcap_io.SAMPLE_DEF)
        ex = w.register_msgdef(
            "beaksense_msgs/msg/SampleExtras",
            "std_msgs/Header header\nfloat64 truth\n" + mcap_io.SAMPLE_DEF.split("\n", 6)[-1],
        )
        ev = w.register_msgdef("std_msgs/msg/String", "string data\n")
        w.add_metadata(
            "beaksense",
            {"format_version": "1", "extras": '["truth"]', "extras_fields": '["truth"]'},
        )
        for i in range(len(rec)):
            header = {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "beak_base"}
            row = {
                "header": header,
                "t": float(rec.t[i]),
                "gamma1": float(rec.gamma1[i]),
                "gamma2": float(rec.gamma2[i]),
                "theta_m": float(rec.theta_m[i]),
                "theta_l": float(rec.theta_l[i]),
            }
            w.write_message("/beaksense/samples", s, row, log_time=i)
            w.write_message(
                "/beaksense/sample_extras",
                ex,
                {"header": header, "truth": float(rec.extras["truth"][i])},
                log_time=i,
            )
        w.write_message("/beaksense/events", ev, {"data": json.dumps({"valid": False})}, 99)
        w.finish()
    assert _same(read_recording(path), rec)


def _rewrite(
    src: Path, dst: Path, reorder, metadata: bool = True, schema_data=lambda name, data: data
) -> None:
    """Copy an MCAP's messages, in the order ``reorder`` gives (a list of
    (topic, log time, data)), with or without its ``beaksense`` metadata, the schemas'
    data replaced by ``schema_data(name, data)``."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with src.open("rb") as f:
        reader = make_reader(f)
        meta = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        msgs, types = [], {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            types[channel.topic] = (schema.name, schema.data)
            msgs.append((channel.topic, message.log_time, message.data))
    with dst.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        if metadata:
            for name, data in meta:
                w.add_metadata(name, data)
        cids = {}
        for topic, (name, data) in types.items():
            sid = w.register_schema(name, "ros2msg", schema_data(name, data))
            cids[topic] = w.register_channel(topic, "cdr", sid)
        for topic, t, data in reorder(msgs):
            w.add_message(cids[topic], t, data, t)
        w.finish()


def test_extras_pair_with_their_sample_by_stamp_in_any_order(tmp_path: Path) -> None:
    """Extras written before their sample (at an equal time), or all the extras after
    all the samples, still pair with their sample; without the metadata the extras are
    named generically with a warning; the samples are never refused."""
    from beaksense.errors import BeaksenseWarning

    rec = _rec(120)
    src = tmp_path / "a.mcap"
    _write(src, rec)

    def extras_first(msgs):
        out = list(msgs)
        for i in range(len(out) - 1):
            if out[i][0] == "/beaksense/samples" and out[i + 1][0] == "/beaksense/sample_extras":
                out[i], out[i + 1] = out[i + 1], out[i]
        return out

    def by_topic(msgs):  # what a copy topic by topic gives
        return sorted(msgs, key=lambda m: m[0] != "/beaksense/samples")[: len(msgs)]

    for name, order in (("first", extras_first), ("window", lambda m: m)):
        dst = tmp_path / f"{name}.mcap"
        _rewrite(src, dst, order)
        assert _same(read_recording(dst), rec), name
    dst = tmp_path / "nometa.mcap"
    _rewrite(src, dst, extras_first, metadata=False)
    with pytest.warns(BeaksenseWarning, match="no 'beaksense' metadata names the 1 values"):
        got = read_recording(dst)
    assert np.array_equal(got.t, rec.t)
    assert np.array_equal(got.extras["extra_0"], rec.extras["truth"])
    # extras far from their sample (beyond the pairing window): dropped, samples kept
    dst = tmp_path / "apart.mcap"
    _rewrite(src, dst, by_topic)
    with pytest.warns(BeaksenseWarning, match=r"extras message\(s\) pair with no sample"):
        got = read_recording(dst)
    assert np.array_equal(got.t, rec.t)
    truth = got.extras["truth"]
    k = mcap_io.PAIRING_WINDOW
    assert np.array_equal(truth[-k:], rec.extras["truth"][-k:])  # the last ones in reach
    assert np.all(np.isnan(truth[: len(rec) - k - 1]))


def test_extras_without_a_sample_are_dropped_with_a_warning(tmp_path: Path) -> None:
    from beaksense.errors import BeaksenseWarning

    rec = _rec(50)
    src = tmp_path / "a.mcap"
    _write(src, rec)
    dst = tmp_path / "b.mcap"

    def orphan(msgs):  # the first sample lost, its extras kept
        first = next(i for i, m in enumerate(msgs) if m[0] == "/beaksense/samples")
        return msgs[:first] + msgs[first + 1 :]

    _rewrite(src, dst, orphan)
    with pytest.warns(BeaksenseWarning, match=r"1 /beaksense/sample_extras message\(s\)"):
        got = read_recording(dst)
    assert np.array_equal(got.t, rec.t[1:])
    assert np.array_equal(got.extras["truth"], rec.extras["truth"][1:])


def test_schema_without_its_definition_uses_the_shipped_one(tmp_path: Path) -> None:
    rec = _rec(60)
    src = tmp_path / "a.mcap"
    _write(src, rec)
    dst = tmp_path / "b.mcap"
    _rewrite(src, dst, lambda m: m, schema_data=lambda name, data: b"")
    assert _same(read_recording(dst), rec)

    from mcap.reader import make_reader
    from mcap.writer import Writer

    with dst.open("rb") as f:
        msgs = [(c.topic, m) for _, c, m in make_reader(f).iter_messages()]
    other = tmp_path / "c.mcap"
    with other.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        cid = w.register_channel(
            "/beaksense/samples", "cdr", w.register_schema("my_msgs/msg/Gauges", "ros2msg", b"")
        )
        for topic, m in msgs:
            if topic == "/beaksense/samples":
                w.add_message(cid, m.log_time, m.data, m.log_time)
        w.finish()
    with pytest.raises(
        LogFormatError, match=r"c\.mcap: schema 'my_msgs/msg/Gauges' of /beaksense/samples has no"
    ):
        read_recording(other)


def test_a_file_without_a_configuration_still_names_its_software_version(tmp_path: Path) -> None:
    from beaksense import __version__

    plain = tmp_path / "plain.mcap"
    with mcap_io.McapRecordingWriter(plain) as w:
        w.write_sample(0.0, 0.0, 0.0, 0.0, 0.0)
    meta = mcap_io.mcap_metadata(plain)
    assert meta["beaksense.version"] == __version__ and "beaksense.config" not in meta
    assert mcap_io.read_mcap_config(plain) is None
