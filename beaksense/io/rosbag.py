"""rosbag2 directories (sqlite3 or MCAP storage) as recordings, read with ``rosbags``.

A rosbag2 directory holds ``metadata.yaml`` and one or more storage files (``*.db3`` or
``*.mcap``). The samples are the ``beaksense_msgs/msg/Sample`` messages on
``/beaksense/samples`` (the topic a beaksense ROS node publishes, and the one of
``docs/formats.md``; ``topic`` chooses another or a namespace, and a bag whose only samples
topic is namespaced, ``/robot1/beaksense/samples``, is read from it with a warning: the
rule of :mod:`beaksense.io.topics`), in time order: ``t``, ``gamma1``, ``gamma2``, ``theta_m``,
``theta_l``, SI units. The message types are taken from the definitions stored in the bag
(rosbag2 ≥ Iron stores them for both storages; older bags, and bags whose stored
definition is empty with the encoding ``unknown`` or empty, fall back to the definitions of
``ros2/beaksense_msgs``). Other topics are ignored. Needs the ``rosbags`` package (extra
``[ros]``).

Errors are :class:`~beaksense.errors.LogFormatError` naming the directory and the message.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import sqlite3
from collections.abc import Generator, Iterator
from pathlib import Path
from typing import Any

from beaksense.errors import LogFormatError
from beaksense.io.mcap_io import SAMPLE_DEF, checked_sample, iter_mcap_samples, mcap_summary
from beaksense.io.topics import resolve_samples_topic
from beaksense.recording import Recording

TOPIC_SAMPLES = "/beaksense/samples"
SAMPLE_TYPE = "beaksense_msgs/msg/Sample"


def is_rosbag2(path: str | Path) -> bool:
    """Whether ``path`` is a rosbag2 directory (a directory with ``metadata.yaml``)."""
    p = Path(path)
    return p.is_dir() and (p / "metadata.yaml").is_file()


def _rosbags() -> Any:
    try:
        import rosbags.rosbag2 as rb
    except ImportError:
        raise LogFormatError(
            "reading rosbag2 directories needs the 'rosbags' package: pip install 'beaksense[ros]'"
        ) from None
    return rb


def _typestore(path: Path, conns: list[Any]) -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    for conn in conns:
        msgdef = getattr(conn, "msgdef", None)
        text = getattr(msgdef, "data", "") if msgdef is not None else ""
        fmt = str(getattr(msgdef, "format", ""))
        try:
            if text and "IDL" in fmt:
                from rosbags.typesys import get_types_from_idl

                store.register(get_types_from_idl(text))
            else:
                store.register(get_types_from_msg(text or SAMPLE_DEF, conn.msgtype))
        except Exception as exc:  # rosbags raises its own parse errors
            raise LogFormatError(
                f"{path}: the stored definition of {conn.msgtype} is not readable "
                f"({type(exc).__name__}: {exc})"
            ) from None
    return store


def _rosbags_rows(
    p: Path, rb: Any, topic: str | None, chosen: list[str]
) -> Generator[tuple[Any, Any], None, None]:
    """(decode, payload) per sample message, read with ``rosbags``: ``decode(payload)`` is
    the row (t, Γ1, Γ2, θm, θl); the samples topic (:mod:`beaksense.io.topics`, from
    ``topic``) is appended to ``chosen``. A bag whose stored definitions
    ``rosbags`` cannot open (an encoding ``unknown`` or empty, what rosbag2 stores when it
    did not find the definition) is read with the shipped definition instead."""

    reader = rb.Reader(p)
    try:
        reader.open()
    except KeyError:  # rosbags maps the definition's encoding: 'unknown' or '' is missing
        yield from _rows_without_definitions(p, topic, chosen)
        return
    try:
        name = resolve_samples_topic(p, (c.topic for c in reader.connections), topic)
        chosen.append(name)
        conns = [c for c in reader.connections if c.topic == name]
        wrong = [c.msgtype for c in conns if c.msgtype != SAMPLE_TYPE]
        if wrong:
            raise LogFormatError(f"{p}: {name} carries {wrong[0]}, not {SAMPLE_TYPE}")
        store = _typestore(p, conns)
        decode = _decoder(store)
        for _conn, _stamp, raw in reader.messages(connections=conns):
            yield decode, raw
    finally:
        reader.close()


def _decoder(store: Any) -> Any:
    def decode(raw: bytes) -> tuple[float, ...]:
        m = store.deserialize_cdr(raw, SAMPLE_TYPE)
        return (float(m.t), float(m.gamma1), float(m.gamma2), float(m.theta_m), float(m.theta_l))

    return decode


def _row(row: tuple[float, ...]) -> tuple[float, ...]:
    return row


def _storage_files(p: Path, suffix: str) -> list[Path]:
    """A bag's storage files of one kind, in split order (``NAME_0``, ``NAME_1``, …)."""

    def split_index(f: Path) -> tuple[int, str]:
        tail = f.stem.rpartition("_")[2]
        return (int(tail) if tail.isdigit() else -1, f.name)

    return sorted(p.glob(f"*{suffix}"), key=split_index)


def _sqlite(f: Path) -> Any:

    return contextlib.closing(sqlite3.connect(f"{f.resolve().as_uri()}?mode=ro", uri=True))


def _rows_without_definitions(
    p: Path, topic: str | None, chosen: list[str]
) -> Iterator[tuple[Any, Any]]:
    """The samples of a bag without usable stored definitions: its ``*.mcap`` files by
    beaksense's MCAP reader, its ``*.db3`` files by SQLite, with the shipped
    ``beaksense_msgs/msg/Sample`` definition."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    mcaps = _storage_files(p, ".mcap")
    if mcaps:
        names = {name for f in mcaps for name, _, _ in mcap_summary(f)}
        name = resolve_samples_topic(p, names, topic)
        chosen.append(name)
        for f in mcaps:
            for row in iter_mcap_samples(f, topic=name):
                yield _row, row
        return
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(SAMPLE_DEF, SAMPLE_TYPE))
    decode = _decoder(store)
    dbs = _storage_files(p, ".db3")
    names = set()
    for f in dbs:
        with _sqlite(f) as db:
            names |= {n for (n,) in db.execute("SELECT name FROM topics").fetchall()}
    name = resolve_samples_topic(p, names, topic)
    chosen.append(name)
    for f in dbs:
        with _sqlite(f) as db:
            topics = db.execute("SELECT id, type FROM topics WHERE name = ?", (name,))
            for tid, msgtype in topics.fetchall():
                if msgtype != SAMPLE_TYPE:
                    raise LogFormatError(f"{p}: {name} carries {msgtype}, not {SAMPLE_TYPE}")
                rows = db.execute(
                    "SELECT data FROM messages WHERE topic_id = ? ORDER BY timestamp, id", (tid,)
                )
                for (raw,) in rows:
                    yield decode, raw


def iter_rosbag_samples(
    path: str | Path, topic: str | None = None
) -> Iterator[tuple[float, float, float, float, float]]:
    """Yield (t [s], Γ1 [N·m], Γ2 [N·m], θm [rad], θl [rad]) per sample message, streaming.

    Parameters
    ----------
    path : path
        The rosbag2 directory.
    topic : str, optional
        The samples topic or its namespace (``/robot1``); default ``/beaksense/samples``,
        else the bag's only topic ending in it (:mod:`beaksense.io.topics`).

    Raises
    ------
    LogFormatError
        Not a rosbag2 directory, unreadable, no samples topic (or several candidates, named),
        a message of another type or a time that does not increase.
    """
    p = Path(path)
    if not p.exists():
        raise LogFormatError(f"{p}: no such recording")
    if not is_rosbag2(p):
        raise LogFormatError(f"{p}: not a rosbag2 directory (no metadata.yaml)")

    rb = _rosbags()
    index = 0
    last_t = -math.inf
    chosen: list[str] = []
    rows = _rosbags_rows(p, rb, topic, chosen)
    try:
        for decode, payload in rows:
            try:
                row = decode(payload)
            except Exception as exc:
                raise LogFormatError(
                    f"{p}: message {index} on {chosen[-1]} does not decode as "
                    f"{SAMPLE_TYPE} ({type(exc).__name__}: {exc})"
                ) from None
            checked_sample(p, index, row, last_t)
            last_t = row[0]
            index += 1
            yield row  # type: ignore[misc]
    except LogFormatError:
        raise
    except GeneratorExit:
        raise
    except Exception as exc:  # rosbags raises ReaderError, YAML and sqlite errors
        raise LogFormatError(
            f"{p}: not a readable rosbag2 directory ({type(exc).__name__}: {exc})"
        ) from None
    finally:
        rows.close()
    if index == 0:
        raise LogFormatError(f"{p}: no messages on {chosen[-1] if chosen else TOPIC_SAMPLES}")


def iter_rosbag_blocks(
    path: str | Path, block_rows: int = 65_536, topic: str | None = None
) -> Iterator[Recording]:
    """The samples in blocks of ``block_rows`` as :class:`Recording` objects (``topic``: as
    for :func:`iter_rosbag_samples`)."""
    it = iter_rosbag_samples(path, topic)
    while True:
        rows = list(itertools.islice(it, block_rows))
        if not rows:
            return
        t, g1, g2, th_m, th_l = zip(*rows, strict=True)
        yield Recording.from_arrays(t, g1, g2, th_m, th_l, source=str(path))


def read_rosbag(path: str | Path, topic: str | None = None) -> Recording:
    """The whole bag's samples as one :class:`Recording` (``topic``: as for
    :func:`iter_rosbag_samples`)."""
    rows = list(iter_rosbag_samples(path, topic))
    t, g1, g2, th_m, th_l = zip(*rows, strict=True)
    return Recording.from_arrays(t, g1, g2, th_m, th_l, source=str(path))


def rosbag_topics(path: str | Path) -> list[tuple[str, str, int]]:
    """(topic, message type, message count) per topic of a rosbag2 directory, by topic name.

    From the bag's metadata (``rosbags``); a bag whose stored definitions ``rosbags``
    cannot open is counted from its storage files (SQLite queries, the MCAP summaries).

    Raises
    ------
    LogFormatError
        Not a rosbag2 directory, or unreadable.
    """
    p = Path(path)
    if not is_rosbag2(p):
        raise LogFormatError(f"{p}: not a rosbag2 directory (no metadata.yaml)")
    rb = _rosbags()
    counts: dict[tuple[str, str], int] = {}
    try:
        reader = rb.Reader(p)
        try:
            reader.open()
        except KeyError:  # definitions rosbags cannot map: count the storage files
            for key, n in _storage_counts(p):
                counts[key] = counts.get(key, 0) + n
        else:
            try:
                for c in reader.connections:
                    key = (c.topic, c.msgtype)
                    counts[key] = counts.get(key, 0) + int(c.msgcount)
            finally:
                reader.close()
    except LogFormatError:
        raise
    except Exception as exc:  # rosbags raises ReaderError, YAML and sqlite errors
        raise LogFormatError(
            f"{p}: not a readable rosbag2 directory ({type(exc).__name__}: {exc})"
        ) from None
    return [(topic, kind, n) for (topic, kind), n in sorted(counts.items())]


def _storage_counts(p: Path) -> Iterator[tuple[tuple[str, str], int]]:

    for f in _storage_files(p, ".mcap"):
        for topic, kind, n in mcap_summary(f):
            yield (topic, kind), n
    for f in _storage_files(p, ".db3"):
        with _sqlite(f) as db:
            rows = db.execute(
                "SELECT t.name, t.type, COUNT(m.id) FROM topics t "
                "LEFT JOIN messages m ON m.topic_id = t.id GROUP BY t.id"
            )
            for topic, kind, n in rows.fetchall():
                yield (topic, kind), int(n)
