"""MCAP recordings with ROS 2 (CDR) messages, no ROS installation needed.

The messages follow ROS 2 conventions (``docs/formats.md``): the beaksense types are those
of the interface package ``ros2/beaksense_msgs`` (``Sample``, ``SampleExtras``,
``ContactEstimate``, ``ContactEvent``), the rest are standard ROS 2 types.

=================================  ====================================  ======================
topic                              message type                          content
=================================  ====================================  ======================
``/beaksense/samples``             ``beaksense_msgs/msg/Sample``         t, gamma1, gamma2,
                                                                         theta_m, theta_l
``/beaksense/sample_extras``       ``beaksense_msgs/msg/SampleExtras``   the extra columns
``/beaksense/joint_states``        ``sensor_msgs/msg/JointState``        θm and θl
``/beaksense/estimate``            ``beaksense_msgs/msg/ContactEstimate`` x_c, F_c and their 1σ
``/beaksense/contact_point``       ``geometry_msgs/msg/PointStamped``    (x_c, 0, 0)
``/beaksense/contact_force``       ``geometry_msgs/msg/WrenchStamped``   F = (0, 0, F_c),
                                                                         torque = r × F
``/beaksense/phase``               ``std_msgs/msg/UInt8``                pipeline phase
``/beaksense/events``              ``beaksense_msgs/msg/ContactEvent``   one per contact
``/tf_static``                     ``tf2_msgs/msg/TFMessage``            the fixed frames
``/tf``                            ``tf2_msgs/msg/TFMessage``            ``lower_mandible`` →
                                                                         ``beak_base`` (θm)
=================================  ====================================  ======================

The frames are those of :mod:`beaksense.io.frames` (the URDF of
``ros2/beaksense_description``): ``/tf_static`` holds ``base_link`` → ``lower_mandible`` and,
when the configuration is known, ``beak_base`` → ``gauge1``, ``gauge2``, ``beak_tip``;
``/tf`` holds one transform per sample (one with a finite θm), stamped like it: the
rotation θm of the joint ``beak_opening`` about −y.

Frame ``beak_base`` (right-handed): origin at the clamp, x along the undeflected upper
mandible towards the tip, z up (the direction of the contact force on the beam when the
beak closes on an object), y = z × x. The contact force F = F_c ẑ acts at r = x_c x̂, so its
torque about the origin is r × F = −F_c x_c ŷ, and the wrench's line of action
(r = F × τ / |F|²) passes through the contact point. Both sit on the undeflected beam axis,
also under large deflection: x_c is the arc length along the beam and F is normal to the
undeflected axis (the deformed position: :func:`beaksense.model.elastica.solve_elastica`).

Time: ``header.stamp`` and the MCAP log time (one integer nanosecond value) are the
sample time ``t`` for recordings converted or estimated from files, and the host (UNIX)
time of reception for live recordings, whose board time stays in ``Sample.t`` and the
extras ``t_board_s``/``seq``. An event is stamped like its release sample (or the last
sample, for a contact still open).

The metadata record ``beaksense`` holds the format version, the software version, the
source, the time base, the extras' column names and, under ``beaksense.config`` and
``beaksense.version``, the full resolved sensor configuration (TOML text, see
:mod:`beaksense.io.provenance`) it was written with.

Reading streams the file record by record and chunk by chunk: each chunk's declared
uncompressed size is checked against a cap (:data:`MAX_CHUNK_BYTES`) before it is
decompressed, its decompressed size and its CRC-32 are verified, and the data section's
CRC is verified at its end; any mismatch is a :class:`~beaksense.errors.LogFormatError`
naming the chunk. A file cut short (a killed live recording: no summary, a partial record
at its end) gives the samples of its complete chunks with one warning. Extras are paired
with their sample by ``header.stamp``. Memory stays bounded by one chunk whatever the
file's length.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import math
import os
import re
import struct
import sys
import time
import warnings
import zlib
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

from beaksense.errors import BeaksenseWarning, LogFormatError, UsageError
from beaksense.io import frames as _frames
from beaksense.recording import Recording, check_extra_names

FORMAT_VERSION = "2"
FRAME_ID = _frames.BEAK_FRAME
#: The root of the beak's frames in ``/tf_static`` (the parent of ``lower_mandible``).
PARENT_FRAME_ID = _frames.ROOT_FRAME
TOPIC_SAMPLES = "/beaksense/samples"
TOPIC_EXTRAS = "/beaksense/sample_extras"
TOPIC_JOINTS = "/beaksense/joint_states"
TOPIC_ESTIMATE = "/beaksense/estimate"
TOPIC_POINT = "/beaksense/contact_point"
TOPIC_FORCE = "/beaksense/contact_force"
TOPIC_PHASE = "/beaksense/phase"
TOPIC_EVENTS = "/beaksense/events"
TOPIC_TF_STATIC = "/tf_static"
TOPIC_TF = "/tf"
#: ``name`` of the ``/beaksense/joint_states`` messages: θm, then θl (the URDF's joints).
JOINT_NAMES: tuple[str, str] = _frames.JOINT_STATE_NAMES
#: Time bases of ``header.stamp``: the sample time, or the host's clock at reception.
TIME_BASES: tuple[str, ...] = ("sample", "host")
#: Largest decompressed chunk (and largest record) the reader accepts [bytes].
MAX_CHUNK_BYTES = 64 * 2**20

_SEP = "=" * 80 + "\n"
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_DEPS = _SEP + _HEADER + _SEP + _TIME


def _msgdef(body: str, *deps: str) -> str:
    return body + "".join(_SEP + d for d in deps) + _DEPS


#: Bodies of the beaksense message types: the ``.msg`` files of ``ros2/beaksense_msgs``
#: without their comments (a test checks that they agree).
SAMPLE_MSG = (
    "std_msgs/Header header\nfloat64 t\nfloat64 gamma1\nfloat64 gamma2\nfloat64 theta_m\n"
    "float64 theta_l\n"
)
SAMPLE_EXTRAS_MSG = "std_msgs/Header header\nfloat64[] values\n"
CONTACT_ESTIMATE_MSG = (
    "std_msgs/Header header\nfloat64 contact_point_m\nfloat64 contact_point_std_m\n"
    "float64 force_n\nfloat64 force_std_n\n"
)
CONTACT_EVENT_MSG = (
    "std_msgs/Header header\n"
    "uint8 FREQUENCY_UNKNOWN=0\nuint8 FREQUENCY_CONSISTENT=1\nuint8 FREQUENCY_INCONSISTENT=2\n"
    "float64 impact_time_s\nint64 impact_index\nfloat64 estimate_time_s\nint64 estimate_index\n"
    "float64 contact_point_m\nfloat64 force_n\nfloat64 contact_point_std_m\n"
    "float64 force_std_n\nbool valid\nbool released\nfloat64 release_time_s\n"
    "int64 release_index\nuint32 n_valid_estimates\nstring reason\n"
    "float64 contact_frequency_rad_s\nfloat64[] frequency_points_m\nuint8 frequency_check\n"
)
BEAKSENSE_MSGS: dict[str, str] = {
    "Sample": SAMPLE_MSG,
    "SampleExtras": SAMPLE_EXTRAS_MSG,
    "ContactEstimate": CONTACT_ESTIMATE_MSG,
    "ContactEvent": CONTACT_EVENT_MSG,
}

SAMPLE_DEF = _msgdef(SAMPLE_MSG)
EXTRAS_DEF = _msgdef(SAMPLE_EXTRAS_MSG)
ESTIMATE_DEF = _msgdef(CONTACT_ESTIMATE_MSG)
EVENT_DEF = _msgdef(CONTACT_EVENT_MSG)
JOINT_DEF = _msgdef(
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
    "float64[] effort\n"
)
_POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
_VECTOR = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
_WRENCH = "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"
_TRANSFORM = (
    "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\n"
    "geometry_msgs/Quaternion rotation\n"
)
_TRANSFORM_STAMPED = (
    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/Transform transform\n"
)
POINT_DEF = _msgdef("std_msgs/Header header\ngeometry_msgs/Point point\n", _POINT)
WRENCH_DEF = _msgdef("std_msgs/Header header\ngeometry_msgs/Wrench wrench\n", _WRENCH, _VECTOR)
TF_DEF = _msgdef(
    "geometry_msgs/TransformStamped[] transforms\n", _TRANSFORM_STAMPED, _TRANSFORM, _VECTOR, _QUAT
)
UINT8_DEF = "uint8 data\n"

#: The extra columns of a live recording (after the five log columns).
LIVE_EXTRAS: tuple[str, ...] = ("gauge1_raw", "gauge2_raw", "encoder_counts", "seq", "t_board_s")
_TF_STATIC_QOS = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n"
    "    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n"
)

_FIELD_RE = re.compile(r"^[a-z][a-z0-9]*(_[a-z0-9]+)*$")


def ros_field_names(names: Iterable[str]) -> list[str]:
    """Valid, unique ROS 2 field names for arbitrary column names (order kept)."""
    out: list[str] = []
    for name in names:
        f = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
        if not f or not f[0].isalpha():
            f = "c_" + f if f else "c"
        f = re.sub(r"_+", "_", f)
        base, k = f, 1
        while f in out or not _FIELD_RE.match(f):
            f = f"{base}_{k}"
            k += 1
        out.append(f)
    return out


def _ns(t: float) -> int | None:
    """A time [s] as integer nanoseconds (``None`` when not finite).

    The whole seconds are split off exactly before scaling, so epoch-scale times keep
    their nanoseconds; ``header.stamp`` and the MCAP log time both come from this value.
    """
    if not math.isfinite(t):
        return None
    sec = math.floor(t)
    return int(sec) * 1_000_000_000 + round((t - sec) * 1e9)


def _stamp_of_ns(ns: int | None) -> tuple[int, int]:
    """(sec, nanosec) of a ``builtin_interfaces/Time`` (zero when not finite; clamped)."""
    if ns is None:
        return 0, 0
    sec, nsec = divmod(ns, 1_000_000_000)
    if sec < -(2**31):
        return -(2**31), 0
    if sec > 2**31 - 1:
        return 2**31 - 1, 999_999_999
    return sec, nsec


def _log_of_ns(ns: int | None) -> int:
    """The MCAP log time of a stamp [ns]: 0 when not finite or not positive."""
    if ns is None or ns <= 0:
        return 0
    return min(ns, 2**63 - 1)


def _stamp(t: float) -> dict[str, int]:
    sec, nsec = _stamp_of_ns(_ns(t))
    return {"sec": sec, "nanosec": nsec}


def _log_time(t: float) -> int:
    return _log_of_ns(_ns(t))


_CDR_LE = b"\x00\x01\x00\x00"  # CDR encapsulation header, little-endian


class _CdrLayout:
    """A tiny CDR (XCDR1, little-endian) builder for the constant parts of a message."""

    def __init__(self) -> None:
        self.b = bytearray()

    def align(self, n: int) -> _CdrLayout:
        self.b += b"\x00" * (-len(self.b) % n)
        return self

    def u32(self, v: int) -> _CdrLayout:
        self.align(4).b += struct.pack("<I", v)
        return self

    def string(self, text: str) -> _CdrLayout:
        data = text.encode() + b"\x00"
        self.u32(len(data)).b += data
        return self


def _after_header(frame_id: str) -> _CdrLayout:
    """The layout after a header's stamp (8 bytes): its frame id."""
    lay = _CdrLayout()
    lay.b += b"\x00" * 8
    return lay.string(frame_id)


#: Constant middle parts of the per-sample messages (frame id, names, padding): a sample
#: message is header + stamp + this + its float64 values (checked against the generic
#: encoder in the tests).
_SAMPLE_MID = bytes(_after_header(FRAME_ID).align(8).b[8:])
_JOINT_MID = bytes(
    _after_header(FRAME_ID)
    .u32(2)
    .string(_frames.JOINT_STATE_NAMES[0])
    .string(_frames.JOINT_STATE_NAMES[1])
    .u32(2)
    .align(8)
    .b[8:]
)
_JOINT_TAIL = struct.pack("<II", 0, 0)  # empty velocity and effort


def _tf_parts(parent: str, child: str) -> tuple[bytes, bytes]:
    """A ``TFMessage`` of one transform is head + stamp + mid + 7 float64 (translation,
    rotation): (head, mid)."""
    lay = _CdrLayout().u32(1)
    lay.b += b"\x00" * 8  # the stamp
    lay.string(parent).string(child).align(8)
    return bytes(lay.b[:4]), bytes(lay.b[12:])


_TF_HEAD, _TF_MID = _tf_parts(_frames.LOWER_MANDIBLE_FRAME, _frames.BEAK_FRAME)


def _extras_mid(n: int) -> bytes:
    return bytes(_after_header(FRAME_ID).u32(n).align(8).b[8:])


def software_version() -> str:
    """The version of beaksense (of the package this module belongs to)."""
    # the package is always imported before its submodules: no import of the facade here
    return str(getattr(sys.modules.get("beaksense"), "__version__", "unknown"))


def _opt_float(v: Any) -> float:
    return math.nan if v is None else float(v)


def _opt_index(v: Any) -> int:
    return -1 if v is None else int(v)


def event_message(header: dict[str, Any], event: dict[str, Any]) -> dict[str, Any]:
    """A ``beaksense_msgs/msg/ContactEvent`` (as a dict) from an event's JSON object.

    ``None`` becomes NaN (floats) or -1 (indices); ``frequency_consistent`` becomes
    ``frequency_check`` (0 unknown, 1 consistent, 2 inconsistent).
    """
    fc = event.get("frequency_consistent")
    return {
        "header": header,
        "impact_time_s": _opt_float(event.get("impact_time_s")),
        "impact_index": _opt_index(event.get("impact_index")),
        "estimate_time_s": _opt_float(event.get("estimate_time_s")),
        "estimate_index": _opt_index(event.get("estimate_index")),
        "contact_point_m": _opt_float(event.get("contact_point_m")),
        "force_n": _opt_float(event.get("force_n")),
        "contact_point_std_m": _opt_float(event.get("contact_point_std_m")),
        "force_std_n": _opt_float(event.get("force_std_n")),
        "valid": bool(event.get("valid", False)),
        "released": event.get("release_time_s") is not None,
        "release_time_s": _opt_float(event.get("release_time_s")),
        "release_index": _opt_index(event.get("release_index")),
        "n_valid_estimates": int(event.get("n_valid_estimates") or 0),
        "reason": str(event.get("reason", "")),
        "contact_frequency_rad_s": _opt_float(event.get("contact_frequency_rad_s")),
        "frequency_points_m": [float(v) for v in event.get("frequency_points_m") or []],
        "frequency_check": 0 if fc is None else (1 if fc else 2),
    }


def wrench_at(contact_point_m: float, force_n: float) -> dict[str, dict[str, float]]:
    """The wrench of a force F_c ẑ applied at x_c x̂, about the ``beak_base`` origin.

    Force (0, 0, F_c); torque r × F = (x_c, 0, 0) × (0, 0, F_c) = (0, −F_c x_c, 0).
    """
    return {
        "force": {"x": 0.0, "y": 0.0, "z": force_n},
        "torque": {"x": 0.0, "y": -force_n * contact_point_m, "z": 0.0},
    }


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
            from beaksense.errors import MissingExtraError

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
            self._file = path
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
        from beaksense.io.provenance import (
            VERSION_METADATA_KEY,
            comments_metadata,
            provenance_metadata,
        )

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
            metadata={"offered_qos_profiles": _TF_STATIC_QOS},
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
            self._extras_mid = _extras_mid(len(self.extras))
            self._extras_fmt = f"<{len(self.extras)}d"
        self._tf_written = False
        self._seq = 0
        self._phase = -1
        self.closed = False

    def _channel(self, topic: str, schema: _Schema) -> int:
        cid = self._raw.register_channel(topic=topic, message_encoding="cdr", schema_id=schema.id)
        self._w._channel_ids[topic] = cid
        return cid

    def _ns_at(self, t: float, stamp_s: float | None) -> int | None:
        """The stamp [ns] of a message at sample time ``t`` [s]: the host time ``stamp_s``,
        else ``t`` after the stamp start (None when not finite)."""
        if stamp_s is not None:
            return _ns(stamp_s)
        ns = _ns(t)
        return None if ns is None else ns + self.stamp_start_ns

    def _time(self, t: float, stamp_s: float | None) -> tuple[dict[str, Any], int]:
        ns = self._ns_at(t, stamp_s)
        if not self._tf_written:
            self._write_tf(ns)
        sec, nsec = _stamp_of_ns(ns)
        return {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": FRAME_ID}, _log_of_ns(ns)

    def _write_tf(self, ns: int | None) -> None:
        self._tf_written = True
        sec, nsec = _stamp_of_ns(ns)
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
            TOPIC_TF_STATIC, self._s_tf, {"transforms": transforms}, log_time=_log_of_ns(ns)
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
        lt = _log_of_ns(ns)
        stamp = struct.pack("<iI", *_stamp_of_ns(ns))
        seq = self._seq
        self._seq += 1
        add = self._raw.add_message
        add(
            self._c_sample,
            lt,
            _CDR_LE + stamp + _SAMPLE_MID + struct.pack("<5d", t, gamma1, gamma2, theta_m, theta_l),
            lt,
            seq,
        )
        if self._c_extras is not None:
            values = [float(v) for v in extras]
            if len(values) != len(self.extras):
                raise UsageError(f"expected {len(self.extras)} extras, got {len(values)}")
            data = _CDR_LE + stamp + self._extras_mid + struct.pack(self._extras_fmt, *values)
            add(self._c_extras, lt, data, lt, seq)
        data = _CDR_LE + stamp + _JOINT_MID + struct.pack("<2d", theta_m, theta_l) + _JOINT_TAIL
        add(self._c_joint, lt, data, lt, seq)
        if math.isfinite(theta_m):  # the upper mandible turned by the motor angle
            tr = _frames.opening_transform(theta_m)
            pose = struct.pack("<7d", *tr.translation, *tr.rotation)
            data = _CDR_LE + _TF_HEAD + stamp + _TF_MID + pose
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
        """A valid estimate on ``/beaksense/estimate``, ``contact_point`` and ``contact_force``.

        The wrench is :func:`wrench_at` (torque = r × F about the ``beak_base`` origin).
        """
        header, lt = self._time(t, stamp_s)
        w = self._w
        w.write_message(
            TOPIC_ESTIMATE,
            self._s_estimate,
            {
                "header": header,
                "contact_point_m": contact_point_m,
                "contact_point_std_m": _opt_float(contact_point_std_m),
                "force_n": force_n,
                "force_std_n": _opt_float(force_std_n),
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


class LiveMcapSink:
    """A runner sink recording a live session as MCAP, stamped with host time.

    Every sample the board sent (not the NaN samples that mark a gap) goes to
    ``/beaksense/samples`` with its raw readings, ``seq`` and board time as extras
    (:data:`LIVE_EXTRAS`); phases, valid estimates and events follow. ``header.stamp`` and
    the log time are the host's UNIX time when the sample reached the sink; ``Sample.t`` is
    the board's time axis. An event is stamped like the sample it belongs to (its release
    sample, or the last sample for a contact still open at the end).

    Durability follows the CSV :class:`~beaksense.io.live.Recorder`: at :meth:`flush` (the
    live loop calls it after every read from the port) the chunk in progress is closed and
    written, at most every ``ack_interval_s``, and its samples are *acknowledged*: a crash
    or kill of this process keeps them (the reader recovers the complete chunks of a file
    cut short). ``os.fsync`` runs every ``fsync_interval_s`` and at :meth:`close`; synced
    samples are *durable*. Chunks are also closed at 64 KiB.

    Parameters
    ----------
    path : path or binary file
        E.g. a file opened under a lock (:func:`beaksense.io.output.open_locked`).
    cfg : SensorConfig
        Recorded in the metadata.
    source : str
        E.g. the serial port.
    clock : callable
        Host time [s] (``time.time``).
    fsync_interval_s : float
        Seconds between fsyncs [s].
    ack_interval_s : float
        Shortest time between two acknowledgements [s]. Each one ends a chunk, and the
        MCAP writer keeps about 1.3 kB of index per chunk until :meth:`close` (under
        10 MB per hour at 0.5 s; a chunk per read of the port would cost ten times more).
    on_error : callable, optional
        Receives the one line said when a write error (a full disk) stops the recording;
        the file is then cut back to its last acknowledged chunk (default: stderr).
    """

    def __init__(
        self,
        path: str | Path | Any,
        cfg: Any,
        source: str = "",
        clock: Any = time.time,
        fsync_interval_s: float = 1.0,
        ack_interval_s: float = 0.5,
        on_error: Any = None,
    ) -> None:
        self.writer = McapRecordingWriter(
            path, LIVE_EXTRAS, source, cfg, time_base="host", chunk_size=64 * 1024
        )
        self.clock = clock
        self.fsync_interval_s = fsync_interval_s
        self.ack_interval_s = ack_interval_s
        self.on_error = on_error or (lambda line: print(line, file=sys.stderr, flush=True))
        #: Samples written, acknowledged (written to the file: they survive a kill of this
        #: process) and durable (synced: they survive a power loss).
        self.recorded = self.acknowledged = self.durable = 0
        #: Why the recording stopped (a write error: the disk is full), or None.
        self.failed: str | None = None
        self._stamp = math.nan
        # the header and the metadata are on disk at once: a kill before the first
        # acknowledgement leaves an MCAP with no samples, not a 0-byte file
        self.writer.flush(sync=True)
        self._good_bytes = self._position()
        self._last_ack = self._last_sync = time.monotonic()

    def _position(self) -> int | None:
        """Bytes in the file after the last flush (None for a stream that cannot tell)."""
        try:
            return int(self.writer._file.tell())
        except (AttributeError, OSError, ValueError):
            return None

    def _fail(self, exc: OSError) -> None:
        """A write error (a full disk): cut the file back to its last acknowledged chunk
        (a cut-short MCAP the reader recovers), say so once, stop recording; the session
        and its estimation go on."""
        from beaksense.io.output import write_error_reason

        reason = write_error_reason(exc)
        self.failed = reason
        f = self.writer._file
        self.writer.closed = True  # no summary: it cannot be written
        with contextlib.suppress(OSError, ValueError, AttributeError):
            if self._good_bytes is not None:
                os.ftruncate(f.fileno(), self._good_bytes)
                os.fsync(f.fileno())
        with contextlib.suppress(OSError, ValueError):
            f.close()
        self.recorded = self.acknowledged
        self.durable = min(self.durable, self.acknowledged)
        name = getattr(f, "name", "the MCAP recording")
        self.on_error(
            f"# recording stopped: {name}: {reason}; the file is cut back to its last "
            f"acknowledged chunk ({self.acknowledged} samples kept); estimation goes on"
        )

    def on_sample(self, sample: Any, out: Any) -> None:
        if self.failed is not None:
            return
        try:
            self._write_sample(sample, out)
        except OSError as exc:
            self._fail(exc)

    def _write_sample(self, sample: Any, out: Any) -> None:
        board = getattr(sample, "board", None)
        now = self.clock()
        self._stamp = now
        w = self.writer
        t = sample[0]
        if board is not None:
            ex = (
                float(board.gauge1),
                float(board.gauge2),
                float(board.encoder),
                float(board.seq),
                float(sample.t_board_s),
            )
            w.write_sample(t, sample[1], sample[2], sample[3], sample[4], ex, stamp_s=now)
            self.recorded += 1
        w.write_phase(t, int(out.phase), stamp_s=now)
        if int(out.reason) == 0:  # Reason.VALID
            w.write_estimate(
                t,
                out.contact_point_m,
                out.force_n,
                out.contact_point_std_m,
                out.force_std_n,
                stamp_s=now,
            )

    def on_event(self, event: Any) -> None:
        """The runner hands a released event out right after its release sample, and the
        open one at the end after the last sample: both take that sample's stamp."""
        if self.failed is not None:
            return
        t = event.release_time_s if event.release_time_s is not None else event.impact_time_s
        stamp = self._stamp if math.isfinite(self._stamp) else self.clock()
        try:
            self.writer.write_event(t, event, stamp_s=stamp)
        except OSError as exc:
            self._fail(exc)

    def flush(self, sync: bool | None = None) -> None:
        """Write the samples so far (acknowledge them), at most every ``ack_interval_s``
        unless ``sync``; fsync on the ``fsync_interval_s`` cadence or if ``sync``."""
        now = time.monotonic()
        if self.writer.closed or self.failed is not None:
            return
        try:
            due = sync or now - self._last_ack >= self.ack_interval_s
            if due and self.recorded > self.acknowledged:
                self.writer.flush()
                self.acknowledged = self.recorded
                self._good_bytes = self._position()
                self._last_ack = now
            if self.durable < self.acknowledged and (
                sync or (sync is None and now - self._last_sync >= self.fsync_interval_s)
            ):
                self.writer.flush(sync=True)
                self.durable = self.acknowledged
                self._last_sync = now
        except OSError as exc:
            self._fail(exc)

    def close(self) -> None:
        if self.failed is not None or self.writer.closed:
            return
        try:
            self.writer.close(sync=True)
        except OSError as exc:
            self._fail(exc)
            return
        self.acknowledged = self.durable = self.recorded


class _CorruptError(Exception):
    """Internal: a record-level problem, turned into a LogFormatError naming the file."""


def _decompress_chunk(chunk: Any, max_bytes: int) -> bytes:
    """A chunk's records, decompressed with the output bounded, size and CRC checked."""
    declared = chunk.uncompressed_size
    if declared > max_bytes:
        raise _CorruptError(
            f"declares {declared} bytes uncompressed, more than the reader's limit of "
            f"{max_bytes} bytes"
        )
    if chunk.compression == "zstd":
        import zstandard

        reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data))
        data = reader.read(declared + 1)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=declared + 1)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise _CorruptError(f"unknown compression {chunk.compression!r}")
    if len(data) > declared:
        raise _CorruptError(f"decompresses to more than the {declared} bytes it declares")
    if len(data) < declared:
        raise _CorruptError(f"decompresses to {len(data)} bytes, not the {declared} it declares")
    if chunk.uncompressed_crc != 0:
        crc = zlib.crc32(data)
        if crc != chunk.uncompressed_crc:
            raise _CorruptError(
                f"CRC-32 mismatch (stored {chunk.uncompressed_crc:#010x}, computed {crc:#010x})"
            )
    return data


class RawMessage(NamedTuple):
    """A message record's channel id and its (CDR) payload."""

    channel_id: int
    data: bytes


class CutShort(NamedTuple):
    """The last item of :func:`iter_records` (``allow_cut``) for a file cut short: it ends
    at ``end`` [bytes] inside or before a record, after ``chunks`` complete chunks."""

    end: int
    chunks: int


_RECORD = struct.Struct("<BQ")
_MESSAGE_HEAD = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05


def _chunk_records(data: bytes, skip: set[int] | frozenset[int] = frozenset()) -> Iterator[Any]:
    """The records of a decompressed chunk; messages as :class:`RawMessage`."""
    from mcap.records import Channel, Schema
    from mcap.stream_reader import ReadDataStream

    view = memoryview(data)
    n = len(data)
    pos = 0
    unpack = _RECORD.unpack_from
    channel_of = struct.Struct("<H").unpack_from
    while pos < n:
        if pos + 9 > n:
            raise _CorruptError("a record header runs past the chunk's end")
        opcode, length = unpack(view, pos)
        start, end = pos + 9, pos + 9 + length
        if end > n:
            raise _CorruptError(f"a record of {length} bytes runs past the chunk's end")
        if opcode == _OP_MESSAGE:
            if length < _MESSAGE_HEAD:
                raise _CorruptError(f"a message record of {length} bytes is too short")
            cid = channel_of(view, start)[0]
            if cid not in skip:
                yield RawMessage(cid, view[start + _MESSAGE_HEAD : end])
        elif opcode in (_OP_SCHEMA, _OP_CHANNEL):
            stream = ReadDataStream(io.BytesIO(view[start:end]))
            yield Schema.read(stream) if opcode == _OP_SCHEMA else Channel.read(stream)
        pos = end


class _ChunkRecord(NamedTuple):
    compression: str
    data: bytes
    uncompressed_crc: int
    uncompressed_size: int


_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, CRC, compression length
_OP_CHUNK, _OP_METADATA, _OP_DATA_END, _OP_FOOTER = 0x06, 0x0C, 0x0F, 0x02
_MAGIC = b"\x89MCAP0\r\n"


def _parse_chunk(body: bytes) -> _ChunkRecord:
    if len(body) < _CHUNK_HEAD.size:
        raise _CorruptError("a chunk record is too short")
    _, _, size, crc, clen = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    compression = bytes(body[pos : pos + clen]).decode("utf-8")
    pos += clen
    if pos + 8 > len(body):
        raise _CorruptError("a chunk record is too short")
    (dlen,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    if pos + dlen != len(body):
        raise _CorruptError(f"a chunk's data length {dlen} does not match its record")
    return _ChunkRecord(compression, body[pos:], crc, size)


def iter_records(
    path: str | Path,
    max_chunk_bytes: int = MAX_CHUNK_BYTES,
    topics: Iterable[str] | None = None,
    allow_cut: bool = False,
) -> Iterator[Any]:
    """Yield the data section's records (schemas, channels, messages, metadata), chunks
    opened in file order, one at a time; every CRC verified.

    Messages come as :class:`RawMessage`; with ``topics``, only those on these topics.
    Memory: one record and one decompressed chunk, each at most ``max_chunk_bytes``.

    With ``allow_cut``, a file *cut short* (it does not end in the MCAP magic, as a
    recording killed before its summary, and it ends before the data section's end) yields
    its complete records, then a :class:`CutShort`; the partial record at its end is
    dropped. Each complete chunk is CRC-checked as usual. A file that ends in the magic is
    complete: a record running past its end is corruption, an error.

    Raises
    ------
    LogFormatError
        Not MCAP, truncated (without ``allow_cut``, or before its first chunk), a record or
        decompressed chunk above ``max_chunk_bytes``, a size or CRC mismatch: the message
        names the file and the chunk (number from 0 and byte offset) or the data section.
    """
    from mcap.records import Channel, Metadata, Schema
    from mcap.stream_reader import ReadDataStream

    p = Path(path)
    if not p.exists():
        raise LogFormatError(f"{p}: no such recording")
    if p.is_dir():
        raise LogFormatError(f"{p}: is a directory, not an MCAP file")
    wanted = None if topics is None else set(topics)
    skip: set[int] = set()
    record_limit = max_chunk_bytes + 4096
    where = "header"
    with p.open("rb") as handle:
        try:
            magic = handle.read(8)
            if magic != _MAGIC:
                raise _CorruptError(f"starts with {magic[:8]!r}, not the MCAP magic")
            size = handle.seek(0, os.SEEK_END)
            handle.seek(size - 8 if size >= 16 else 8)
            cut_ok = allow_cut and (size < 16 or handle.read(8) != _MAGIC)
            handle.seek(8)
            crc = zlib.crc32(magic)
            offset = 8
            n_chunk = 0
            while True:
                head = handle.read(9)
                if len(head) < 9:
                    where = f"data section (after {n_chunk} complete chunk(s))"
                    if cut_ok and n_chunk:
                        yield CutShort(offset, n_chunk)
                        return
                    raise _CorruptError(
                        "the file ends before the data section's end (an interrupted recording?)"
                    )
                opcode, length = _RECORD.unpack(head)
                where = f"record at byte {offset}"
                if length > record_limit:
                    raise _CorruptError(
                        f"a record of {length} bytes is larger than the reader's limit of "
                        f"{max_chunk_bytes} bytes"
                    )
                body = handle.read(length)
                if len(body) < length:
                    if cut_ok and n_chunk:
                        yield CutShort(offset, n_chunk)
                        return
                    raise _CorruptError("the file ends inside a record (an interrupted recording?)")
                if opcode == _OP_DATA_END:
                    (stored,) = struct.unpack_from("<I", body, 0) if length >= 4 else (0,)
                    if stored != 0 and stored != crc:
                        where = "data section"
                        raise _CorruptError(
                            f"CRC-32 mismatch (stored {stored:#010x}, computed {crc:#010x})"
                        )
                    return
                crc = zlib.crc32(body, zlib.crc32(head, crc))
                if opcode == _OP_CHUNK:
                    where = f"chunk {n_chunk} (at byte {offset})"
                    n_chunk += 1
                    chunk = _parse_chunk(body)
                    for rec in _chunk_records(_decompress_chunk(chunk, max_chunk_bytes), skip):
                        if wanted is not None and type(rec) is Channel and rec.topic not in wanted:
                            skip.add(rec.id)
                        yield rec
                elif opcode == _OP_MESSAGE:
                    if length < _MESSAGE_HEAD:
                        raise _CorruptError(f"a message record of {length} bytes is too short")
                    (cid,) = struct.unpack_from("<H", body, 0)
                    if cid not in skip:
                        yield RawMessage(cid, body[_MESSAGE_HEAD:])
                elif opcode in (_OP_SCHEMA, _OP_CHANNEL, _OP_METADATA):
                    stream = ReadDataStream(io.BytesIO(body))
                    kind = {_OP_SCHEMA: Schema, _OP_CHANNEL: Channel, _OP_METADATA: Metadata}
                    rec = kind[opcode].read(stream)
                    if wanted is not None and type(rec) is Channel and rec.topic not in wanted:
                        skip.add(rec.id)
                    yield rec
                elif opcode == _OP_FOOTER:
                    raise _CorruptError("the footer comes before the data section's end")
                offset += 9 + length
        except _CorruptError as exc:
            raise LogFormatError(f"{p}: MCAP {where}: {exc}; the file is corrupt") from None
        except GeneratorExit:
            raise
        except Exception as exc:  # record parsers raise many types on corrupt input
            name = type(exc).__name__
            raise LogFormatError(
                f"{p}: MCAP {where}: not a readable MCAP recording ({name}: {exc})"
            ) from None


def _metadata_of(record: Any) -> dict[str, str] | None:
    if type(record).__name__ == "Metadata" and record.name == "beaksense":
        return dict(record.metadata)
    return None


def mcap_metadata(path: str | Path) -> dict[str, str]:
    """The ``beaksense`` metadata record of an MCAP (``{}`` when it has none).

    Read from the start of the file (beaksense writes it before the first sample); a
    file cut short is read as far as it goes.
    """
    for record in iter_records(path, allow_cut=True):
        meta = _metadata_of(record)
        if meta is not None:
            return meta
        if isinstance(record, RawMessage):
            break
    return {}


def read_mcap_provenance(path: str | Path) -> Any:
    """The configuration and software version an MCAP records (a
    :class:`~beaksense.io.provenance.Provenance`), or ``None`` if it records none."""
    from beaksense.io.provenance import provenance_from_metadata

    return provenance_from_metadata(mcap_metadata(path), str(path))


def read_mcap_config(path: str | Path) -> Any:
    """The sensor configuration an MCAP was written with, or ``None`` if it has none."""
    prov = read_mcap_provenance(path)
    return None if prov is None else prov.config


_F5 = struct.Struct("<5d")
_U32 = struct.Struct("<I")


def _values_offset(data: bytes) -> int:
    """Offset of the first value after a std_msgs/Header in a little-endian CDR payload."""
    if bytes(data[:4]) != _CDR_LE:
        raise ValueError("not little-endian CDR")
    q = 12 + _U32.unpack_from(data, 12)[0]  # payload offsets: stamp 0..8, frame id 8..
    return 4 + q


def _fast_sample(data: bytes) -> tuple[float, ...]:
    q = _values_offset(data) - 4
    return _F5.unpack_from(data, 4 + q + (-q % 8))


def _fast_extras(data: bytes) -> list[float]:
    q = _values_offset(data) - 4
    q += -q % 4
    n = _U32.unpack_from(data, 4 + q)[0]
    q += 4
    q += -q % 8
    if 4 + q + 8 * n > len(data):
        raise ValueError(f"{n} values do not fit in {len(data)} bytes")
    return list(struct.unpack_from(f"<{n}d", data, 4 + q))


def _generic(decode: Any, what: str) -> Any:
    def sample(data: bytes) -> tuple[float, ...]:
        msg = decode(bytes(data))
        try:
            return tuple(float(getattr(msg, f)) for f in _SAMPLE_FIELDS)
        except (AttributeError, TypeError, ValueError):
            raise _NotSampleError from None

    def extras(data: bytes) -> Any:
        return decode(bytes(data))

    return sample if what == "sample" else extras


def _numbers(path: Path, index: int, values: list[Any], topic: str = TOPIC_EXTRAS) -> list[float]:
    """The values of an extras message of another writer's type as floats, or a
    :class:`LogFormatError` naming the message when they are not numbers (text)."""
    try:
        return [float(v) for v in values]
    except (TypeError, ValueError):
        shown = ", ".join(repr(v) for v in values[:3]) + (", ..." if len(values) > 3 else "")
        raise LogFormatError(
            f"{path}: message {index} on {topic}: its values ({shown}) are not "
            "numbers; the extras must be float64 values (beaksense_msgs/msg/SampleExtras)"
        ) from None


class _NotSampleError(Exception):
    """Internal: a message on the samples topic is not a beaksense_msgs/msg/Sample."""


_SAMPLE_FIELDS = ("t", "gamma1", "gamma2", "theta_m", "theta_l")
_SAMPLE_SCHEMA, _EXTRAS_SCHEMA = SAMPLE_DEF.encode(), EXTRAS_DEF.encode()


_SHIPPED = {
    "sample": ("beaksense_msgs/msg/Sample", _fast_sample),
    "extras": ("beaksense_msgs/msg/SampleExtras", _fast_extras),
}


def _decoder(path: Path, topic: str, schema: Any, factory: Any, what: str = "sample") -> Any:
    """(payload -> values) for the samples (``what="sample"``) or extras (``"extras"``)
    topic, fast for beaksense's own types.

    A schema without its definition (empty data, as a copy that could not find it stores)
    of the beaksense type is read with the shipped definition of ``ros2/beaksense_msgs``.
    """
    data = bytes(schema.data)
    if what == "sample" and data == _SAMPLE_SCHEMA:
        return _fast_sample
    if what == "extras" and data == _EXTRAS_SCHEMA:
        return _fast_extras
    if not data.strip():
        name, fast = _SHIPPED[what]
        if schema.name in (name, name.replace("/msg/", "/")):
            return fast
        raise LogFormatError(
            f"{path}: schema {schema.name!r} of {topic} has no message definition (its data "
            f"is empty); only {name} can be read without one"
        )
    try:
        decode = factory.decoder_for("cdr", schema)
    except Exception as exc:
        raise LogFormatError(
            f"{path}: schema {schema.name!r} of {topic} is not a ROS 2 message "
            f"definition ({type(exc).__name__}: {exc})"
        ) from None
    if decode is None:
        raise LogFormatError(
            f"{path}: {topic} (schema {schema.name!r}, encoding {schema.encoding!r}) is not "
            "CDR-encoded ROS 2"
        )
    return _generic(decode, what)


#: How many samples an extras message may be away from its sample (in file order) and
#: still be paired with it by their equal ``header.stamp``.
PAIRING_WINDOW = 64


def samples_topic_of(path: str | Path, topic: str | None = None) -> str:
    """The samples topic to read in an MCAP: ``topic``, a namespace or the default, by the
    rule of :mod:`beaksense.io.topics` over the file's channels (from its summary).

    A file without a readable summary (cut short) is read on ``/beaksense/samples`` by
    default; a ``topic`` given for it is checked against its channels, read from its data
    section.
    """
    from beaksense.io.topics import resolve_samples_topic

    p = Path(path)
    if not p.is_file():
        return TOPIC_SAMPLES if topic is None else topic  # iter_records names the problem
    try:
        names = _summary_topics(p)
    except Exception:  # crafted or cut summaries raise many types
        names = None
    if names is None:
        if topic is None:
            return TOPIC_SAMPLES
        names = [name for name, _, _ in _counted_summary(p)]
    return resolve_samples_topic(p, names, topic)


_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary start, summary offset start, CRC
_OP_SUMMARY_OFFSET = 0x0E


def _summary_topics(p: Path) -> list[str] | None:
    """The topics of the Channel records of an MCAP's summary section, read alone (constant
    memory: the chunk indexes are skipped); None when the file has no summary."""
    from mcap.records import Channel
    from mcap.stream_reader import ReadDataStream

    with p.open("rb") as handle:
        size = handle.seek(0, os.SEEK_END)
        if size < len(_MAGIC) * 2 + _FOOTER.size:
            return None
        handle.seek(size - len(_MAGIC) - _FOOTER.size)
        tail = handle.read(_FOOTER.size + len(_MAGIC))
        if tail[_FOOTER.size :] != _MAGIC:
            return None
        opcode, _, start, offsets, _ = _FOOTER.unpack_from(tail, 0)
        if opcode != _OP_FOOTER or start == 0:
            return None
        end = offsets or size - len(_MAGIC) - _FOOTER.size
        if offsets:  # the summary offsets say where the channel records are
            handle.seek(offsets)
            while handle.tell() < size - len(_MAGIC) - _FOOTER.size:
                op, length = _RECORD.unpack(handle.read(_RECORD.size))
                body = handle.read(length)
                if op == _OP_SUMMARY_OFFSET and body[0] == _OP_CHANNEL:
                    group_start, group_length = struct.unpack_from("<QQ", body, 1)
                    start, end = group_start, group_start + group_length
                    break
            else:
                return []
        topics = []
        handle.seek(start)
        while handle.tell() < end:
            op, length = _RECORD.unpack(handle.read(_RECORD.size))
            if op == _OP_CHANNEL:
                body = handle.read(length)
                topics.append(Channel.read(ReadDataStream(io.BytesIO(body))).topic)
            else:
                handle.seek(length, os.SEEK_CUR)
        return topics


def _iter_messages(
    path: Path, with_extras: bool, max_chunk_bytes: int = MAX_CHUNK_BYTES, topic: str | None = None
) -> Iterator[tuple[int, tuple[float, ...], list[float] | None, list[str]]]:
    """Yield (index, (t, Γ1, Γ2, θm, θl), extras values or None, extras names).

    The samples are on ``topic`` (:func:`samples_topic_of`), their extras on its sibling
    ``sample_extras`` (:func:`beaksense.io.topics.sibling_topic`).

    An extras message is paired with the sample of equal ``header.stamp`` (the first
    unpaired one, within :data:`PAIRING_WINDOW` samples either way, so extras written before
    their sample pair too); extras that pair with no sample are dropped and samples left
    without extras get ``None``, both with one warning at the end. Without the metadata's
    names the extras are named ``extra_0``, ``extra_1``, … (with a warning). A file cut
    short (a killed recording) gives its complete chunks' samples, with a warning.
    """
    from collections import deque

    from mcap_ros2.decoder import DecoderFactory

    from beaksense.io.topics import sibling_topic

    samples_topic = samples_topic_of(path, topic)
    extras_topic = sibling_topic(samples_topic, "sample_extras")
    factory = DecoderFactory()
    schemas: dict[int, Any] = {}
    channels: dict[int, tuple[str, int]] = {}
    decoders: dict[int, Any] = {}
    names: list[str] = []
    old_fields: list[str] = []
    has_extras = False  # an extras channel or named extras: samples wait for their extras
    index = 0  # samples yielded
    n_decoded = 0  # sample messages decoded (for messages naming a sample)
    pending: deque[list[Any]] = deque()  # [key, sample, extras or None], file order
    waiting: deque[tuple[bytes, list[float], int]] = deque()  # extras before their sample
    dropped = unpaired = 0
    cut: CutShort | None = None
    want = {samples_topic, extras_topic} if with_extras else {samples_topic}

    def ready(final: bool) -> Iterator[tuple[int, tuple[float, ...], Any, list[str]]]:
        nonlocal index, unpaired, dropped
        while pending and (final or pending[0][2] is not None or len(pending) > PAIRING_WINDOW):
            _, sample, values = pending.popleft()
            if values is None:
                unpaired += 1
            yield index, sample, values, names
            index += 1
        while waiting and (final or n_decoded - waiting[0][2] > PAIRING_WINDOW):
            waiting.popleft()
            dropped += 1

    for record in iter_records(path, max_chunk_bytes, want, allow_cut=True):
        if isinstance(record, RawMessage):
            cid = record.channel_id
            decode = decoders.get(cid)
            if decode is None:
                topic, schema_id = channels.get(cid, ("", 0))
                if topic not in want:
                    continue
                schema = schemas.get(schema_id)
                if schema is None:
                    raise LogFormatError(f"{path}: message {n_decoded}: {topic} has no schema")
                what = "sample" if topic == samples_topic else "extras"
                decode = decoders[cid] = (topic, _decoder(path, topic, schema, factory, what))
            topic, fn = decode
            try:
                decoded = fn(record.data)
            except _NotSampleError:
                raise LogFormatError(
                    f"{path}: message {n_decoded} on {samples_topic} is not a "
                    "beaksense_msgs/msg/Sample"
                ) from None
            except Exception as exc:
                raise LogFormatError(
                    f"{path}: message {n_decoded} on {topic} does not decode "
                    f"({type(exc).__name__}: {exc})"
                ) from None
            if topic == samples_topic:
                n_decoded += 1
                if not has_extras:
                    yield index, decoded, None, names
                    index += 1
                    continue
                # the pairing key: header.stamp (first in both types, after the 4-byte CDR
                # encapsulation header)
                key = bytes(record.data[4:12])
                if not waiting:  # the usual case: its extras come next
                    pending.append([key, decoded, None])
                    if len(pending) > PAIRING_WINDOW:
                        yield from ready(False)
                    continue
                values = None
                for k, item in enumerate(waiting):
                    if item[0] == key:
                        values = item[1]
                        del waiting[k]
                        break
                pending.append([key, decoded, values])
                yield from ready(False)
                continue
            if isinstance(decoded, list):
                values = decoded  # beaksense's own type: float64 values
            elif hasattr(decoded, "values"):
                values = _numbers(path, n_decoded, list(decoded.values), extras_topic)
            else:  # format version 1: one field per extra column
                values = _numbers(
                    path,
                    n_decoded,
                    [getattr(decoded, f, math.nan) for f in old_fields],
                    extras_topic,
                )
            if not names:
                names = [f"extra_{i}" for i in range(len(values))]
                warnings.warn(
                    f"{path}: no 'beaksense' metadata names the {len(values)} values of "
                    f"{extras_topic}: they are read as {', '.join(names)}",
                    BeaksenseWarning,
                    stacklevel=3,
                )
            if len(values) != len(names):
                raise LogFormatError(
                    f"{path}: message {n_decoded}: {len(values)} extras, the metadata "
                    f"names {len(names)}"
                )
            key = bytes(record.data[4:12])
            if len(pending) == 1 and pending[0][0] == key and not waiting:  # the usual case
                yield index, pending.popleft()[1], values, names
                index += 1
                continue
            for item in pending:
                if item[2] is None and item[0] == key:
                    item[2] = values
                    break
            else:
                waiting.append((key, values, n_decoded))
            yield from ready(False)
        elif type(record).__name__ == "Channel":
            channels[record.id] = (record.topic, record.schema_id)
            decoders.pop(record.id, None)
            if with_extras and record.topic == extras_topic:
                has_extras = True
        elif type(record).__name__ == "Schema":
            schemas[record.id] = record
        elif isinstance(record, CutShort):
            cut = record
        elif with_extras and (meta := _metadata_of(record)) is not None:
            try:
                names = [str(n) for n in json.loads(meta.get("extras", "[]"))]
                old_fields = [str(n) for n in json.loads(meta.get("extras_fields", "[]"))]
            except (ValueError, TypeError):
                raise LogFormatError(
                    f"{path}: metadata 'beaksense': key 'extras' is not a JSON list of names"
                ) from None
            has_extras = has_extras or bool(names)
    cut_lost = 0
    if cut is not None:  # samples whose extras were in the record cut off: incomplete
        while pending and pending[-1][2] is None:
            pending.pop()
            cut_lost += 1
    yield from ready(True)
    if index == 0:
        if cut is not None:
            raise LogFormatError(
                f"{path}: MCAP cut short at byte {cut.end} (an interrupted recording?) "
                f"before any complete sample on {samples_topic}"
            )
        raise LogFormatError(f"{path}: no messages on {samples_topic}")
    if dropped or unpaired:
        parts = []
        if dropped:
            parts.append(f"{dropped} {extras_topic} message(s) pair with no sample: dropped")
        if unpaired:
            parts.append(f"{unpaired} sample(s) have no extras: NaN")
        warnings.warn(f"{path}: {'; '.join(parts)}", BeaksenseWarning, stacklevel=3)
    if cut is not None:
        warnings.warn(
            f"{path}: the MCAP was cut short at byte {cut.end} (an interrupted recording): "
            f"{index} sample(s) recovered from its {cut.chunks} complete chunk(s)"
            + (f", {cut_lost} more without their extras dropped" if cut_lost else ""),
            BeaksenseWarning,
            stacklevel=3,
        )


def checked_sample(
    path: Path, index: int, row: tuple[float, ...], last_t: float
) -> tuple[float, ...]:
    """``row`` (a sample, ``t`` first) if its time is finite and after ``last_t``, else a
    :class:`LogFormatError` naming the message; the rule of every message-based reader."""
    t = row[0]
    if not math.isfinite(t):
        raise LogFormatError(f"{path}: message {index}: field 't': time {t} is not finite")
    if t <= last_t:
        raise LogFormatError(
            f"{path}: message {index}: field 't': time {t!r} s is not greater than the "
            f"previous {last_t!r} s (time must increase strictly)"
        )
    return row


def iter_mcap_samples(
    path: str | Path, max_chunk_bytes: int = MAX_CHUNK_BYTES, topic: str | None = None
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield (t, Γ1, Γ2, θm, θl) per sample message, chunk by chunk (constant memory);
    ``topic``: the samples topic or its namespace (:func:`samples_topic_of`)."""
    p = Path(path)
    last_t = -math.inf
    for index, msg, _, _ in _iter_messages(p, False, max_chunk_bytes, topic):
        row = checked_sample(p, index, msg, last_t)
        last_t = row[0]
        yield row  # type: ignore[misc]


def iter_mcap_blocks(
    path: str | Path,
    block_rows: int = 65_536,
    max_chunk_bytes: int = MAX_CHUNK_BYTES,
    topic: str | None = None,
) -> Iterator[Recording]:
    """Sample messages (with their extras) in blocks of ``block_rows`` as recordings;
    ``topic``: the samples topic or its namespace (:func:`samples_topic_of`)."""
    p = Path(path)
    last_t = -math.inf
    it = _iter_messages(p, True, max_chunk_bytes, topic)
    while True:
        items = list(itertools.islice(it, block_rows))
        if not items:
            return
        rows = []
        for index, msg, _, _ in items:
            row = checked_sample(p, index, msg, last_t)
            last_t = row[0]
            rows.append(row)
        names = items[-1][3]
        ex = {}
        if names:
            nan = [math.nan] * len(names)
            ecols = list(zip(*(nan if it_[2] is None else it_[2] for it_ in items), strict=True))
            ex = {name: [float(v) for v in ecols[i]] for i, name in enumerate(names)}
        yield Recording.from_arrays(*zip(*rows, strict=True), extras=ex, source=str(p))


def read_mcap(
    path: str | Path, max_chunk_bytes: int = MAX_CHUNK_BYTES, topic: str | None = None
) -> Recording:
    """Read an MCAP written by beaksense (or any file with ``/beaksense/samples``).

    ``topic`` names the samples topic or its namespace (``/robot1`` reads
    ``/robot1/beaksense/samples`` and its extras ``/robot1/beaksense/sample_extras``);
    by default ``/beaksense/samples``, else the file's only topic ending in it
    (:func:`samples_topic_of`).

    Raises
    ------
    LogFormatError
        Not MCAP, corrupt (a CRC or size mismatch, naming the chunk), a chunk above
        ``max_chunk_bytes``, no sample messages, wrong message type or non-increasing time,
        naming the file and the message index.
    """
    p = Path(path)
    rows: list[tuple[float, ...]] = []
    extra_rows: list[list[float] | None] = []
    names: list[str] = []
    last_t = -math.inf
    for index, msg, extras, file_names in _iter_messages(p, True, max_chunk_bytes, topic):
        names = file_names
        row = checked_sample(p, index, msg, last_t)
        last_t = row[0]
        rows.append(row)
        extra_rows.append(None if extras is None else [float(v) for v in extras])
    cols = list(zip(*rows, strict=True))
    ex = {}
    if names:
        nan = [math.nan] * len(names)
        ecols = list(zip(*(nan if e is None else e for e in extra_rows), strict=True))
        ex = {name: list(ecols[i]) for i, name in enumerate(names)}
    return Recording.from_arrays(*cols, extras=ex, source=str(p))


def mcap_summary(path: str | Path) -> list[tuple[str, str, int]]:
    """(topic, message type, message count) per channel, from the MCAP summary.

    A file without a readable summary (cut short by a kill, or cut inside its summary) is
    counted by reading its data section instead (:func:`iter_records`, its complete
    chunks for a file cut short).
    """
    from mcap.reader import make_reader

    try:
        with Path(path).open("rb") as handle:
            summary = make_reader(handle).get_summary()
    except Exception:  # crafted or cut summaries raise many types
        summary = None
    if summary is None:
        return _counted_summary(path)
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out = []
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        out.append((ch.topic, schema.name if schema else "?", int(counts.get(cid, 0))))
    return out


def _counted_summary(path: str | Path) -> list[tuple[str, str, int]]:
    """:func:`mcap_summary` by reading the data section, record by record."""
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    counts: dict[int, int] = {}
    for record in iter_records(path, allow_cut=True):
        if isinstance(record, RawMessage):
            counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
        elif type(record).__name__ == "Channel":
            channels[record.id] = (record.topic, record.schema_id)
        elif type(record).__name__ == "Schema":
            schemas[record.id] = record.name
    return [
        (topic, schemas.get(sid, "?"), counts.get(cid, 0))
        for cid, (topic, sid) in sorted(channels.items())
    ]
