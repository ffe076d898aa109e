"""Reading the samples of an MCAP recording: their decoding (fast for beaksense's own
types), the pairing of extras with their sample by ``header.stamp``, the samples topic, and
:func:`read_mcap`, :func:`iter_mcap_samples`, :func:`iter_mcap_blocks`.

The records come from :func:`beaksense.io.mcap_records.iter_records` (chunk by chunk, every
CRC verified, memory bounded by one chunk). A file cut short (a killed live recording)
gives the samples of its complete chunks with one warning.
"""

from __future__ import annotations

import itertools
import json
import math
import struct
import warnings
from collections import deque
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from beaksense.errors import BeaksenseWarning, LogFormatError
from beaksense.io.mcap_records import (
    CutShort,
    RawMessage,
    beaksense_metadata_of,
    counted_summary,
    iter_records,
    summary_topics,
)
from beaksense.io.mcap_schema import (
    CDR_LE,
    EXTRAS_DEF,
    MAX_CHUNK_BYTES,
    SAMPLE_DEF,
    TOPIC_EXTRAS,
    TOPIC_SAMPLES,
)
from beaksense.io.topics import resolve_samples_topic, sibling_topic
from beaksense.recording import Recording

_F5 = struct.Struct("<5d")
_U32 = struct.Struct("<I")


def _values_offset(data: bytes) -> int:
    """Offset of the first value after a std_msgs/Header in a little-endian CDR payload."""
    if bytes(data[:4]) != CDR_LE:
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

    p = Path(path)
    if not p.is_file():
        return TOPIC_SAMPLES if topic is None else topic  # iter_records names the problem
    try:
        names = summary_topics(p)
    except Exception:  # crafted or cut summaries raise many types
        names = None
    if names is None:
        if topic is None:
            return TOPIC_SAMPLES
        names = [name for name, _, _ in counted_summary(p)]
    return resolve_samples_topic(p, names, topic)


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

    from mcap_ros2.decoder import DecoderFactory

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
            for entry in pending:
                if entry[2] is None and entry[0] == key:
                    entry[2] = values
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
        elif with_extras and (meta := beaksense_metadata_of(record)) is not None:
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
        t, g1, g2, th_m, th_l = zip(*rows, strict=True)
        yield Recording.from_arrays(t, g1, g2, th_m, th_l, extras=ex, source=str(p))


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
    t, g1, g2, th_m, th_l = zip(*rows, strict=True)
    ex = {}
    if names:
        nan = [math.nan] * len(names)
        ecols = list(zip(*(nan if e is None else e for e in extra_rows), strict=True))
        ex = {name: list(ecols[i]) for i, name in enumerate(names)}
    return Recording.from_arrays(t, g1, g2, th_m, th_l, extras=ex, source=str(p))
