"""MCAP conventions of swingloop: channels, schemas, metadata, reading and recovery.

One channel per key expression, JSON messages with ``jsonschema`` schemas generated from
``swingloop/bus/messages.py``; ``log_time`` is the receive time, ``publish_time`` the sender's
stamp.
Payloads that fail strict decoding are kept too, on ``<key>#rejected`` channels without a
schema, so nothing received is ever lost.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any, NamedTuple

from swingloop.bus.messages import (
    COMMAND_TYPES,
    Event,
    Measurement,
    Message,
    Phasors,
    PlantState,
    Timing,
    json_schema,
)

PROFILE = "swingloop"
META_RUN = "swingloop.run"  # scenario, parameters, command line, versions
META_STATS = "swingloop.recorder"  # per-channel counts, gaps, rejects (written at the end)
REJECTED_SUFFIX = "#rejected"

SUFFIX_TYPES: dict[str, type[Message]] = {
    "plant/measurement": Measurement, "plant/state": PlantState, "events": Event,
    "plant/timing": Timing, "plant/phasors": Phasors,
    **{f"{dev}/command": cls for dev, cls in COMMAND_TYPES.items()},  # the device table's
    **{f"{dev}/measurement": Measurement for dev in COMMAND_TYPES},  # impaired uplinks
}



def message_type(topic: str) -> type[Message] | None:
    """The message type a key carries (by its suffix under the run namespace)."""
    parts = topic.split("/", 2)
    if len(parts) < 3:
        return None
    return SUFFIX_TYPES.get(parts[2])


def schema_bytes(cls: type[Message]) -> bytes:
    return json.dumps(json_schema(cls)).encode()


def versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("swingloop", "eclipse-zenoh", "mcap", "msgspec", "numpy", "scipy",
                "rerun-sdk"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


class Recorded(NamedTuple):
    topic: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes
    schema_name: str | None
    schema: bytes | None


def iter_records(path: str | Path, *, sort: bool = False) -> Iterator[Recorded]:
    """Every message of a finished MCAP file, in file order (the recorder writes in receive
    order, so that is log-time order for its files); ``sort`` forces log-time order."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, msg in reader.iter_messages(log_time_order=sort):
            yield Recorded(channel.topic, msg.log_time, msg.publish_time, msg.sequence,
                           bytes(msg.data), schema.name if schema else None,
                           bytes(schema.data) if schema else None)


def iter_raw(path: str | Path) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log_time, data) of every message in file order: a fast path for conversion.

    Walks the chunks itself (zstd or lz4 or none) and slices message records out with
    ``struct``, instead of building a record object per message as ``make_reader`` does
    (about 13 us a message). Falls back to :func:`iter_records` for unchunked files.
    """
    import struct

    from mcap.records import Channel, Chunk
    from mcap.stream_reader import StreamReader

    head = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish
    topics: dict[int, str] = {}
    saw_chunk = False
    with open(path, "rb") as f:
        for rec in StreamReader(f, emit_chunks=True).records:
            if isinstance(rec, Channel):
                topics[rec.id] = rec.topic
            elif isinstance(rec, Chunk):
                saw_chunk = True
                buf = _decompress(rec)
                pos, end = 0, len(buf)
                while pos < end:
                    op = buf[pos]
                    length = int.from_bytes(buf[pos + 1:pos + 9], "little")
                    if op == 0x05:
                        _, _, cid, _, log_time, _ = head.unpack_from(buf, pos)
                        yield topics[cid], log_time, buf[pos + 31:pos + 9 + length]
                    elif op == 0x04:  # a channel inside the chunk
                        cid = int.from_bytes(buf[pos + 9:pos + 11], "little")
                        tlen = int.from_bytes(buf[pos + 13:pos + 17], "little")
                        topics[cid] = buf[pos + 17:pos + 17 + tlen].decode()
                    pos += 9 + length
    if not saw_chunk:
        for r in iter_records(path):
            yield r.topic, r.log_time, r.data


def _decompress(chunk: Any) -> bytes:
    if chunk.compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(chunk.data,
                                                       max_output_size=chunk.uncompressed_size)
    if chunk.compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(chunk.data)
    return bytes(chunk.data)


def read_metadata(path: str | Path) -> dict[str, dict[str, Any]]:
    """{record name: {key: JSON-decoded value}} of a finished MCAP file."""
    from mcap.reader import make_reader

    out: dict[str, dict[str, Any]] = {}
    with open(path, "rb") as f:
        for m in make_reader(f).iter_metadata():
            out[m.name] = {k: _loads(v) for k, v in m.metadata.items()}
    return out


def _loads(v: str) -> Any:
    try:
        return json.loads(v)
    except ValueError:
        return v


class RecoverResult(NamedTuple):
    messages: int
    channels: int
    first_log_ns: int | None
    last_log_ns: int | None
    truncated: bool  # the input ended inside a record (a killed writer)
    metadata: int


def recover(src: str | Path, dst: str | Path) -> RecoverResult:
    """Rewrite every complete record of a (possibly truncated) MCAP into a valid file."""
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    n = meta = 0
    first = last = None
    truncated = False
    schema_ids: dict[int, int] = {}
    chan_ids: dict[int, int] = {}
    with open(src, "rb") as fin, open(dst, "wb") as fout:
        w = Writer(fout, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
        w.start(profile=PROFILE, library="swingloop recover")
        try:
            for rec in StreamReader(fin, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Schema):
                    schema_ids[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel):
                    chan_ids[rec.id] = w.register_channel(
                        rec.topic, rec.message_encoding, schema_ids.get(rec.schema_id, 0),
                        rec.metadata)
                elif isinstance(rec, Message) and rec.channel_id in chan_ids:
                    w.add_message(chan_ids[rec.channel_id], rec.log_time, rec.data,
                                  rec.publish_time, rec.sequence)
                    n += 1
                    first = rec.log_time if first is None else min(first, rec.log_time)
                    last = rec.log_time if last is None else max(last, rec.log_time)
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, rec.metadata)
                    meta += 1
        except Exception:  # the cut: a truncated record or chunk
            truncated = True
        w.finish()
    return RecoverResult(n, len(chan_ids), first, last, truncated, meta)


class PackedChunkIndexes:
    """The writer's chunk indexes, each kept as its encoded record (77 bytes plus 10 per
    channel in the chunk: about 130 in a run) in one buffer instead of a Python object with
    a dict (about 700 bytes): an hour's recording
    flushed every 0.2 s has 18,000 chunks. The writer appends ChunkIndex records and, at
    the end, iterates and calls ``write(builder)`` on each: both are served here, and the
    summary section comes out byte for byte the same (tests/test_recordings.py)."""

    class _Raw:
        __slots__ = ("data",)

        def __init__(self, data: memoryview) -> None:
            self.data = data

        def write(self, stream: Any) -> None:
            stream.write(self.data)

    def __init__(self) -> None:
        self._buf = bytearray()
        self._ends: list[int] = []

    def append(self, index: Any) -> None:
        from mcap.data_stream import RecordBuilder

        rb = RecordBuilder()
        index.write(rb)
        self._buf += rb.end()
        self._ends.append(len(self._buf))

    def __len__(self) -> int:
        return len(self._ends)

    @property
    def nbytes(self) -> int:
        return len(self._buf)

    def __iter__(self) -> Iterator[Any]:
        view, start = memoryview(bytes(self._buf)), 0
        for end in self._ends:
            yield self._Raw(view[start:end])
            start = end


def chunk_indexes(w: Any) -> PackedChunkIndexes | None:
    """The packed chunk indexes of a writer from :func:`open_writer` (None if plain)."""
    got = getattr(w, "_Writer__chunk_indices", None)
    return got if isinstance(got, PackedChunkIndexes) else None


def open_writer(f: IO[bytes], chunk_size: int = 64 * 1024, *, packed: bool = True) -> Any:
    """An MCAP writer, zstd chunks; ``packed``: its chunk indexes in
    :class:`PackedChunkIndexes` (the recorder's memory stays small over hours)."""
    from mcap.writer import CompressionType, Writer

    w = Writer(f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    if packed:
        attr = "_Writer__chunk_indices"
        if isinstance(getattr(w, attr, None), list):
            setattr(w, attr, PackedChunkIndexes())
        else:  # another mcap release: record anyway, with its own (larger) indexes
            print("recorder: this mcap release keeps its chunk indexes elsewhere; recording "
                  "with its own (about 700 bytes a flush instead of about 130)",
                  file=sys.stderr)
    w.start(profile=PROFILE, library="swingloop recorder")
    return w
