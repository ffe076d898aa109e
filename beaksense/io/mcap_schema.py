"""The MCAP recordings' messages: topics, ROS 2 message definitions, fixed CDR layouts, stamps.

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
``/beaksense/force_arrow``         ``visualization_msgs/msg/Marker``     the force as an arrow
                                                                         (ARROW, for 3D views)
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

The force arrow (:func:`force_arrow_marker`) draws F in 3D views, which do not draw a
``WrenchStamped`` (Foxglove's 3D panel, RViz without a wrench plugin): an ``ARROW`` marker in
``beak_base`` given by two points, its tail (x_c, 0, −k F_c) and its head at the contact
point (x_c, 0, 0), so that it points along F and its length is k |F_c| with
k = :data:`FORCE_ARROW_M_PER_N`. It is one marker (namespace :data:`FORCE_ARROW_NS`, id
:data:`FORCE_ARROW_ID`): each message replaces the one before, and it is written with each
valid estimate (action ``ADD``) and removed (action ``DELETE``, once) at the first sample
after them without one. ``DELETE`` rather than a zero-length arrow: the viewers compute the
arrow's direction from its two points (Foxglove divides by their distance), so that a zero
length is undefined there, and with one marker the last message on the topic is the state
to show, which is what a player sends when it seeks into a recording.

Time: ``header.stamp`` and the MCAP log time (one integer nanosecond value) are the
sample time ``t`` for recordings converted or estimated from files, and the host (UNIX)
time of reception for live recordings, whose board time stays in ``Sample.t`` and the
extras ``t_board_s``/``seq``. An event is stamped like its release sample (or the last
sample, for a contact still open).

The metadata record ``beaksense`` holds the format version, the software version, the
source, the time base, the extras' column names and, under ``beaksense.config`` and
``beaksense.version``, the full resolved sensor configuration (TOML text, see
:mod:`beaksense.io.provenance`) it was written with.
"""

from __future__ import annotations

import math
import re
import struct
import sys
from collections.abc import Iterable
from typing import Any

from beaksense.io import frames as _frames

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
TOPIC_FORCE_ARROW = "/beaksense/force_arrow"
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
#: The definitions a message with a ``std_msgs/Header`` depends on (Header, Time).
HEADER_DEPS = _SEP + _HEADER + _SEP + _TIME


def _msgdef(body: str, *deps: str) -> str:
    return body + "".join(_SEP + d for d in deps) + HEADER_DEPS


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

#: ``visualization_msgs/msg/Marker`` of ROS 2 Jazzy (visualization_msgs 5.3): the ``.msg``
#: file without its comments, and the types it uses.
MARKER_MSG = (
    "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n"
    "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n"
    "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n"
    "int32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
    "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
    "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
    "builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n"
    "std_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\n"
    "UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\nMeshFile mesh_file\n"
    "bool mesh_use_embedded_materials\n"
)
_POSE = (
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
)
_COLOR = "MSG: std_msgs/ColorRGBA\nfloat32 r\nfloat32 g\nfloat32 b\nfloat32 a\n"
_DURATION = "MSG: builtin_interfaces/Duration\nint32 sec\nuint32 nanosec\n"
_COMPRESSED_IMAGE = (
    "MSG: sensor_msgs/CompressedImage\nstd_msgs/Header header\nstring format\nuint8[] data\n"
)
_UV = "MSG: visualization_msgs/UVCoordinate\nfloat32 u\nfloat32 v\n"
_MESH_FILE = "MSG: visualization_msgs/MeshFile\nstring filename\nuint8[] data\n"
MARKER_DEF = _msgdef(
    MARKER_MSG, _POSE, _POINT, _QUAT, _VECTOR, _COLOR, _DURATION, _COMPRESSED_IMAGE, _UV, _MESH_FILE
)
#: ``Marker.type`` and ``Marker.action`` values used here.
MARKER_ARROW = 0
MARKER_ADD = 0
MARKER_DELETE = 2
#: Length of the force arrow per newton of contact force [m/N]: 0.1 m/N draws the control
#: target's 0.3 N as 3 cm and its 1.5 N limit as 15 cm, half the prototype's 0.3 m beam.
FORCE_ARROW_M_PER_N = 0.1
#: Diameters of the force arrow's shaft and head [m] (``Marker.scale.x``, ``scale.y``).
FORCE_ARROW_SHAFT_DIAMETER_M = 0.004
FORCE_ARROW_HEAD_DIAMETER_M = 0.010
#: The head's share of the arrow's length: ``Marker.scale.z`` = 0 lets RViz and Foxglove
#: draw it at their default, 0.23 of the length; the live view's arrow uses the same.
FORCE_ARROW_HEAD_FRACTION = 0.23
#: Colour of the force arrow (r, g, b, a in [0, 1]): orange, opaque.
FORCE_ARROW_RGBA: tuple[float, float, float, float] = (1.0, 0.5, 0.0, 1.0)
#: Namespace and id of the force arrow (one marker: each message replaces the last).
FORCE_ARROW_NS = "beaksense/force"
FORCE_ARROW_ID = 0

#: The extra columns of a live recording (after the five log columns).
LIVE_EXTRAS: tuple[str, ...] = ("gauge1_raw", "gauge2_raw", "encoder_counts", "seq", "t_board_s")
TF_STATIC_QOS = (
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


def ns_of(t: float) -> int | None:
    """A time [s] as integer nanoseconds (``None`` when not finite).

    The whole seconds are split off exactly before scaling, so epoch-scale times keep
    their nanoseconds; ``header.stamp`` and the MCAP log time both come from this value.
    """
    if not math.isfinite(t):
        return None
    sec = math.floor(t)
    return int(sec) * 1_000_000_000 + round((t - sec) * 1e9)


def stamp_of_ns(ns: int | None) -> tuple[int, int]:
    """(sec, nanosec) of a ``builtin_interfaces/Time`` (zero when not finite; clamped)."""
    if ns is None:
        return 0, 0
    sec, nsec = divmod(ns, 1_000_000_000)
    if sec < -(2**31):
        return -(2**31), 0
    if sec > 2**31 - 1:
        return 2**31 - 1, 999_999_999
    return sec, nsec


def log_of_ns(ns: int | None) -> int:
    """The MCAP log time of a stamp [ns]: 0 when not finite or not positive."""
    if ns is None or ns <= 0:
        return 0
    return min(ns, 2**63 - 1)


def _stamp(t: float) -> dict[str, int]:
    sec, nsec = stamp_of_ns(ns_of(t))
    return {"sec": sec, "nanosec": nsec}


def _log_time(t: float) -> int:
    return log_of_ns(ns_of(t))


CDR_LE = b"\x00\x01\x00\x00"  # CDR encapsulation header, little-endian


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

    def i32(self, v: int) -> _CdrLayout:
        self.align(4).b += struct.pack("<i", v)
        return self

    def u8(self, v: int) -> _CdrLayout:
        self.b += struct.pack("<B", v)
        return self

    def f32(self, *v: float) -> _CdrLayout:
        self.align(4).b += struct.pack(f"<{len(v)}f", *v)
        return self

    def f64(self, *v: float) -> _CdrLayout:
        self.align(8).b += struct.pack(f"<{len(v)}d", *v)
        return self


def _after_header(frame_id: str) -> _CdrLayout:
    """The layout after a header's stamp (8 bytes): its frame id."""
    lay = _CdrLayout()
    lay.b += b"\x00" * 8
    return lay.string(frame_id)


#: Constant middle parts of the per-sample messages (frame id, names, padding): a sample
#: message is header + stamp + this + its float64 values (checked against the generic
#: encoder in the tests).
SAMPLE_MID = bytes(_after_header(FRAME_ID).align(8).b[8:])
JOINT_MID = bytes(
    _after_header(FRAME_ID)
    .u32(2)
    .string(_frames.JOINT_STATE_NAMES[0])
    .string(_frames.JOINT_STATE_NAMES[1])
    .u32(2)
    .align(8)
    .b[8:]
)
JOINT_TAIL = struct.pack("<II", 0, 0)  # empty velocity and effort


def _tf_parts(parent: str, child: str) -> tuple[bytes, bytes]:
    """A ``TFMessage`` of one transform is head + stamp + mid + 7 float64 (translation,
    rotation): (head, mid)."""
    lay = _CdrLayout().u32(1)
    lay.b += b"\x00" * 8  # the stamp
    lay.string(parent).string(child).align(8)
    return bytes(lay.b[:4]), bytes(lay.b[12:])


TF_HEAD, TF_MID = _tf_parts(_frames.LOWER_MANDIBLE_FRAME, _frames.BEAK_FRAME)


def _arrow_parts() -> tuple[bytes, bytes]:
    """A force arrow's ``Marker`` (action ``ADD``) is CDR header + stamp + mid + 6 float64
    (tail, head) + tail, the rest of :func:`force_arrow_marker`'s constant fields: (mid,
    tail)."""
    r, g, b, a = FORCE_ARROW_RGBA
    lay = _after_header(FRAME_ID).string(FORCE_ARROW_NS)
    lay.i32(FORCE_ARROW_ID).i32(MARKER_ARROW).i32(MARKER_ADD)
    lay.f64(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # pose: identity
    lay.f64(FORCE_ARROW_SHAFT_DIAMETER_M, FORCE_ARROW_HEAD_DIAMETER_M, 0.0)  # scale
    lay.f32(r, g, b, a).i32(0).u32(0).u8(0)  # color, lifetime, frame_locked
    lay.u32(2).align(8)  # two points follow
    mid = bytes(lay.b[8:])
    lay.f64(*[0.0] * 6)
    start = len(lay.b)
    lay.u32(0).string("")  # colors, texture_resource
    lay.i32(0).u32(0).string("").string("").u32(0)  # texture: header, format, data
    lay.u32(0).string("").string("")  # uv_coordinates, text, mesh_resource
    lay.string("").u32(0).u8(0)  # mesh_file, mesh_use_embedded_materials
    return mid, bytes(lay.b[start:])


#: The constant parts of a force arrow's ``Marker`` (checked against the generic encoder
#: in the tests): header + stamp + ARROW_MID + tail and head (6 float64) + ARROW_TAIL.
ARROW_MID, ARROW_TAIL = _arrow_parts()


def extras_mid(n: int) -> bytes:
    """The constant middle of a ``SampleExtras`` message of ``n`` values (after the stamp)."""
    return bytes(_after_header(FRAME_ID).u32(n).align(8).b[8:])


def software_version() -> str:
    """The version of beaksense (of the package this module belongs to)."""
    # the package is always imported before its submodules: no import of the facade here
    return str(getattr(sys.modules.get("beaksense"), "__version__", "unknown"))


def opt_float(v: Any) -> float:
    """``v`` as a float, NaN for ``None``."""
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
        "impact_time_s": opt_float(event.get("impact_time_s")),
        "impact_index": _opt_index(event.get("impact_index")),
        "estimate_time_s": opt_float(event.get("estimate_time_s")),
        "estimate_index": _opt_index(event.get("estimate_index")),
        "contact_point_m": opt_float(event.get("contact_point_m")),
        "force_n": opt_float(event.get("force_n")),
        "contact_point_std_m": opt_float(event.get("contact_point_std_m")),
        "force_std_n": opt_float(event.get("force_std_n")),
        "valid": bool(event.get("valid", False)),
        "released": event.get("release_time_s") is not None,
        "release_time_s": opt_float(event.get("release_time_s")),
        "release_index": _opt_index(event.get("release_index")),
        "n_valid_estimates": int(event.get("n_valid_estimates") or 0),
        "reason": str(event.get("reason", "")),
        "contact_frequency_rad_s": opt_float(event.get("contact_frequency_rad_s")),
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


def force_arrow_points(
    contact_point_m: float, force_n: float
) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
    """The force arrow in ``beak_base``: (tail, head) [m], or ``None`` when there is none.

    The head is the contact point (x_c, 0, 0) and the tail (x_c, 0, −k F_c), with
    k = :data:`FORCE_ARROW_M_PER_N`: head − tail = k F_c ẑ = k F. ``None`` for a force
    of zero (no arrow to draw) or a value that is not finite.
    """
    x, f = float(contact_point_m), float(force_n)
    if not (math.isfinite(x) and math.isfinite(f)) or f == 0.0:
        return None
    return (x, 0.0, -FORCE_ARROW_M_PER_N * f), (x, 0.0, 0.0)


def force_arrow_marker(
    header: dict[str, Any], contact_point_m: float = math.nan, force_n: float = math.nan
) -> dict[str, Any]:
    """The ``visualization_msgs/msg/Marker`` (as a dict) of the force arrow.

    An ``ARROW`` with the two points of :func:`force_arrow_points` (identity pose), action
    ``ADD``; action ``DELETE`` and no points when there is no arrow (no valid estimate:
    the default NaNs, or a force of zero). ``header`` is the message's (frame
    ``beak_base``).
    """
    points = force_arrow_points(contact_point_m, force_n)
    r, g, b, a = FORCE_ARROW_RGBA
    return {
        "header": header,
        "ns": FORCE_ARROW_NS,
        "id": FORCE_ARROW_ID,
        "type": MARKER_ARROW,
        "action": MARKER_DELETE if points is None else MARKER_ADD,
        "pose": {
            "position": {"x": 0.0, "y": 0.0, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        },
        "scale": {
            "x": FORCE_ARROW_SHAFT_DIAMETER_M,
            "y": FORCE_ARROW_HEAD_DIAMETER_M,
            "z": 0.0,  # the head: the viewers' default share of the length
        },
        "color": {"r": r, "g": g, "b": b, "a": a},
        "lifetime": {"sec": 0, "nanosec": 0},  # until replaced or deleted
        "frame_locked": False,
        "points": [] if points is None else [dict(zip("xyz", p, strict=True)) for p in points],
        "colors": [],
        "texture_resource": "",
        "texture": {
            "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
            "format": "",
            "data": b"",
        },
        "uv_coordinates": [],
        "text": "",
        "mesh_resource": "",
        "mesh_file": {"filename": "", "data": b""},
        "mesh_use_embedded_materials": False,
    }
