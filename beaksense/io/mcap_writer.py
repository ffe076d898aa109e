"""Writing MCAP recordings: :class:`McapRecordingWriter` (streaming, constant memory) and
:func:`write_mcap` (a whole recording).

The messages, topics and stamps are those of :mod:`beaksense.io.mcap_schema`; the
per-sample messages and the force arrow (a message per valid estimate) are encoded with its
fixed CDR layouts, the rest by ``mcap_ros2``. The metadata record ``beaksense`` holds the
format version, the software version, the source, the time base, the extras' column names
and the full resolved sensor configuration (:mod:`beaksense.io.provenance`).
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Iterable
from pathlib import Path
from typing import IO, Any, NamedTuple, cast

from beaksense.errors import LogFormatError, MissingExtraError, UsageError
from beaksense.io import frames as _frames
from beaksense.io.mcap_schema import (
    ARROW_MID,
    ARROW_TAIL,
    CDR_LE,
    ESTIMATE_DEF,
    EVENT_DEF,
    EXTRAS_DEF,
    FORMAT_VERSION,
    FRAME_ID,
    JOINT_DEF,
    JOINT_MID,
    JOINT_TAIL,
    MARKER_DEF,
    PARENT_FRAME_ID,
    POINT_DEF,
    SAMPLE_DEF,
    SAMPLE_MID,
    TF_DEF,
    TF_HEAD,
    TF_MID,
    TF_STATIC_QOS,
    TIME_BASES,
    TOPIC_ESTIMATE,
    TOPIC_EVENTS,
    TOPIC_EXTRAS,
    TOPIC_FORCE,
    TOPIC_FORCE_ARROW,
    TOPIC_JOINTS,
    TOPIC_PHASE,
    TOPIC_POINT,
    TOPIC_SAMPLES,
    TOPIC_TF,
    TOPIC_TF_STATIC,
    UINT8_DEF,
    WRENCH_DEF,
    event_message,
    extras_mid,
    force_arrow_marker,
    force_arrow_points,
    log_of_ns,
    ns_of,
    opt_float,
    software_version,
    stamp_of_ns,
    wrench_at,
)
from beaksense.io.provenance import VERSION_METADATA_KEY, comments_metadata, provenance_metadata
from beaksense.recording import Recording, check_extra_names


class _Schema(NamedTuple):
    id: int
    name: str
    data: bytes


class _Ros2Writer:
    """ROS 2 messages into an MCAP: chunk and data-section CRCs on, profile ``ros2``."""

    def __init__(self, output: Any, chunk_size: int, compression: Any) -> None:
        from mcap.writer import Writer

        self._writer = Writer(
            output,
            chunk_size=chunk_size,
            compression=compression,
            enable_crcs=True,
            enable_data_crcs=True,
        )
        self._writer.start(profile="ros2", library=f"beaksense {software_version()}")
        self._encoders: dict[int, Any] = {}
        self._channel_ids: dict[str, int] = {}

    def register_msgdef(self, name: str, text: str) -> _Schema:
        from mcap_ros2._dynamic import serialize_dynamic

        data = text.encode()
        sid = self._writer.register_schema(name, "ros2msg", data)
        self._encoders[sid] = serialize_dynamic(name, text)[name]
        return _Schema(sid, name, data)

    def write_message(self, topic: str, schema: _Schema, message: Any, log_time: int) -> None:
        cid = self._channel_ids.get(topic)
        if cid is None:
            cid = self._writer.register_channel(topic, "cdr", schema.id)
            self._channel_ids[topic] = cid
        self._writer.add_message(cid, log_time, self._encoders[schema.id](message), log_time)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def end_chunk(self) -> None:
        """Close the chunk in progress (if it holds a message), write it with its message
        indexes and flush the stream, with the public ``mcap.writer.Writer.flush``. The
        records already written then form complete, CRC-checked chunks.

        Raises
        ------
        MissingExtraError
            The installed ``mcap`` has no ``Writer.flush`` (it is in mcap 1.6).
        """
        flush = getattr(self._writer, "flush", None)
        if flush is None:
            raise MissingExtraError(
                "a live MCAP recording needs an mcap package with Writer.flush "
                "(mcap >= 1.6): pip install -U mcap"
            )
        flush()

    def finish(self) -> None:
        self._writer.finish()


class McapRecordingWriter:
    """Streaming MCAP writer: samples, then estimates and events as they come.

    Constant memory (the MCAP writer flushes each chunk). Call :meth:`close`.

    Parameters
    ----------
    path : path or binary file
        Output file (an open file is closed by :meth:`close`).
    extras : sequence of str
        Names of the extra columns that :meth:`write_sample` will be given.
    source : str
        Recorded in the ``beaksense`` metadata.
    cfg : SensorConfig, optional
        The resolved configuration, recorded in the metadata (key ``config``).
    time_base : str
        ``"sample"`` (stamps = sample time) or ``"host"`` (stamps given per message as
        ``stamp_s``, the host's UNIX time at reception); recorded in the metadata.
    parent_frame : str
        Root of the beak's frames in ``/tf_static`` (parent of ``lower_mandible``).
    chunk_size : int
        Target chunk size [bytes] (smaller chunks lose less of a live recording on a crash).
    compression : str
        Chunk compression: ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
    stamp_start_ns : int
        With ``time_base="sample"``: a UNIX time [ns] added to every stamp, so that a
        message at sample time ``t`` [s] has ``header.stamp`` and log/publish time
        ``stamp_start_ns + t·1e9`` (a player's clock then reads wall time). 0 (the default)
        stamps the sample times themselves. The samples' ``t`` field is not changed.
        Recorded in the metadata (key ``stamp_start_ns``) when not 0.

    Raises
    ------
    UsageError
        A negative ``stamp_start_ns``, or one given with ``time_base="host"``.
    LogFormatError
        An extra has the name of a core column
        (:func:`~beaksense.recording.check_extra_names`) or is given twice; checked before
        the file is opened.
    """

    def __init__(
        self,
        path: str | Path | Any,
        extras: Iterable[str] = (),
        source: str = "",
        cfg: Any = None,
        time_base: str = "sample",
        parent_frame: str = PARENT_FRAME_ID,
        chunk_size: int = 1024 * 1024,
        compression: str = "zstd",
        comments: Iterable[str] = (),
        stamp_start_ns: int = 0,
    ) -> None:
        from mcap.writer import CompressionType

        if time_base not in TIME_BASES:
            raise UsageError(f"time base {time_base!r} is not one of {', '.join(TIME_BASES)}")
        stamp_start_ns = int(stamp_start_ns)
        if stamp_start_ns < 0:
            raise UsageError(f"stamp start {stamp_start_ns} ns is negative (a UNIX time is >= 0)")
        if stamp_start_ns and time_base != "sample":
            raise UsageError("a stamp start applies to sample-time stamps, not to host time")
        self.stamp_start_ns = stamp_start_ns
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
        kinds["none"] = CompressionType.NONE
        if compression not in kinds:
            raise UsageError(f"compression {compression!r} is not one of zstd, lz4, none")
        kind = kinds[compression]
        names = list(extras)
        check_extra_names(names, "write MCAP", source or "the recording")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise LogFormatError(
                f"cannot write MCAP: duplicated extra column(s) {', '.join(dup)} of "
                f"{source or 'the recording'}"
            )
        self.time_base = time_base
        self.parent_frame = parent_frame
        if hasattr(path, "write"):  # an open binary file (a locked live recording)
            self._file: IO[bytes] = cast("IO[bytes]", path)
        else:
            self._file = Path(path).open("wb")  # noqa: SIM115 - closed in close()
        self._w = _Ros2Writer(self._file, chunk_size, kind)
        self.extras = names
        w = self._w
        self._s_sample = w.register_msgdef("beaksense_msgs/msg/Sample", SAMPLE_DEF)
        self._s_joint = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_DEF)
        self._s_estimate = w.register_msgdef("beaksense_msgs/msg/ContactEstimate", ESTIMATE_DEF)
        self._s_point = w.register_msgdef("geometry_msgs/msg/PointStamped", POINT_DEF)
        self._s_wrench = w.register_msgdef("geometry_msgs/msg/WrenchStamped", WRENCH_DEF)
        self._s_marker = w.register_msgdef("visualization_msgs/msg/Marker", MARKER_DEF)
        self._s_phase = w.register_msgdef("std_msgs/msg/UInt8", UINT8_DEF)
        self._s_event = w.register_msgdef("beaksense_msgs/msg/ContactEvent", EVENT_DEF)
        self._s_tf = w.register_msgdef("tf2_msgs/msg/TFMessage", TF_DEF)
        self._s_extras = None
        if self.extras:
            self._s_extras = w.register_msgdef("beaksense_msgs/msg/SampleExtras", EXTRAS_DEF)
        meta = {
            "format_version": FORMAT_VERSION,
            "software": "beaksense",
            "software_version": software_version(),
            "source": source,
            "time_base": time_base,
            "time_unit": "s",
            "extras": json.dumps(self.extras),
            "frame_id": FRAME_ID,
            "parent_frame_id": parent_frame,
        }
        if stamp_start_ns:
            meta["stamp_start_ns"] = str(stamp_start_ns)

        if cfg is not None:  # the configuration and version, as for every format
            meta.update(provenance_metadata(cfg))
        else:  # no configuration recorded; the version still is, as in Parquet
            meta[VERSION_METADATA_KEY] = software_version()
        meta.update(comments_metadata(comments))
        w.add_metadata("beaksense", meta)
        # /tf_static is latched in ROS 2 (transient local): offer that QoS to players.
        channel_id = w._writer.register_channel(
            topic=TOPIC_TF_STATIC,
            message_encoding="cdr",
            schema_id=self._s_tf.id,
            metadata={"offered_qos_profiles": TF_STATIC_QOS},
        )
        w._channel_ids[TOPIC_TF_STATIC] = channel_id
        # the per-sample messages are encoded here (fixed layouts), the rest by mcap_ros2
        self._raw = w._writer
        self._c_sample = self._channel(TOPIC_SAMPLES, self._s_sample)
        self._c_joint = self._channel(TOPIC_JOINTS, self._s_joint)
        self._c_tf = self._channel(TOPIC_TF, self._s_tf)  # one schema with /tf_static
        self._cfg = cfg
        self._c_extras = None
        if self._s_extras is not None:
            self._c_extras = self._channel(TOPIC_EXTRAS, self._s_extras)
            self._extras_mid = extras_mid(len(self.extras))
            self._extras_fmt = f"<{len(self.extras)}d"
        self._tf_written = False
        self._seq = 0
        self._phase = -1
        self._arrow_shown = False
        self.closed = False

    def _channel(self, topic: str, schema: _Schema) -> int:
        cid = self._raw.register_channel(topic=topic, message_encoding="cdr", schema_id=schema.id)
        self._w._channel_ids[topic] = cid
        return cid

    def _ns_at(self, t: float, stamp_s: float | None) -> int | None:
        """The stamp [ns] of a message at sample time ``t`` [s]: the host time ``stamp_s``,
        else ``t`` after the stamp start (None when not finite)."""
        if stamp_s is not None:
            return ns_of(stamp_s)
        ns = ns_of(t)
        return None if ns is None else ns + self.stamp_start_ns

    def _time(self, t: float, stamp_s: float | None) -> tuple[dict[str, Any], int]:
        ns = self._ns_at(t, stamp_s)
        if not self._tf_written:
            self._write_tf(ns)
        sec, nsec = stamp_of_ns(ns)
        return {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": FRAME_ID}, log_of_ns(ns)

    def _write_tf(self, ns: int | None) -> None:
        self._tf_written = True
        sec, nsec = stamp_of_ns(ns)
        transforms = [
            {
                "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": tr.parent},
                "child_frame_id": tr.child,
                "transform": {
                    "translation": dict(zip("xyz", tr.translation, strict=True)),
                    "rotation": dict(zip("xyzw", tr.rotation, strict=True)),
                },
            }
            for tr in _frames.static_transforms(self._cfg, self.parent_frame)
        ]
        self._w.write_message(
            TOPIC_TF_STATIC, self._s_tf, {"transforms": transforms}, log_time=log_of_ns(ns)
        )

    def write_sample(
        self,
        t: float,
        gamma1: float,
        gamma2: float,
        theta_m: float,
        theta_l: float,
        extras: Iterable[float] = (),
        stamp_s: float | None = None,
    ) -> None:
        """One sample on ``/beaksense/samples`` (+ extras, + joint states, + ``/tf``).

        ``stamp_s`` (host time [s]) replaces ``t`` in the stamps; ``t`` stays in the message.
        """
        ns = self._ns_at(t, stamp_s)
        if not self._tf_written:
            self._write_tf(ns)
        lt = log_of_ns(ns)
        stamp = struct.pack("<iI", *stamp_of_ns(ns))
        seq = self._seq
        self._seq += 1
        add = self._raw.add_message
        add(
            self._c_sample,
            lt,
            CDR_LE + stamp + SAMPLE_MID + struct.pack("<5d", t, gamma1, gamma2, theta_m, theta_l),
            lt,
            seq,
        )
        if self._c_extras is not None:
            values = [float(v) for v in extras]
            if len(values) != len(self.extras):
                raise UsageError(f"expected {len(self.extras)} extras, got {len(values)}")
            data = CDR_LE + stamp + self._extras_mid + struct.pack(self._extras_fmt, *values)
            add(self._c_extras, lt, data, lt, seq)
        data = CDR_LE + stamp + JOINT_MID + struct.pack("<2d", theta_m, theta_l) + JOINT_TAIL
        add(self._c_joint, lt, data, lt, seq)
        if math.isfinite(theta_m):  # the upper mandible turned by the motor angle
            tr = _frames.opening_transform(theta_m)
            pose = struct.pack("<7d", *tr.translation, *tr.rotation)
            data = CDR_LE + TF_HEAD + stamp + TF_MID + pose
            add(self._c_tf, lt, data, lt, seq)

    def write_estimate(
        self,
        t: float,
        contact_point_m: float,
        force_n: float,
        contact_point_std_m: float = math.nan,
        force_std_n: float = math.nan,
        stamp_s: float | None = None,
    ) -> None:
        """A valid estimate on ``/beaksense/estimate``, ``contact_point``, ``contact_force``
        and ``force_arrow``.

        The wrench is :func:`wrench_at` (torque = r × F about the ``beak_base`` origin), the
        arrow :func:`force_arrow_marker`. Call :meth:`write_no_estimate` for a sample
        without a valid estimate, so that the arrow is removed.
        """
        header, lt = self._time(t, stamp_s)
        w = self._w
        w.write_message(
            TOPIC_ESTIMATE,
            self._s_estimate,
            {
                "header": header,
                "contact_point_m": contact_point_m,
                "contact_point_std_m": opt_float(contact_point_std_m),
                "force_n": force_n,
                "force_std_n": opt_float(force_std_n),
            },
            log_time=lt,
        )
        w.write_message(
            TOPIC_POINT,
            self._s_point,
            {"header": header, "point": {"x": contact_point_m, "y": 0.0, "z": 0.0}},
            log_time=lt,
        )
        w.write_message(
            TOPIC_FORCE,
            self._s_wrench,
            {"header": header, "wrench": wrench_at(contact_point_m, force_n)},
            log_time=lt,
        )
        points = force_arrow_points(contact_point_m, force_n)
        if points is None:  # nothing to draw: the arrow goes
            self._arrow_shown = True
            self.write_no_estimate(t, stamp_s)
            return
        self._arrow_shown = True  # the marker of force_arrow_marker, in its fixed layout
        cid = w._channel_ids.get(TOPIC_FORCE_ARROW)
        if cid is None:
            cid = self._channel(TOPIC_FORCE_ARROW, self._s_marker)
        stamp = struct.pack("<iI", header["stamp"]["sec"], header["stamp"]["nanosec"])
        xyz = struct.pack("<6d", *points[0], *points[1])
        self._raw.add_message(cid, lt, CDR_LE + stamp + ARROW_MID + xyz + ARROW_TAIL, lt)

    def write_no_estimate(self, t: float, stamp_s: float | None = None) -> None:
        """A sample at ``t`` without a valid estimate: the force arrow is removed (a
        ``DELETE`` marker on ``/beaksense/force_arrow``, once after the last estimate)."""
        if self._arrow_shown:
            self._arrow_shown = False
            header, lt = self._time(t, stamp_s)
            self._w.write_message(
                TOPIC_FORCE_ARROW, self._s_marker, force_arrow_marker(header), log_time=lt
            )

    def write_phase(self, t: float, phase: int, stamp_s: float | None = None) -> None:
        """The pipeline phase on ``/beaksense/phase`` when it changes."""
        if phase != self._phase:
            self._phase = phase
            _, lt = self._time(t, stamp_s)
            self._w.write_message(TOPIC_PHASE, self._s_phase, {"data": int(phase)}, lt)

    def write_event(self, t: float, event: Any, stamp_s: float | None = None) -> None:
        """A contact event (its JSON object, or a ``ContactEvent``) on ``/beaksense/events``."""
        doc = event.to_json() if hasattr(event, "to_json") else dict(event)
        header, lt = self._time(t, stamp_s)
        self._w.write_message(TOPIC_EVENTS, self._s_event, event_message(header, doc), lt)

    def flush(self, sync: bool = False) -> None:
        """End the chunk in progress and write it to the file (a crash or kill of this
        process then keeps every message written so far); ``sync``: fsync the file too
        (the messages then survive a power loss). Many flushes make many small chunks."""
        if self.closed:
            return
        self._w.end_chunk()
        if hasattr(self._file, "flush"):
            self._file.flush()
        if sync and hasattr(self._file, "fileno"):
            os.fsync(self._file.fileno())

    def close(self, sync: bool = False) -> None:
        """Finish the MCAP (summary, index) and close the file; ``sync``: fsync it first."""
        if not self.closed:
            self.closed = True
            try:
                self._w.finish()
                if sync and hasattr(self._file, "fileno"):
                    self._file.flush()
                    os.fsync(self._file.fileno())
            finally:
                self._file.close()

    def __enter__(self) -> McapRecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_mcap(recording: Recording, path: str | Path, cfg: Any = None) -> None:
    """Write a recording as MCAP (raw samples and extras; lossless) with its configuration:
    ``cfg``, else the recording's own (``recording.config``), if any."""
    if cfg is None:
        cfg = getattr(recording, "config", None)
    extras = list(recording.extras)
    arrays = [recording.extras[k].tolist() for k in extras]
    with McapRecordingWriter(path, extras, recording.source, cfg) as w:
        for i, row in enumerate(
            zip(
                recording.t.tolist(),
                recording.gamma1.tolist(),
                recording.gamma2.tolist(),
                recording.theta_m.tolist(),
                recording.theta_l.tolist(),
                strict=True,
            )
        ):
            w.write_sample(*row, extras=[a[i] for a in arrays])
