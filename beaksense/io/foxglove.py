"""Live view over the Foxglove WebSocket protocol (the ``foxglove-sdk`` package).

:class:`FoxgloveSink` is a sink of :mod:`beaksense.runner` (``on_sample``/``on_event``/
``close``): it serves what the pipeline sees, sample by sample, to any Foxglove client
(the Foxglove app: *Open connection* → *Foxglove WebSocket* → ``ws://HOST:PORT``). The
layouts ``foxglove/beaksense-layout.foxglove.json`` (the app's *Import from file*) and
``foxglove/beaksense-layout.json`` (the SDK's ``foxglove.layouts`` form) show the
channels that MCAP recordings have too (all but ``/beaksense/filtered``), so that they
open recordings as well. All channels are JSON with a JSON schema; the log time of each
message is the host's clock when it was sent (nanoseconds since the UNIX epoch), ``t`` is
the sample time [s]. A number that is not finite (a gap in the samples, no uncertainty yet) is sent
as ``null``; the schemas say which fields can be.

One port serves both names of the WebSocket subprotocol (:data:`SUBPROTOCOLS`):
``foxglove.sdk.v1``, the only one the SDK's server accepts, and the older
``foxglove.websocket.v1`` of the same protocol (Foxglove Studio, Lichtblick 1.21 and
older, ``@foxglove/ws-protocol`` tools). The port is a small front
(:mod:`beaksense.io.foxglove_front`) that forwards each connection to the SDK's server
on a loopback port and renames the subprotocol in the handshake of a client that offers
only the older name.

===========================  ===========================================================
topic                        fields
===========================  ===========================================================
``/beaksense/samples``       ``t``, ``gamma1``, ``gamma2`` [N·m], ``theta_m``,
                             ``theta_l`` [rad]: the samples as received
``/beaksense/filtered``      ``t``, ``gamma1_filtered_nm``, ``gamma2_filtered_nm``,
                             ``theta_u_filtered_rad``, ``residue_nm``, ``threshold_nm``
``/beaksense/phase``         ``t``, ``phase`` (0 no data … 4 released), ``label``,
                             ``data`` (= ``phase``, the field of the MCAP files); on
                             each change and once a second
``/beaksense/estimate``      ``t``, ``contact_point_m``, ``contact_point_std_m``,
                             ``force_n``, ``force_std_n`` (1σ): each valid estimate
``/beaksense/events``        one contact event (the JSON object of
                             ``docs/log-format.md``) at its release or the end
``/beaksense/force_arrow``   ``foxglove.SceneUpdate``: the force F = F_c ẑ as an arrow in
                             ``beak_base``, head at the contact point (x_c, 0, 0), length
                             k F_c (k = ``FORCE_ARROW_M_PER_N`` of
                             :mod:`beaksense.io.mcap_schema`): each valid estimate; its
                             deletion at the first sample without one
``/tf``                      ``foxglove.FrameTransforms``: ``lower_mandible`` →
                             ``beak_base``, the rotation θm of the joint ``beak_opening``,
                             each sample with a finite θm
``/tf_static``               ``foxglove.FrameTransforms``: the fixed frames (the mount;
                             the gauges and the tip of the pipeline's configuration); at
                             the first sample and once a second, for clients that join late
===========================  ===========================================================

The frames are those of :mod:`beaksense.io.frames` (the URDF of
``ros2/beaksense_description``), as in the MCAP files; the transforms are stamped with the
log time.

The force arrow is the arrow of the MCAP files' ``visualization_msgs/msg/Marker`` on the same
topic (same points, diameters, head share and colour: :func:`force_arrow_update`), as a
``foxglove.SceneUpdate``, the JSON form of Foxglove's own scene schema that its 3D panel
draws, so that one layout shows it live and in a recording. It is one entity (id
``force``): each update replaces it; the deletion removes it.

Needs the extra ``[foxglove]`` (``pip install 'beaksense[foxglove]'``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

from beaksense.errors import UsageError
from beaksense.io import frames as _frames
from beaksense.io import mcap_schema as _ms
from beaksense.io.foxglove_front import (
    LEGACY_SUBPROTOCOL,
    SDK_SUBPROTOCOL,
    SubprotocolFront,
    listening_socket,
)

DEFAULT_PORT = 8765
#: The WebSocket subprotocols the server accepts: the SDK's name, and the older name of
#: the same protocol (see the module docstring).
SUBPROTOCOL = SDK_SUBPROTOCOL
SUBPROTOCOLS: tuple[str, ...] = (SDK_SUBPROTOCOL, LEGACY_SUBPROTOCOL)
TOPIC_SAMPLES = "/beaksense/samples"
TOPIC_FILTERED = "/beaksense/filtered"
TOPIC_PHASE = "/beaksense/phase"
TOPIC_ESTIMATE = "/beaksense/estimate"
TOPIC_EVENTS = "/beaksense/events"
TOPIC_FORCE_ARROW = _ms.TOPIC_FORCE_ARROW
TOPIC_TF = "/tf"
TOPIC_TF_STATIC = "/tf_static"

_PHASE_LABELS = ("no_data", "free", "settling", "estimating", "released")


def _number(doc: str, unit: str = "", nullable: bool = False) -> dict[str, Any]:
    return {
        "type": ["number", "null"] if nullable else "number",
        "description": f"{doc} [{unit}]" if unit else doc,
    }


def _maybe(doc: str, unit: str = "") -> dict[str, Any]:
    """A number that is ``null`` when not finite (a gap, none yet)."""
    return _number(doc, unit, nullable=True)


def _schema(title: str, props: dict[str, dict[str, Any]]) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": props, "required": list(props)}


def _typed(kind: str, doc: str, nullable: bool = False) -> dict[str, Any]:
    return {"type": [kind, "null"] if nullable else kind, "description": doc}


_T = _number("sample time", "s")


def _vector(title: str, keys: str, doc: str) -> dict[str, Any]:
    props = {k: _number(f"{doc} {k}") for k in keys}
    return {"title": title, "type": "object", "properties": props, "required": list(keys)}


_TIME_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
#: The JSON schema of ``foxglove.FrameTransforms`` (the Foxglove schema of that name).
FRAME_TRANSFORMS_SCHEMA: dict[str, Any] = {
    "title": "foxglove.FrameTransforms",
    "type": "object",
    "description": "An array of FrameTransform messages",
    "properties": {
        "transforms": {
            "type": "array",
            "items": {
                "title": "foxglove.FrameTransform",
                "type": "object",
                "description": "A transform between two reference frames in 3D space",
                "properties": {
                    "timestamp": {**_TIME_SCHEMA, "description": "Timestamp of transform"},
                    "parent_frame_id": _typed("string", "Name of the parent frame"),
                    "child_frame_id": _typed("string", "Name of the child frame"),
                    "translation": _vector(
                        "foxglove.Vector3", "xyz", "child origin in the parent frame [m]:"
                    ),
                    "rotation": _vector(
                        "foxglove.Quaternion", "xyzw", "child orientation, unit quaternion:"
                    ),
                },
                "required": [
                    "timestamp",
                    "parent_frame_id",
                    "child_frame_id",
                    "translation",
                    "rotation",
                ],
            },
            "description": "Array of transforms",
        }
    },
    "required": ["transforms"],
}


def _frame_transform(tr: _frames.Transform, ns: int) -> dict[str, Any]:
    """A ``foxglove.FrameTransform`` (JSON) of a transform at time ``ns`` [ns]."""
    return {
        "timestamp": _time_of_ns(ns),
        "parent_frame_id": tr.parent,
        "child_frame_id": tr.child,
        "translation": dict(zip("xyz", tr.translation, strict=True)),
        "rotation": dict(zip("xyzw", tr.rotation, strict=True)),
    }


_POSE_SCHEMA = {
    "title": "foxglove.Pose",
    "type": "object",
    "description": "A position and orientation",
    "properties": {
        "position": _vector("foxglove.Vector3", "xyz", "position [m]:"),
        "orientation": _vector("foxglove.Quaternion", "xyzw", "orientation, unit quaternion:"),
    },
    "required": ["position", "orientation"],
}
_ARROW_SCHEMA = {
    "title": "foxglove.ArrowPrimitive",
    "type": "object",
    "description": "An arrow along the +x axis of its pose, from the pose's position",
    "properties": {
        "pose": _POSE_SCHEMA,
        "shaft_length": _number("length of the shaft", "m"),
        "shaft_diameter": _number("diameter of the shaft", "m"),
        "head_length": _number("length of the head", "m"),
        "head_diameter": _number("diameter of the head", "m"),
        "color": _vector("foxglove.Color", "rgba", "colour in [0, 1]:"),
    },
    "required": [
        "pose",
        "shaft_length",
        "shaft_diameter",
        "head_length",
        "head_diameter",
        "color",
    ],
}
_OTHER_PRIMITIVES = ("cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
#: The JSON schema of ``foxglove.SceneUpdate`` (the Foxglove schema of that name), with the
#: arrows that ``/beaksense/force_arrow`` sends; the other primitives are left empty.
SCENE_UPDATE_SCHEMA: dict[str, Any] = {
    "title": "foxglove.SceneUpdate",
    "type": "object",
    "description": "An update to the entities displayed in a 3D scene",
    "properties": {
        "deletions": {
            "type": "array",
            "description": "Scene entities to delete",
            "items": {
                "title": "foxglove.SceneEntityDeletion",
                "type": "object",
                "description": "Command to remove previously published entities",
                "properties": {
                    "timestamp": _TIME_SCHEMA,
                    "type": {
                        "type": "integer",
                        "description": "0 MATCHING_ID (the entity of that id), 1 ALL",
                    },
                    "id": _typed("string", "id of the entity to delete"),
                },
                "required": ["timestamp", "type", "id"],
            },
        },
        "entities": {
            "type": "array",
            "description": "Scene entities to add or replace",
            "items": {
                "title": "foxglove.SceneEntity",
                "type": "object",
                "description": "A visual element in a 3D scene",
                "properties": {
                    "timestamp": _TIME_SCHEMA,
                    "frame_id": _typed("string", "frame of reference"),
                    "id": _typed("string", "identifier (an entity of that id is replaced)"),
                    "lifetime": {
                        **_TIME_SCHEMA,
                        "title": "duration",
                        "description": "how long to show it (0: until replaced or deleted)",
                    },
                    "frame_locked": _typed("boolean", "whether it follows its frame"),
                    "metadata": {"type": "array", "description": "key/value pairs"},
                    "arrows": {"type": "array", "items": _ARROW_SCHEMA, "description": "arrows"},
                    **{
                        k: {"type": "array", "description": f"{k} (none here)"}
                        for k in _OTHER_PRIMITIVES
                    },
                },
                "required": ["timestamp", "frame_id", "id", "arrows"],
            },
        },
    },
    "required": ["deletions", "entities"],
}
#: Id of the force arrow's entity on ``/beaksense/force_arrow``.
FORCE_ARROW_ENTITY = "force"


def _time_of_ns(ns: int) -> dict[str, int]:
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def force_arrow_update(
    contact_point_m: float = math.nan, force_n: float = math.nan, ns: int = 0
) -> dict[str, Any]:
    """The ``foxglove.SceneUpdate`` (JSON) of the force arrow at time ``ns`` [ns].

    One entity :data:`FORCE_ARROW_ENTITY` in ``beak_base`` with one arrow: from the tail
    of :func:`~beaksense.io.mcap_schema.force_arrow_points` (its pose's position) along
    sign(F_c) ẑ (the pose's +x axis turned by ∓90° about y), of length k |F_c|, split into
    shaft and head as the Marker's viewers do (:data:`~beaksense.io.mcap_schema.
    FORCE_ARROW_HEAD_FRACTION`). Without an arrow (no valid estimate: the default NaNs, or
    a force of zero), the deletion of that entity instead.
    """
    stamp = _time_of_ns(ns)
    points = _ms.force_arrow_points(contact_point_m, force_n)
    if points is None:
        return {
            "deletions": [{"timestamp": stamp, "type": 0, "id": FORCE_ARROW_ENTITY}],
            "entities": [],
        }
    tail, head = points
    length = abs(head[2] - tail[2])
    s = math.copysign(math.sqrt(0.5), head[2] - tail[2])
    head_length = _ms.FORCE_ARROW_HEAD_FRACTION * length
    arrow = {
        "pose": {
            "position": dict(zip("xyz", tail, strict=True)),
            "orientation": {"x": 0.0, "y": -s, "z": 0.0, "w": math.sqrt(0.5)},
        },
        "shaft_length": length - head_length,
        "shaft_diameter": _ms.FORCE_ARROW_SHAFT_DIAMETER_M,
        "head_length": head_length,
        "head_diameter": _ms.FORCE_ARROW_HEAD_DIAMETER_M,
        "color": dict(zip("rgba", _ms.FORCE_ARROW_RGBA, strict=True)),
    }
    entity = {
        "timestamp": stamp,
        "frame_id": _frames.BEAK_FRAME,
        "id": FORCE_ARROW_ENTITY,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
        "arrows": [arrow],
        **{k: [] for k in _OTHER_PRIMITIVES},
    }
    return {"deletions": [], "entities": [entity]}


#: The JSON schema of each channel (topic -> schema); the layouts plot these fields.
SCHEMAS: dict[str, dict[str, Any]] = {
    TOPIC_SAMPLES: _schema(
        "beaksense.Sample",
        {
            "t": _T,
            "gamma1": _maybe("bending moment at the base gauge (null: a gap)", "N·m"),
            "gamma2": _maybe("bending moment at the second gauge (null: a gap)", "N·m"),
            "theta_m": _maybe("beak opening angle, motor encoder (null: a gap)", "rad"),
            "theta_l": _maybe("lower mandible angle from the horizontal (null: a gap)", "rad"),
        },
    ),
    TOPIC_FILTERED: _schema(
        "beaksense.Filtered",
        {
            "t": _T,
            "gamma1_filtered_nm": _maybe("low-passed moment at the base gauge", "N·m"),
            "gamma2_filtered_nm": _maybe("low-passed moment at the second gauge", "N·m"),
            "theta_u_filtered_rad": _maybe("low-passed upper mandible angle", "rad"),
            "residue_nm": _maybe("impact-detection residue (null: none yet)", "N·m"),
            "threshold_nm": _maybe("impact-detection threshold (null: none yet)", "N·m"),
        },
    ),
    TOPIC_PHASE: _schema(
        "beaksense.Phase",
        {
            "t": _T,
            "phase": {
                "type": "integer",
                "description": "0 no data, 1 free, 2 settling, 3 estimating, 4 released",
            },
            "label": {"type": "string", "description": "the phase's name"},
            "data": {
                "type": "integer",
                "description": "the phase again, as the MCAP files' std_msgs/UInt8 data",
            },
        },
    ),
    TOPIC_ESTIMATE: _schema(
        "beaksense.ContactEstimate",
        {
            "t": _T,
            "contact_point_m": _number("contact point x_c from the clamp", "m"),
            "contact_point_std_m": _maybe("1-sigma uncertainty of x_c (null: none)", "m"),
            "force_n": _number("contact force F_c, up on the beam", "N"),
            "force_std_n": _maybe("1-sigma uncertainty of F_c (null: none)", "N"),
        },
    ),
    TOPIC_EVENTS: {
        "title": "beaksense.ContactEvent",
        "type": "object",
        "description": "one contact, from impact to release (SI units, null where none; "
        "docs/log-format.md)",
        "properties": {
            "impact_time_s": _number("time of the detected impact", "s"),
            "impact_index": _typed("integer", "sample index of the impact"),
            "estimate_time_s": _maybe("time of the settled estimate (null: none)", "s"),
            "estimate_index": _typed("integer", "its sample index (null: none)", True),
            "contact_point_m": _maybe("settled contact point (null: none)", "m"),
            "force_n": _maybe("settled contact force (null: none)", "N"),
            "valid": _typed("boolean", "whether the event has a valid estimate"),
            "release_time_s": _maybe("time of the release (null: open at the end)", "s"),
            "release_index": _typed("integer", "its sample index (null: open)", True),
            "n_valid_estimates": _typed("integer", "valid estimates during the contact"),
            "reason": _typed("string", "ok, or why there is no valid estimate"),
            "contact_point_std_m": _maybe("1-sigma uncertainty of x_c (null: none)", "m"),
            "force_std_n": _maybe("1-sigma uncertainty of F_c (null: none)", "N"),
            "contact_frequency_rad_s": _maybe("measured contact frequency (null: none)", "rad/s"),
            "frequency_points_m": {
                "type": ["array", "null"],
                "items": _maybe("a contact point with that frequency", "m"),
                "description": "contact points whose first mode has that frequency [m]",
            },
            "frequency_consistent": _typed(
                "boolean", "the frequency agrees with x_c (null: unchecked)", True
            ),
            "object_compliance_m_per_n": _maybe("the object's compliance (null: none)", "m/N"),
            "object_compliance_std_m_per_n": _maybe(
                "1-sigma uncertainty of the compliance (null: none)", "m/N"
            ),
        },
        "required": ["impact_time_s", "valid"],
    },
    TOPIC_FORCE_ARROW: SCENE_UPDATE_SCHEMA,
    TOPIC_TF: FRAME_TRANSFORMS_SCHEMA,
    TOPIC_TF_STATIC: FRAME_TRANSFORMS_SCHEMA,
}


def _finite(v: Any) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _clean(v: Any) -> Any:
    """A JSON value with each non-finite float (also in a list) as ``None``."""
    if isinstance(v, float):
        return _finite(v)
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    return v


class FoxgloveSink:
    """Serve samples, filtered signals, phase, estimates and events to Foxglove clients.

    Parameters
    ----------
    port : int
        TCP port of the WebSocket server (0: any free port, see :attr:`port`).
    host : str
        Address to bind (``"0.0.0.0"`` to serve other machines).
    name : str
        Server name shown by clients.
    phase_every_s : float
        Also repeat the phase at this host-time interval, for clients that join late [s].
    clock : callable
        Host time [s] (``time.time``), for the log times.
    backlog : int
        Messages buffered per client before the oldest are dropped (a slow client).
    linger_s : float
        At :meth:`close`, keep serving this long so that clients get the last event [s].
    cfg : SensorConfig, optional
        For the gauge and tip frames of ``/tf_static`` when the pipeline does not tell its
        own (the pipeline's configuration comes first).

    Raises
    ------
    UsageError
        The SDK is not installed, or the port cannot be bound (naming it).
    """

    def __init__(
        self,
        port: int = DEFAULT_PORT,
        host: str = "127.0.0.1",
        name: str = "beaksense",
        phase_every_s: float = 1.0,
        clock: Callable[[], float] = time.time,
        backlog: int = 4096,
        linger_s: float = 0.5,
        cfg: Any = None,
    ) -> None:
        try:
            import foxglove
        except ImportError:
            raise UsageError(
                "--foxglove needs the foxglove SDK: pip install 'beaksense[foxglove]'"
            ) from None
        if not 0 <= int(port) <= 65535:
            raise UsageError(f"--foxglove: port {port} is not in 0..65535")

        try:  # the user's port, bound first: a busy port fails before anything starts
            sock = listening_socket(host, int(port))
        except OSError as exc:
            raise UsageError(
                f"--foxglove: cannot serve on {host}:{port} ({type(exc).__name__}: {exc})"
            ) from None
        self.context = foxglove.Context()
        try:  # the SDK's server, on a loopback port behind the front
            self.server = foxglove.start_server(
                name=name,
                host="127.0.0.1",
                port=0,
                context=self.context,
                message_backlog_size=backlog,
            )
        except Exception as exc:  # the SDK raises its own error types
            sock.close()
            raise UsageError(
                f"--foxglove: cannot start the Foxglove server ({type(exc).__name__}: {exc})"
            ) from None
        self.front = SubprotocolFront(sock, int(self.server.port))
        self.channels = {
            topic: foxglove.Channel(topic, schema=schema, context=self.context)
            for topic, schema in SCHEMAS.items()
        }
        self.host = host
        self.clock = clock
        self.phase_every_s = phase_every_s
        self.linger_s = linger_s
        self._phase = -1
        self._phase_sent = -math.inf
        self._arrow_shown = False
        self._static_sent = -math.inf
        self.cfg = cfg
        self.sent = dict.fromkeys(SCHEMAS, 0)
        self.closed = False

    @property
    def port(self) -> int:
        """The port the server listens on (the front's)."""
        return self.front.port

    @property
    def all_interfaces(self) -> bool:
        """Whether the server listens on every interface (host ``0.0.0.0`` or ``::``)."""
        return self.host in ("0.0.0.0", "::", "")

    @property
    def url(self) -> str:
        """The address to open in Foxglove on this machine (the loopback address when the
        server listens on every interface)."""
        host = self.host
        if self.all_interfaces:
            host = "::1" if host == "::" else "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        return f"ws://{host}:{self.port}"

    def _log(self, topic: str, msg: dict[str, Any], now: float) -> None:
        self.channels[topic].log(msg, log_time=int(now * 1e9))
        self.sent[topic] += 1

    def _log_frames(self, theta_m: float | None, out: Any, now: float) -> None:
        """``/tf`` for the sample (a finite θm) and, on its cadence, ``/tf_static``."""
        ns = int(now * 1e9)
        if now - self._static_sent >= self.phase_every_s:
            self._static_sent = now
            cfg = getattr(out, "cfg", None) or self.cfg
            static = [_frame_transform(tr, ns) for tr in _frames.static_transforms(cfg)]
            self._log(TOPIC_TF_STATIC, {"transforms": static}, now)
        if theta_m is not None:
            moving = _frame_transform(_frames.opening_transform(theta_m), ns)
            self._log(TOPIC_TF, {"transforms": [moving]}, now)

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        """Publish the sample, the filtered signals, the frames, the phase (on change), an
        estimate and its force arrow (or the arrow's deletion when the estimates stop)."""
        now = self.clock()
        t = float(sample[0])
        log = self._log
        log(
            TOPIC_SAMPLES,
            {
                "t": t,
                "gamma1": _finite(sample[1]),
                "gamma2": _finite(sample[2]),
                "theta_m": _finite(sample[3]),
                "theta_l": _finite(sample[4]),
            },
            now,
        )
        log(
            TOPIC_FILTERED,
            {
                "t": t,
                "gamma1_filtered_nm": _finite(out.gamma1_filtered_nm),
                "gamma2_filtered_nm": _finite(out.gamma2_filtered_nm),
                "theta_u_filtered_rad": _finite(out.theta_u_filtered_rad),
                "residue_nm": _finite(out.residue_nm),
                "threshold_nm": _finite(out.detection_threshold_nm),
            },
            now,
        )
        self._log_frames(_finite(sample[3]), out, now)
        phase = int(out.phase)
        if phase != self._phase or now - self._phase_sent >= self.phase_every_s:
            self._phase, self._phase_sent = phase, now
            label = _PHASE_LABELS[phase] if 0 <= phase < len(_PHASE_LABELS) else str(phase)
            log(TOPIC_PHASE, {"t": t, "phase": phase, "label": label, "data": phase}, now)
        if int(out.reason) == 0:  # a valid estimate
            log(
                TOPIC_ESTIMATE,
                {
                    "t": t,
                    "contact_point_m": float(out.contact_point_m),
                    "contact_point_std_m": _finite(out.contact_point_std_m),
                    "force_n": float(out.force_n),
                    "force_std_n": _finite(out.force_std_n),
                },
                now,
            )
            update = force_arrow_update(out.contact_point_m, out.force_n, int(now * 1e9))
            log(TOPIC_FORCE_ARROW, update, now)
            self._arrow_shown = bool(update["entities"])
        elif self._arrow_shown:  # the estimates stopped: the arrow goes
            self._arrow_shown = False
            log(TOPIC_FORCE_ARROW, force_arrow_update(ns=int(now * 1e9)), now)

    def on_event(self, event: Any) -> None:
        """Publish a contact event (its JSON object)."""
        doc = event.to_json() if hasattr(event, "to_json") else dict(event)
        clean = {k: _clean(v) for k, v in doc.items()}
        self._log(TOPIC_EVENTS, clean, self.clock())

    def close(self) -> None:
        """Stop the server, after ``linger_s`` so that clients get the last messages."""
        if not self.closed:
            self.closed = True
            if self.linger_s > 0:
                time.sleep(self.linger_s)
            self.server.stop()  # closes the connections, through the front
            self.front.stop()


class ReplayPacer:
    """A sink that sleeps so that samples pass at ``speed`` times their own pace.

    Put it first among the sinks of a sample-by-sample run (``estimate --replay``): the
    sinks after it then see the recording as if it were live.
    """

    def __init__(self, speed: float = 1.0, sleep: Callable[[float], None] = time.sleep) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise UsageError(f"--replay: speed {speed} must be a finite number > 0")
        self.speed = speed
        self.sleep = sleep
        self._start: tuple[float, float] | None = None

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        t = float(sample[0])
        now = time.monotonic()
        if self._start is None:
            self._start = (now, t)
            return
        wall0, t0 = self._start
        delay = wall0 + (t - t0) / self.speed - now
        if delay > 0:
            self.sleep(delay)

    def on_event(self, event: Any) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""
