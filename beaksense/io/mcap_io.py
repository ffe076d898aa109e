"""MCAP recordings with ROS 2 (CDR) messages, no ROS installation needed.

Topics (``docs/formats.md``), all stamped with the sample time in ``header.stamp`` and the
MCAP log time (nanoseconds, clipped at 0):

=================================  ==================================  =========================
topic                              message type                        content
=================================  ==================================  =========================
``/beaksense/samples``             ``beaksense_msgs/msg/Sample``       t, gamma1, gamma2,
                                                                       theta_m, theta_l (float64,
                                                                       the log columns; plot these)
``/beaksense/sample_extras``       ``beaksense_msgs/msg/SampleExtras`` one float64 field per
                                                                       extra column (if any)
``/beaksense/joint_states``        ``sensor_msgs/msg/JointState``      ``beak_opening`` = θm,
                                                                       ``lower_mandible`` = θl
``/beaksense/contact_point``       ``geometry_msgs/msg/PointStamped``  valid estimates: point.x
                                                                       = x_c [m] along the beam
``/beaksense/contact_force``       ``geometry_msgs/msg/WrenchStamped`` valid estimates: force.z
                                                                       = F_c [N] (up, on the
                                                                       beam), torque.y = F_c x_c
``/beaksense/phase``               ``std_msgs/msg/UInt8``              pipeline phase, on change
``/beaksense/events``              ``std_msgs/msg/String``             one event JSON per
                                                                       contact
=================================  ==================================  =========================

Frame ``beak_base``: x along the beam from the base gauge, z up. The metadata record
``beaksense`` holds the format version, the source and the extras' column names (JSON).
Reading uses only ``/beaksense/samples`` (and the extras), in file order, so a file written
by :func:`write_mcap` round-trips losslessly (float64 in CDR is exact).
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from beaksense.errors import LogFormatError, UsageError
from beaksense.recording import Recording

FORMAT_VERSION = "1"
FRAME_ID = "beak_base"
TOPIC_SAMPLES = "/beaksense/samples"
TOPIC_EXTRAS = "/beaksense/sample_extras"
TOPIC_JOINTS = "/beaksense/joint_states"
TOPIC_POINT = "/beaksense/contact_point"
TOPIC_FORCE = "/beaksense/contact_force"
TOPIC_PHASE = "/beaksense/phase"
TOPIC_EVENTS = "/beaksense/events"

_SEP = "=" * 80 + "\n"
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_DEPS = _SEP + _HEADER + _SEP + _TIME


def _msgdef(body: str, *deps: str) -> str:
    return body + "".join(_SEP + d for d in deps) + _DEPS


SAMPLE_DEF = _msgdef(
    "std_msgs/Header header\nfloat64 t\nfloat64 gamma1\nfloat64 gamma2\nfloat64 theta_m\n"
    "float64 theta_l\n"
)
JOINT_DEF = _msgdef(
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
    "float64[] effort\n"
)
_POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
_VECTOR = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_WRENCH = "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"
POINT_DEF = _msgdef("std_msgs/Header header\ngeometry_msgs/Point point\n", _POINT)
WRENCH_DEF = _msgdef("std_msgs/Header header\ngeometry_msgs/Wrench wrench\n", _WRENCH, _VECTOR)
UINT8_DEF = "uint8 data\n"
STRING_DEF = "string data\n"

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


def _stamp(t: float) -> dict[str, int]:
    if not math.isfinite(t):
        return {"sec": 0, "nanosec": 0}
    sec = math.floor(t)
    nsec = round((t - sec) * 1e9)
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    sec = max(-(2**31), min(2**31 - 1, sec))
    return {"sec": int(sec), "nanosec": int(max(0, nsec))}


def _log_time(t: float) -> int:
    if not math.isfinite(t) or t <= 0.0:
        return 0
    return int(min(round(t * 1e9), 2**63 - 1))


class McapRecordingWriter:
    """Streaming MCAP writer: samples, then estimates and events as they come.

    Constant memory (the MCAP writer flushes each ~1 MB chunk). Call :meth:`close`.

    Parameters
    ----------
    path : path
        Output file.
    extras : sequence of str
        Names of the extra columns that :meth:`write_sample` will be given.
    source : str
        Recorded in the ``beaksense`` metadata.
    """

    def __init__(self, path: str | Path, extras: Iterable[str] = (), source: str = "") -> None:
        from mcap_ros2.writer import Writer

        self._file = Path(path).open("wb")  # noqa: SIM115 - closed in close()
        self._w = Writer(self._file)
        self.extras = list(extras)
        self._fields = ros_field_names(self.extras)
        w = self._w
        self._s_sample = w.register_msgdef("beaksense_msgs/msg/Sample", SAMPLE_DEF)
        self._s_joint = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_DEF)
        self._s_point = w.register_msgdef("geometry_msgs/msg/PointStamped", POINT_DEF)
        self._s_wrench = w.register_msgdef("geometry_msgs/msg/WrenchStamped", WRENCH_DEF)
        self._s_phase = w.register_msgdef("std_msgs/msg/UInt8", UINT8_DEF)
        self._s_string = w.register_msgdef("std_msgs/msg/String", STRING_DEF)
        self._s_extras = None
        if self.extras:
            body = "std_msgs/Header header\n" + "".join(f"float64 {f}\n" for f in self._fields)
            self._s_extras = w.register_msgdef("beaksense_msgs/msg/SampleExtras", _msgdef(body))
        w.add_metadata(
            "beaksense",
            {
                "format_version": FORMAT_VERSION,
                "source": source,
                "extras": json.dumps(self.extras),
                "extras_fields": json.dumps(self._fields),
                "frame_id": FRAME_ID,
            },
        )
        self._seq = 0
        self._phase = -1
        self.closed = False

    def write_sample(
        self,
        t: float,
        gamma1: float,
        gamma2: float,
        theta_m: float,
        theta_l: float,
        extras: Iterable[float] = (),
    ) -> None:
        """One sample on ``/beaksense/samples`` (+ extras, + joint states)."""
        header = {"stamp": _stamp(t), "frame_id": FRAME_ID}
        lt = _log_time(t)
        seq = self._seq
        self._seq += 1
        w = self._w
        w.write_message(
            TOPIC_SAMPLES,
            self._s_sample,
            {
                "header": header,
                "t": t,
                "gamma1": gamma1,
                "gamma2": gamma2,
                "theta_m": theta_m,
                "theta_l": theta_l,
            },
            log_time=lt,
            sequence=seq,
        )
        if self._s_extras is not None:
            msg: dict[str, Any] = {"header": header}
            values = list(extras)
            if len(values) != len(self._fields):
                raise UsageError(f"expected {len(self._fields)} extras, got {len(values)}")
            msg.update(zip(self._fields, values, strict=True))
            w.write_message(TOPIC_EXTRAS, self._s_extras, msg, log_time=lt, sequence=seq)
        w.write_message(
            TOPIC_JOINTS,
            self._s_joint,
            {
                "header": header,
                "name": ["beak_opening", "lower_mandible"],
                "position": [theta_m, theta_l],
                "velocity": [],
                "effort": [],
            },
            log_time=lt,
            sequence=seq,
        )

    def write_estimate(self, t: float, contact_point_m: float, force_n: float) -> None:
        """A valid estimate on ``/beaksense/contact_point`` and ``/beaksense/contact_force``."""
        header = {"stamp": _stamp(t), "frame_id": FRAME_ID}
        lt = _log_time(t)
        self._w.write_message(
            TOPIC_POINT,
            self._s_point,
            {"header": header, "point": {"x": contact_point_m, "y": 0.0, "z": 0.0}},
            log_time=lt,
        )
        self._w.write_message(
            TOPIC_FORCE,
            self._s_wrench,
            {
                "header": header,
                "wrench": {
                    "force": {"x": 0.0, "y": 0.0, "z": force_n},
                    "torque": {"x": 0.0, "y": force_n * contact_point_m, "z": 0.0},
                },
            },
            log_time=lt,
        )

    def write_phase(self, t: float, phase: int) -> None:
        """The pipeline phase on ``/beaksense/phase`` when it changes."""
        if phase != self._phase:
            self._phase = phase
            self._w.write_message(TOPIC_PHASE, self._s_phase, {"data": int(phase)}, _log_time(t))

    def write_event(self, t: float, event: dict[str, Any]) -> None:
        """An event object as JSON on ``/beaksense/events``."""
        text = json.dumps(event, allow_nan=False)
        self._w.write_message(TOPIC_EVENTS, self._s_string, {"data": text}, _log_time(t))

    def close(self) -> None:
        """Finish the MCAP (summary, index) and close the file."""
        if not self.closed:
            self._w.finish()
            self._file.close()
            self.closed = True

    def __enter__(self) -> McapRecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_mcap(recording: Recording, path: str | Path) -> None:
    """Write a recording as MCAP (raw samples and extras; lossless)."""
    extras = list(recording.extras)
    arrays = [recording.extras[k].tolist() for k in extras]
    with McapRecordingWriter(path, extras, recording.source) as w:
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


def _iter_messages(path: Path, with_extras: bool) -> Iterator[tuple[int, Any, Any, list[str]]]:
    """Yield (index, sample message, extras message or None, extras names)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    if not path.exists():
        raise LogFormatError(f"{path}: no such recording")
    index = 0
    with path.open("rb") as handle:
        try:
            reader = make_reader(handle, decoder_factories=[DecoderFactory()])
            names: list[str] = []
            fields: list[str] = []
            if with_extras:
                for meta in reader.iter_metadata():
                    if meta.name == "beaksense":
                        names = json.loads(meta.metadata.get("extras", "[]"))
                        fields = json.loads(meta.metadata.get("extras_fields", "[]"))
            topics = [TOPIC_SAMPLES, TOPIC_EXTRAS] if fields else [TOPIC_SAMPLES]
            pending = None
            for _schema, channel, _message, decoded in reader.iter_decoded_messages(
                topics, log_time_order=False
            ):
                if channel.topic == TOPIC_SAMPLES:
                    if pending is not None:
                        if fields:
                            raise LogFormatError(
                                f"{path}: message {index}: sample without its extras"
                            )
                        yield index, pending, None, names
                        index += 1
                    pending = decoded
                    if not fields:
                        yield index, pending, None, names
                        index += 1
                        pending = None
                else:
                    if pending is None:
                        raise LogFormatError(f"{path}: message {index}: extras without a sample")
                    yield index, pending, [getattr(decoded, f) for f in fields], names
                    index += 1
                    pending = None
            if pending is not None:
                raise LogFormatError(f"{path}: message {index}: sample without its extras")
        except LogFormatError:
            raise
        except Exception as exc:  # the mcap reader raises many types on corrupt input
            raise LogFormatError(
                f"{path}: message {index}: not a readable MCAP recording "
                f"({type(exc).__name__}: {exc})"
            ) from None
    if index == 0:
        raise LogFormatError(f"{path}: no messages on {TOPIC_SAMPLES}")


def _checked(path: Path, index: int, msg: Any, last_t: float) -> tuple[float, ...]:
    try:
        row = (
            float(msg.t),
            float(msg.gamma1),
            float(msg.gamma2),
            float(msg.theta_m),
            float(msg.theta_l),
        )
    except (AttributeError, TypeError, ValueError):
        raise LogFormatError(
            f"{path}: message {index} on {TOPIC_SAMPLES} is not a beaksense_msgs/msg/Sample"
        ) from None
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
    path: str | Path,
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield (t, Γ1, Γ2, θm, θl) per sample message, chunk by chunk (constant memory)."""
    p = Path(path)
    last_t = -math.inf
    for index, msg, _, _ in _iter_messages(p, with_extras=False):
        row = _checked(p, index, msg, last_t)
        last_t = row[0]
        yield row  # type: ignore[misc]


def iter_mcap_blocks(path: str | Path, block_rows: int = 65_536) -> Iterator[Recording]:
    """Sample messages in blocks of ``block_rows`` as :class:`Recording` objects."""
    p = Path(path)
    it = iter_mcap_samples(p)
    while True:
        rows = list(itertools.islice(it, block_rows))
        if not rows:
            return
        yield Recording.from_arrays(*zip(*rows, strict=True), source=str(p))


def read_mcap(path: str | Path) -> Recording:
    """Read an MCAP written by beaksense (or any file with ``/beaksense/samples``).

    Raises
    ------
    LogFormatError
        Not MCAP, corrupt, no sample messages, wrong message type or non-increasing time,
        naming the file and the message index.
    """
    p = Path(path)
    rows: list[tuple[float, ...]] = []
    extra_rows: list[list[float]] = []
    names: list[str] = []
    last_t = -math.inf
    for index, msg, extras, file_names in _iter_messages(p, with_extras=True):
        names = file_names
        row = _checked(p, index, msg, last_t)
        last_t = row[0]
        rows.append(row)
        if extras is not None:
            extra_rows.append([float(v) for v in extras])
    cols = list(zip(*rows, strict=True))
    ex = {}
    if names and extra_rows:
        ecols = list(zip(*extra_rows, strict=True))
        ex = {name: list(ecols[i]) for i, name in enumerate(names)}
    return Recording.from_arrays(*cols, extras=ex, source=str(p))


def mcap_summary(path: str | Path) -> list[tuple[str, str, int]]:
    """(topic, message type, message count) per channel, from the MCAP summary."""
    from mcap.reader import make_reader

    with Path(path).open("rb") as handle:
        summary = make_reader(handle).get_summary()
    if summary is None:
        raise LogFormatError(f"{path}: MCAP has no summary section")
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out = []
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        out.append((ch.topic, schema.name if schema else "?", int(counts.get(cid, 0))))
    return out
