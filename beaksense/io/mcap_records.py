"""The MCAP container, read record by record: chunks, CRCs, the ``beaksense`` metadata, the
summary.

Reading streams the file record by record and chunk by chunk: each chunk's declared
uncompressed size is checked against a cap (:data:`~beaksense.io.mcap_schema.MAX_CHUNK_BYTES`)
before it is decompressed, its decompressed size and its CRC-32 are verified, and the data
section's CRC is verified at its end; any mismatch is a
:class:`~beaksense.errors.LogFormatError` naming the chunk. A file cut short (a killed live
recording: no summary, a partial record at its end) gives the records of its complete
chunks. Memory stays bounded by one chunk whatever the file's length.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

from beaksense.errors import LogFormatError
from beaksense.io.mcap_schema import MAX_CHUNK_BYTES
from beaksense.io.provenance import provenance_from_metadata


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
    data: bytes | memoryview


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
                    kind: dict[int, Any] = {
                        _OP_SCHEMA: Schema,
                        _OP_CHANNEL: Channel,
                        _OP_METADATA: Metadata,
                    }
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


def beaksense_metadata_of(record: Any) -> dict[str, str] | None:
    """The ``beaksense`` metadata of a record (a dict), or ``None`` for any other record."""
    if type(record).__name__ == "Metadata" and record.name == "beaksense":
        return dict(record.metadata)
    return None


def mcap_metadata(path: str | Path) -> dict[str, str]:
    """The ``beaksense`` metadata record of an MCAP (``{}`` when it has none).

    Read from the start of the file (beaksense writes it before the first sample); a
    file cut short is read as far as it goes.
    """
    for record in iter_records(path, allow_cut=True):
        meta = beaksense_metadata_of(record)
        if meta is not None:
            return meta
        if isinstance(record, RawMessage):
            break
    return {}


def read_mcap_provenance(path: str | Path) -> Any:
    """The configuration and software version an MCAP records (a
    :class:`~beaksense.io.provenance.Provenance`), or ``None`` if it records none."""

    return provenance_from_metadata(mcap_metadata(path), str(path))


def read_mcap_config(path: str | Path) -> Any:
    """The sensor configuration an MCAP was written with, or ``None`` if it has none."""
    prov = read_mcap_provenance(path)
    return None if prov is None else prov.config


_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary start, summary offset start, CRC
_OP_SUMMARY_OFFSET = 0x0E


def summary_topics(p: Path) -> list[str] | None:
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
        return counted_summary(path)
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out = []
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        out.append((ch.topic, schema.name if schema else "?", int(counts.get(cid, 0))))
    return out


def counted_summary(path: str | Path) -> list[tuple[str, str, int]]:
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
