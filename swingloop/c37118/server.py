"""The PMU server: the plant's bus-M phasors as an IEEE C37.118.2 stream over TCP.

A node of its own on the bus: it reads ``plant/phasors`` (bus.messages.Phasors, which the
plant publishes only when asked, every ``--phasors-every`` frames) and serves any number of
PDCs (up to ``max_clients``): each data frame is sent as it arrives, from the thread that
receives it (no hand-off to another thread on the way), and one thread of the server's own
does everything else. Each connection starts with data off, as the standard has it; its
commands (data on/off, send header, send CFG-1/CFG-2) are honoured, and everything else is
refused and counted by reason: a wrong CRC, a malformed or oversize frame, a frame that is
not a command, another stream's IDCODE, an unknown or unsupported command (CFG-3, extended
frames). A PDC that stops reading is dropped once ``max_backlog`` bytes wait for it; the
plant never waits for a PDC.

Time: SOC/FRACSEC are the frame's instant: in realtime the wall-clock instant the plant's
schedule gives the frame (its deadline, ``Phasors.stamp_ns``: the period between frames is
exact, the plant's lateness shows in the latency), time quality 0xB (the host's clock); in
lockstep ``epoch_ns`` + its simulated time, time quality 0xF and STAT bit 13 (the
timestamps are not from a UTC-traceable clock). Frequency and ROCOF are estimated like a
PMU does, from the voltage angle's change between reported frames:
f_k = f_0 + wrap(theta_k - theta_(k-1)) / (2 pi T), ROCOF_k = (f_k - f_(k-1)) / T,
T the simulated time between the two frames (the first frame reports f_0 and 0; see
:class:`Estimator` for gaps and a zero voltage). STAT bit 11 (trigger, reason 1: magnitude
low) is set while the plant's fault is on.
"""

from __future__ import annotations

import math
import selectors
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from swingloop.bus.errors import SwingloopError
from swingloop.bus.messages import Phasors
from swingloop.bus.stats import Histogram
from swingloop.c37118.frames import (
    CFG1,
    CFG2,
    CMD_CFG1,
    CMD_CFG2,
    CMD_HEADER,
    CMD_OFF,
    CMD_ON,
    COMMAND,
    MIN_FRAME,
    QUALITY_HOST_CLOCK,
    QUALITY_NOT_RELIABLE,
    STAT_SYNC_ERROR,
    STAT_TRIGGER,
    SYNC,
    TRIGGER_MAGNITUDE_LOW,
    FrameError,
    Stream,
    decode_command,
    frame_size,
    parse,
    split_time,
)

MAX_COMMAND = 256  # bytes: a command frame is 18 (a PDC has no reason to send more)
MAX_INBOX = 64 * 1024  # unparsed bytes one PDC may leave before it is dropped
MAX_BACKLOG = 64 * 1024  # unsent bytes one PDC may leave before it is dropped (~1400 frames)
SNDBUF = 64 * 1024  # the kernel's send buffer per PDC (Linux doubles it)


@dataclass
class Client:
    sock: socket.socket
    addr: str
    inbox: bytearray = field(default_factory=bytearray)
    outbox: bytearray = field(default_factory=bytearray)
    sending: bool = False
    frames: int = 0  # data frames queued to it
    commands: Counter = field(default_factory=Counter)
    refused: Counter = field(default_factory=Counter)
    ended: str = ""  # why it was closed
    writing: bool = False  # its socket is watched for writing (the outbox has a backlog)
    failed: str = ""  # why it must be dropped (found by a push; the server's thread drops)

    def report(self) -> dict[str, Any]:
        return {"address": self.addr, "data_frames": self.frames,
                "commands": dict(self.commands), "refused": dict(self.refused),
                "ended": self.ended or "open"}


@dataclass
class Estimator:
    """Frequency and ROCOF from successive voltage angles (see the module's text), over the
    simulated time between the frames; restarted after a gap in the plant's sequence (the
    first frame after it reports the frequency of the last one and ROCOF 0), and holding
    its last values while the voltage is zero (a bolted fault at the bus: no angle)."""

    f0: float
    seq: int | None = None
    t: float = 0.0
    theta: float = 0.0
    freq: float = 0.0
    rocof: float = 0.0

    def update(self, seq: int, t: float, v: complex) -> tuple[float, float]:
        if v == 0:
            return self.freq if self.seq is not None else self.f0, 0.0
        theta = math.atan2(v.imag, v.real)
        if self.seq is None or seq != self.seq + 1 or t <= self.t:
            f, rocof = (self.freq if self.seq is not None else self.f0), 0.0
        else:
            dt = t - self.t
            f = self.f0 + math.remainder(theta - self.theta, 2 * math.pi) / (2 * math.pi * dt)
            rocof = (f - self.freq) / dt
        self.seq, self.t, self.theta, self.freq, self.rocof = seq, t, theta, f, rocof
        return f, rocof


class PmuServer:
    """One stream served to many PDCs. :meth:`on_phasors` takes the plant's messages (from
    any thread) and sends each data frame at once; the server's own thread accepts PDCs,
    reads and answers their commands, sends any backlog and drops the PDCs that fail. A
    context manager: leaving it closes every connection."""

    def __init__(self, stream: Stream, host: str, port: int, *, clock: str, epoch_ns: int,
                 header: str, max_clients: int = 8, max_backlog: int = MAX_BACKLOG) -> None:
        self.stream, self.clock, self.epoch_ns = stream, clock, epoch_ns
        self.header_text, self.max_clients, self.max_backlog = header, max_clients, max_backlog
        self.estimator = Estimator(stream.f_nominal)
        self.sel = selectors.DefaultSelector()
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        try:
            self.listener = socket.create_server((host, port), family=family, backlog=16)
        except OSError as e:
            raise SwingloopError(f"--c37118 {host}:{port}: cannot listen there "
                                 f"({e.strerror or e})") from None
        self.listener.setblocking(False)
        self.address = self.listener.getsockname()[:2]
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self.sel.register(self.listener, selectors.EVENT_READ, "listen")
        self.sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        self._stop = threading.Event()
        # the estimator and every client's state: Zenoh calls back on a thread of its own
        self._lock = threading.Lock()
        self.clients: list[Client] = []
        self.closed: list[Client] = []
        self.turned_away = 0  # connections over max_clients
        self.received = 0  # Phasors messages taken
        # the plant's wall clock when it took the frame (Phasors.wall_ns) to this node's
        # taking it in, and to its bytes taken by every PDC's socket (ns; one host's clock).
        # "sent" leaves out the frames no PDC had data on for and those some PDC's socket
        # could not take at once (they wait in its outbox: counted in ``backlogged``)
        self.latency = {"received": Histogram(), "sent": Histogram()}
        self.backlogged = 0
        self.first_stamp_ns: int | None = None
        self.last_stamp_ns: int | None = None
        self._thread = threading.Thread(target=self._serve, name="c37118", daemon=True)

    def __enter__(self) -> PmuServer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def wait_for_pdcs(self, n: int, timeout: float) -> bool:
        """Until ``n`` PDCs have data on (False: not within ``timeout`` s)."""
        deadline = time.monotonic() + timeout
        while sum(c.sending for c in list(self.clients)) < n:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    # -- the plant's side ------------------------------------------------------------------

    def stamp_ns(self, msg: Phasors) -> int:
        """The frame's instant (see the module's text)."""
        if self.clock == "realtime" and msg.stamp_ns:
            return msg.stamp_ns
        return self.epoch_ns + round(msg.t * 1e9)

    def on_phasors(self, msg: Phasors) -> None:
        """Encode one data frame and send it to every PDC with data on, from the calling
        (Zenoh's) thread: a non-blocking send; the lock it takes is held by the server's
        thread only while that changes a PDC's state, never while it reads or parses. What
        a PDC's socket does not take at once waits in its outbox, and the server's thread
        sends it when the socket can take more (or drops the PDC past ``max_backlog``).
        Under the lock, so frames go out in the order the estimator saw them, and after any
        frame the server's thread queued before."""
        v = complex(msg.v_re, msg.v_im)
        phasors = (v, complex(msg.ia_re, msg.ia_im), complex(msg.ib_re, msg.ib_im))
        realtime = self.clock == "realtime"
        stat = 0 if realtime else STAT_SYNC_ERROR
        if msg.fault:
            stat |= STAT_TRIGGER | TRIGGER_MAGNITUDE_LOW
        with self._lock:
            self.latency["received"].add(time.time_ns() - msg.wall_ns)
            stamp = self.stamp_ns(msg)
            freq, rocof = self.estimator.update(msg.seq, msg.t, v)
            self.received += 1
            if self.first_stamp_ns is None:
                self.first_stamp_ns = stamp
            self.last_stamp_ns = stamp
            soc, frac = split_time(stamp, QUALITY_HOST_CLOCK if realtime else
                                   QUALITY_NOT_RELIABLE)
            data = self.stream.data(soc, frac, stat, phasors, freq, rocof)
            wake = handed = queued = False
            for c in self.clients:
                if c.sending and not c.failed:
                    c.frames += 1
                    handed = True
                    self._append(c, data)
                    if not (c.writing or c.failed):
                        self._push(c)
                    queued |= bool(c.outbox)
                    wake |= bool(c.outbox) and not c.writing or bool(c.failed)
            if handed and not queued:
                self.latency["sent"].add(time.time_ns() - msg.wall_ns)
            elif handed:
                self.backlogged += 1
        if wake:  # a backlog to watch, or a PDC to drop: the server's thread does that
            try:
                self._wake_w.send(b"\0")
            except (BlockingIOError, OSError):
                pass  # a wake-up is already pending

    def _append(self, c: Client, data: bytes) -> None:
        """Queue a frame to a PDC (either thread, under the lock); a backlog past
        ``max_backlog`` marks it failed."""
        c.outbox += data
        if len(c.outbox) > self.max_backlog:
            c.failed = c.failed or f"not reading: {len(c.outbox)} bytes waited for it"

    def _push(self, c: Client) -> None:
        """Send what the socket takes now (either thread, under the lock; never touches the
        selector). A send error marks the PDC failed."""
        try:
            n = c.sock.send(c.outbox)
        except BlockingIOError:
            n = 0
        except OSError as e:
            c.failed = c.failed or f"send failed: {e.strerror or e}"
            return
        del c.outbox[:n]

    # -- the server's thread -----------------------------------------------------------------

    def _serve(self) -> None:
        # the lock is taken per event, and only where shared state changes: a PDC's inbox,
        # its refusals and its command counts are this thread's alone, so reading and
        # parsing (a misbehaving PDC's junk included) never holds up on_phasors
        while not self._stop.is_set():
            for key, mask in self.sel.select(timeout=0.2):
                if key.data == "listen":
                    with self._lock:
                        self._accept()
                elif key.data == "wake":
                    with self._lock:
                        self._drain_wake()
                else:
                    c: Client = key.data
                    if mask & selectors.EVENT_READ and c in self.clients:
                        self._read(c)
                    if mask & selectors.EVENT_WRITE and c in self.clients:
                        with self._lock:
                            self._send(c)
        with self._lock:
            for c in list(self.clients):
                self._drop(c, "server closed")

    def _accept(self) -> None:
        try:
            sock, addr = self.listener.accept()
        except (BlockingIOError, OSError):
            return
        if len(self.clients) >= self.max_clients:
            self.turned_away += 1
            sock.close()
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # a bounded kernel buffer: a PDC that stops reading shows in the backlog soon
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SNDBUF)
        c = Client(sock, f"{addr[0]}:{addr[1]}")
        self.clients.append(c)
        self.sel.register(sock, selectors.EVENT_READ, c)

    def _drain_wake(self) -> None:
        """Drop the PDCs marked failed; watch the sockets with a backlog for writing."""
        try:
            while self._wake_r.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass
        for c in list(self.clients):
            self._settle(c)

    def _settle(self, c: Client) -> None:
        """After a push: drop a failed PDC, or watch its socket for writing while its
        outbox holds anything (and stop once it is empty)."""
        if c.failed:
            self._drop(c, c.failed)
            return
        if bool(c.outbox) != c.writing:
            c.writing = bool(c.outbox)
            self.sel.modify(c.sock, selectors.EVENT_READ | (selectors.EVENT_WRITE
                                                            if c.writing else 0), c)

    def _queue(self, c: Client, data: bytes) -> None:
        self._append(c, data)
        self._send(c)

    def _send(self, c: Client) -> None:
        if not c.failed:
            self._push(c)
        self._settle(c)

    def _read(self, c: Client) -> None:
        try:
            got = c.sock.recv(4096)
        except BlockingIOError:
            return
        except OSError as e:
            with self._lock:
                self._drop(c, f"receive failed: {e.strerror or e}")
            return
        if not got:
            with self._lock:
                self._drop(c, "closed by the PDC")
            return
        c.inbox += got
        self._commands(c)
        if c in self.clients and len(c.inbox) > MAX_INBOX:
            with self._lock:
                self._drop(c, f"{len(c.inbox)} bytes that are no command")

    def _commands(self, c: Client) -> None:
        """Take every whole frame in the client's inbox; resynchronise on 0xAA."""
        buf = c.inbox
        while buf and c in self.clients:
            if buf[0] != SYNC:
                cut = buf.find(bytes([SYNC]))
                c.refused["sync"] += 1
                del buf[:len(buf) if cut < 0 else cut]
                continue
            size = frame_size(buf)
            if size is None:
                return
            if size < MIN_FRAME or size > MAX_COMMAND:
                c.refused["malformed" if size < MIN_FRAME else "oversize"] += 1
                del buf[:1]  # resynchronise at the next 0xAA
                continue
            if len(buf) < size:
                return
            raw = bytes(buf[:size])
            del buf[:size]
            try:
                p = parse(raw)
                if p.kind != COMMAND:
                    raise FrameError("not_command", f"frame type {p.kind}")
                if p.idcode != self.stream.idcode:
                    raise FrameError("idcode", f"IDCODE {p.idcode}")
                cmd = decode_command(p)
            except FrameError as e:
                c.refused[e.reason] += 1
                continue
            with self._lock:
                self._command(c, cmd, p.soc, p.fracsec)

    def _command(self, c: Client, cmd: int, soc: int, frac: int) -> None:
        now_soc, now_frac = split_time(time.time_ns())
        if cmd == CMD_ON:
            c.sending = True
        elif cmd == CMD_OFF:
            c.sending = False
        elif cmd == CMD_HEADER:
            self._queue(c, self.stream.header(now_soc, now_frac, self.header_text))
        elif cmd in (CMD_CFG1, CMD_CFG2):
            self._queue(c, self.stream.config(now_soc, now_frac,
                                              CFG1 if cmd == CMD_CFG1 else CFG2))
        else:
            c.refused["unsupported_command" if cmd in (6, 8) else "unknown_command"] += 1
            return
        c.commands[{CMD_ON: "data_on", CMD_OFF: "data_off", CMD_HEADER: "header",
                    CMD_CFG1: "cfg1", CMD_CFG2: "cfg2"}[cmd]] += 1

    def _drop(self, c: Client, why: str) -> None:
        if c not in self.clients:
            return
        self.clients.remove(c)
        c.ended = why
        self.closed.append(c)
        try:
            self.sel.unregister(c.sock)
        except (KeyError, ValueError):
            pass
        c.sock.close()

    # -- end ---------------------------------------------------------------------------------

    def drain(self, timeout: float) -> bool:
        """Until every frame taken is queued to its PDCs and every PDC's backlog is sent
        (False: not within ``timeout`` s; a PDC that reads too slowly is dropped anyway)."""
        deadline = time.monotonic() + timeout
        while any(c.outbox for c in list(self.clients)):
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        for s in (self.listener, self._wake_r, self._wake_w):
            s.close()
        self.sel.close()

    def summary(self) -> dict[str, Any]:
        with self._lock:
            return self._summary()

    def _summary(self) -> dict[str, Any]:
        every = [*self.closed, *self.clients]
        refused: Counter = Counter()
        for c in every:
            refused.update(c.refused)
        return {"address": f"{self.address[0]}:{self.address[1]}",
                "idcode": self.stream.idcode, "rate": self.stream.rate,
                "clock": self.clock, "epoch_ns": self.epoch_ns, "phasors_received": self.received,
                "first_stamp_ns": self.first_stamp_ns, "last_stamp_ns": self.last_stamp_ns,
                "pdcs": [c.report() for c in every], "turned_away": self.turned_away,
                "refused": dict(refused),
                "latency_ms": {k: h.percentiles(1e-6) for k, h in self.latency.items()},
                "frames_backlogged": self.backlogged,
                "dropped": sum(1 for c in self.closed if c.ended.startswith("not reading"))}
