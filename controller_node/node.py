"""A controller process: subscribe to the frame, answer it through the runner, publish.

The answer is :meth:`controller_node.runner.Runner.answer`, the same call the in-process
mode makes, published at once on the subscriber's thread. The node draws no channel: the
plant owns both directions (it delays, jitters and loses the command it receives, in
simulated time in lockstep and in wall time in realtime). A law that fails on a frame is
named, counted and reported; the node goes on with its state untouched.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from typing import Any

from controller_node.runner import Answerer, Runner
from swingloop.bus.channel import is_ideal
from swingloop.bus.devices import STATUS_FIELDS
from swingloop.bus.errors import ParameterError
from swingloop.bus.keys import Keys
from swingloop.bus.messages import Event, Frame, MessageError, decode, encode, make
from swingloop.bus.rt import safe_point
from swingloop.bus.scenario import Scenario
from swingloop.bus.session import publisher

END_GRACE_S = 2.0  # wall time to wait for measurements still in flight at the end
# The end of a run, announced (the plant's end event, naming its last frame) or not (its
# token went): the last frames may still be on the way or queued here (liveliness and
# events travel ahead of queued data; a loaded machine holds data back for a second and
# more). Stop at once when the announced last frame is answered; otherwise wait
# END_GRACE_S, then stop once nothing has arrived for GONE_IDLE_S, and in any case
# GONE_CAP_S after the end began.
GONE_IDLE_S = 0.5
GONE_CAP_S = 10.0



class ControllerNode:
    def __init__(self, session: Any, scn: Scenario, device: str, run_id: str, *, clock: str,
                 law: str | None = None,
                 log: Callable[[str], None] = print) -> None:
        if scn.control.estimator == "ideal":
            raise ParameterError("control.estimator = 'ideal' reads plant truth: it exists "
                                 "in-process only (use --estimator phasor or paper on the bus)")
        self.s, self.scn, self.device, self.keys = session, scn, device, Keys(run_id)
        self.clock, self.log = clock, log
        self.answerer = Answerer(Runner(scn, device, law=law), clock=clock,
                                 report=self._report)
        self.runner = self.answerer.runner
        p0 = scn.network.P0
        self.runner.warm_up(Frame(0, 0.0, p0, -p0, 0.0, 0.0, p0, p0, 1.0,
                                  (0.0,) * len(STATUS_FIELDS)))
        self.stats = self.answerer.stats
        self.inbox: queue.Queue[tuple[str, bytes, int]] = queue.Queue()
        self.stop = threading.Event()
        self.end_reason = ""
        self.event_seq = 0
        self.end_seq = -1
        self.uplink_end: int | None = None
        self.gone_deadline: float | None = None
        self.end_deadline: float | None = None
        self.last_rx = time.monotonic()  # the last message from the bus (monotonic s)
        self.pub = publisher(session, self.keys.command(device))
        self.pub_event = publisher(session, self.keys.events, realtime=False)
        self._lock = threading.Lock()
        self._subs = [
            session.declare_subscriber(
                self.keys.frames_for(device, is_ideal(scn.channel(device, "up"))),
                self._answer),
            session.declare_subscriber(self.keys.events, self._cb("e")),
        ]
        self._live = session.liveliness().declare_subscriber(
            self.keys.alive("plant"), self._on_plant_alive, history=True)
        self.plant_seen = False
        self._token: Any = None

    def ready(self) -> None:
        """Declare the liveliness token: once the plant sees it, this node's subscribers
        exist (and its realtime settings, applied before, are in force)."""
        self._token = self.s.liveliness().declare_token(self.keys.alive(self.device))

    def _cb(self, tag: str) -> Callable[[Any], None]:
        def cb(sample: Any) -> None:
            self.last_rx = time.monotonic()
            self.inbox.put((tag, sample.payload.to_bytes(), time.time_ns()))
        return cb

    def _answer(self, sample: Any) -> None:
        """Answer on the subscriber's thread (one thread hand-off less per round trip)."""
        self.last_rx = time.monotonic()
        with self._lock:
            body = self.handle(sample.payload.to_bytes())
            if body is not None:
                self.pub.put(body)
                self.stats.sent += 1
        safe_point()  # on the answering thread, after the answer is out

    def _on_plant_alive(self, sample: Any) -> None:
        import zenoh

        if sample.kind == zenoh.SampleKind.PUT:
            self.plant_seen = True
        elif self.plant_seen:
            # the token goes as the plant exits, possibly before its end event or its last
            # measurements are through (a busy events queue): take what still arrives for a
            # moment, then stop
            with self._lock:
                if self.end_deadline is None:
                    self.end_reason = "plant gone (liveliness lost)"
                self.gone_deadline = time.monotonic() + END_GRACE_S
            self.inbox.put(("wake", b"", 0))

    def _event(self, kind: str, detail: str) -> None:
        self.pub_event.put(encode(make(Event, seq=self.event_seq, t=0.0, source=self.device,
                                       kind=kind, detail=detail[:500])))
        self.event_seq += 1

    def _report(self, where: str, reason: str, n: int, detail: str) -> None:
        self._event("rejected", f"{self.device}: {where} #{n}: {detail}")
        self.log(f"{self.device}: rejected {where} ({reason}, #{n}): {detail}")

    def handle(self, payload: bytes) -> bytes | None:
        """One measurement payload -> the command payload answering it, or None."""
        return self.answerer.handle(payload)

    def _on_event(self, payload: bytes) -> None:
        try:
            ev = decode(Event, payload)
        except MessageError as e:
            with self._lock:
                self.stats.rejected[f"events:{e.reason}"] += 1  # counted, not re-reported
            return
        if ev.source == "plant" and ev.kind == "uplink_end" and ev.detail == self.device:
            self.uplink_end = int(ev.value)  # the last frame our impaired uplink delivered
        elif ev.source == "plant" and ev.kind == "end":
            # the end event may overtake the last measurements (another key, another
            # priority): stop once the last one announced is handled, or after END_GRACE_S
            self.end_reason = f"plant ended the run ({ev.detail})"
            self.end_seq = int(ev.value) if self.uplink_end is None else self.uplink_end
            self.end_deadline = time.monotonic() + END_GRACE_S
            self._maybe_stop()

    def _maybe_stop(self) -> None:
        now = time.monotonic()
        if self.end_deadline is not None and self.answerer.last_seq >= self.end_seq:
            self.stop.set()
            return
        deadlines = [d for d in (self.end_deadline, self.gone_deadline) if d is not None]
        if deadlines:
            grace = min(deadlines)
            if now >= grace and (now - self.last_rx >= GONE_IDLE_S
                                 or now >= grace - END_GRACE_S + GONE_CAP_S):
                self.stop.set()

    def run(self) -> dict[str, Any]:
        """Serve until the plant ends the run, disappears, or we are interrupted."""
        while not self.stop.is_set():
            timeout = 0.5 if self.end_deadline is None and self.gone_deadline is None else 0.05
            try:
                tag, payload, _ = self.inbox.get(timeout=timeout)
            except queue.Empty:
                tag, payload = "", b""
            if tag == "e":
                self._on_event(payload)
            with self._lock:
                self._maybe_stop()
        with self._lock:
            return self._summary()

    def summary(self) -> dict[str, Any]:
        with self._lock:
            return self._summary()

    def _summary(self) -> dict[str, Any]:
        st = self.stats
        return {"node": self.device, "clock": self.clock, "end": self.end_reason,
                "measurements_received": st.received, "gaps": st.gaps,
                "duplicates": st.duplicates, "rejected": dict(st.rejected),
                "rejected_total": sum(st.rejected.values()),
                "reject_examples": st.reject_examples, "commands_sent": st.sent,
                "law": self.runner.name,
                "step_us": st.step_ns.percentiles(1e-3),
                "memory": self.answerer.memory.summary()}
