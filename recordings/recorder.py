"""The recorder: every key of a run namespace into one MCAP file.

zstd chunks (one per flush, at most :data:`CHUNK_SIZE`) and a flush every ``flush_every``
seconds bound what a SIGKILL can lose (``swingloop recover`` rewrites the rest); SIGINT,
SIGTERM and the plant's end of run close the file properly. Its memory is fixed but for
the file's chunk index, which the MCAP format writes at the end: one entry per chunk, kept
packed (about 130 bytes: 2.3 MB an hour at 5 chunks a second). It counts, per channel,
messages, sequence gaps, duplicates and rejected payloads, and writes those counts into the
file when it finishes.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from recordings.mcapio import (
    META_RUN,
    META_STATS,
    REJECTED_SUFFIX,
    chunk_indexes,
    message_type,
    open_writer,
    schema_bytes,
    versions,
)
from swingloop.bus.errors import SwingloopError
from swingloop.bus.keys import Keys
from swingloop.bus.memory import EARLY, MemoryProbe
from swingloop.bus.messages import Event, MessageError, decode
from swingloop.bus.rt import safe_point

GONE = "plant gone (liveliness lost)"
# a chunk ends at every flush or at this many bytes: at 1 kHz a run writes a few MB/s of
# JSON, so 64 KiB chunks came at about 19 a second (19 chunk index entries held a second);
# 1 MiB leaves the flush to cut them, about 5 a second
CHUNK_SIZE = 1024 * 1024


@dataclass
class ChannelStats:
    messages: int = 0
    gaps: int = 0
    duplicates: int = 0
    rejected: Counter = field(default_factory=Counter)


class Recorder:
    """Thread-safe MCAP sink; feed it with :meth:`on_sample` from Zenoh callbacks."""

    def __init__(self, path: str | Path, run_id: str, *, metadata: dict[str, Any] | None = None,
                 chunk_size: int = CHUNK_SIZE) -> None:
        self.path = Path(path)
        self.keys = Keys(run_id)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._f = open(self.path, "wb")
            self._w = open_writer(self._f, chunk_size)
        except OSError as e:
            raise SwingloopError(f"cannot create the recording {self.path}: {e.strerror}"
                                 ) from None
        self._lock = threading.Lock()
        self._schemas: dict[type, int] = {}  # registered on a channel's first message
        self._channels: dict[str, int] = {}
        self._last_seq: dict[tuple[str, str], int] = {}
        self.stats: dict[str, ChannelStats] = {}
        self.ended = threading.Event()
        self.end_detail = ""
        self.closed = False
        self.failure: str | None = None  # why recording stopped early (a full disk, ...)
        self.t_sim = 0.0  # simulated time of the newest message received
        self.kept = (0, 0.0)  # (messages, simulated s) safely in the file at the last flush
        self.t_first: int | None = None
        self.t_last: int | None = None
        self.last_arrival = time.monotonic()
        self.n = 0  # messages taken, rejected ones too
        self.memory = MemoryProbe(early=4 * EARLY)  # a few messages per plant step
        self.memory.start()
        meta = {"run_id": run_id, "command_line": sys.argv, "versions": versions(),
                **(metadata or {})}
        self._w.add_metadata(META_RUN, {k: json.dumps(v) for k, v in meta.items()})

    def _channel(self, topic: str, cls: type | None) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            if cls is None:
                cid = self._w.register_channel(topic, "application/octet-stream", 0)
            else:
                sid = self._schemas.get(cls)
                if sid is None:  # a plant model's truth is its own type, named by its model
                    sid = self._schemas[cls] = self._w.register_schema(
                        f"swingloop.{cls.__name__}", "jsonschema", schema_bytes(cls))
                cid = self._w.register_channel(topic, "json", sid)
            self._channels[topic] = cid
        return cid

    def on_sample(self, topic: str, payload: bytes, recv_ns: int) -> None:
        self.last_arrival = time.monotonic()
        cls = message_type(topic)
        msg, reason = None, None
        if cls is not None:
            try:
                msg = decode(cls, payload)
            except MessageError as e:
                reason = e.reason
        with self._lock:  # Zenoh may call back on several threads: all state under the lock
            if self.closed:
                return
            st = self.stats.setdefault(topic, ChannelStats())
            self.n += 1
            if msg is None:
                if reason is not None:
                    st.rejected[reason] += 1
                self._write(topic + REJECTED_SUFFIX, None, recv_ns, payload, recv_ns, 0)
                return
            st.messages += 1
            src = getattr(msg, "source", "")
            last = self._last_seq.get((topic, src))
            if last is not None:
                if msg.seq <= last:
                    st.duplicates += 1
                elif msg.seq > last + 1:
                    st.gaps += msg.seq - last - 1
            if last is None or msg.seq > last:
                self._last_seq[(topic, src)] = msg.seq
            self.t_sim = max(self.t_sim, msg.t)
            if not self._write(topic, type(msg), recv_ns, payload, msg.wall_ns,
                               msg.seq & 0xFFFFFFFF):
                return
            self.t_first = recv_ns if self.t_first is None else self.t_first
            self.t_last = recv_ns
        if isinstance(msg, Event) and msg.source == "plant" and msg.kind == "end":
            self.end_detail = msg.detail
            self.ended.set()

    def _write(self, topic: str, cls: type | None, log_ns: int, payload: bytes, pub_ns: int,
               seq: int) -> bool:
        """Add one message (under the lock); a failing disk stops the recording, named."""
        try:
            self._w.add_message(self._channel(topic, cls), log_ns, payload, pub_ns, seq)
            return True
        except OSError as e:
            self._fail(e)
            return False

    def _fail(self, e: OSError) -> None:
        """Stop recording after a write error: say what, where and when; keep what is on
        disk (``swingloop recover`` rewrites it into a valid file)."""
        n, t = self.kept
        self.failure = (f"recording stopped at t = {t:.2f} s: {e.strerror} on {self.path} "
                        f"({n:,} messages kept; `swingloop recover {self.path}` saves them)")
        self.closed = True
        self.ended.set()
        try:
            self._f.close()
        except OSError:
            pass  # the buffered tail cannot reach the disk either

    def flush(self) -> None:
        with self._lock:
            if self.closed:
                return
            try:
                self._w.flush()
                self._f.flush()
            except OSError as e:
                self._fail(e)
                return
            self.kept = (sum(s.messages for s in self.stats.values()), self.t_sim)
            self.memory.count(self.n)  # marks where the chunk in progress is empty

    def summary(self) -> dict[str, Any]:
        with self._lock:
            return self._summary()

    def _summary(self) -> dict[str, Any]:
        chans = {t: {"messages": s.messages, "gaps": s.gaps, "duplicates": s.duplicates,
                     "rejected": dict(s.rejected)} for t, s in sorted(self.stats.items())}
        return {"node": "recorder", "file": str(self.path), "channels": chans,
                "messages": sum(s.messages for s in self.stats.values()),
                "gaps": sum(s.gaps for s in self.stats.values()),
                "rejected": sum(sum(s.rejected.values()) for s in self.stats.values()),
                "span_s": ((self.t_last - self.t_first) / 1e9
                           if self.t_first is not None and self.t_last is not None else 0.0),
                "end": self.end_detail, "error": self.failure,
                "memory": {**self.memory.summary(), **self._index()},
                "kept_messages": self.kept[0] if self.failure else None}

    def _index(self) -> dict[str, Any]:
        """The file's chunk index, the one thing the recorder holds that grows with the
        run: a chunk per flush, written into the summary section at the end."""
        ix = chunk_indexes(self._w)
        return ({"index_chunks": len(ix), "index_kb": ix.nbytes / 1e3} if ix is not None
                else {})

    def close(self) -> dict[str, Any]:
        """Write the counters and the summary section; the file is then complete."""
        with self._lock:
            if not self.closed:
                try:
                    self._w.flush()  # the end mark, like the early one, at a chunk's end
                    self._w.add_metadata(META_STATS, {k: json.dumps(v) for k, v in
                                                      self._summary().items()})
                    self._w.finish()
                    self._f.close()
                    self.closed = True
                except OSError as e:
                    self._fail(e)
            return self._summary()


def record(session: Any, path: str | Path, run_id: str, *, metadata: dict[str, Any] | None,
           flush_every: float = 0.2, grace: float = 0.3, max_drain: float = 20.0,
           stop: threading.Event | None = None, on_ready: Any = None) -> dict[str, Any]:
    """Record ``swingloop/<run_id>/**`` until the plant ends the run (then until the bus has
    been quiet for ``grace`` s, at most ``max_drain`` s), ``stop`` is set, or
    KeyboardInterrupt/SIGTERM."""
    rec = Recorder(path, run_id, metadata=metadata)
    stop = stop or threading.Event()
    sub = live = token = None
    try:
        sub = session.declare_subscriber(rec.keys.all, lambda s: rec.on_sample(
            str(s.key_expr), s.payload.to_bytes(), time.time_ns()))
        token = session.liveliness().declare_token(rec.keys.alive("recorder"))
        seen = threading.Event()

        def on_plant(sample: Any) -> None:  # a plant that vanishes (killed) ends the run
            import zenoh

            if sample.kind == zenoh.SampleKind.PUT:
                seen.set()
                if rec.end_detail == GONE:  # back (a session that lapsed under load and
                    rec.end_detail = ""     # reconnected): record on
                    rec.ended.clear()
            elif seen.is_set() and not rec.ended.is_set():
                rec.end_detail = GONE
                rec.ended.set()

        live = session.liveliness().declare_subscriber(rec.keys.alive("plant"), on_plant,
                                                       history=True)
        if on_ready:
            on_ready(rec)
        while not stop.is_set():
            if rec.ended.wait(flush_every):
                if rec.failure:
                    break
                # drain: keep going until nothing has arrived for `grace` s (bounded); the
                # plant's token lost while its messages still flow is a lapsed session, not
                # an end: recording goes on while they do, and when the token comes back
                gone = rec.end_detail == GONE
                hard = time.monotonic() + max_drain
                while not stop.is_set() and (gone or time.monotonic() < hard):
                    quiet = time.monotonic() - rec.last_arrival
                    if quiet >= grace or not rec.ended.is_set():
                        break
                    stop.wait(min(flush_every, grace - quiet))
                    rec.flush()
                if not rec.ended.is_set():
                    continue  # the plant is back
                break
            rec.flush()
            safe_point()  # between flushes (gc = "frozen" under --rt)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the file is still finished below
        rec.end_detail = "interrupted"
    finally:
        for obj in (sub, live, token):  # stop the callbacks before closing the file
            if obj is not None:
                try:
                    obj.undeclare()
                except Exception:  # noqa: BLE001 - already gone with a closing session
                    pass
        summary = rec.close()
    return summary
