"""A controller process: subscribe to the frame, estimate, infer, delay, publish.

The controller step is the same object the in-process mode calls; the link model is the
same too: in lockstep it stamps each command with the simulated instant it may take effect
(``t_apply``), in realtime it holds the command for the drawn transit time (wall seconds,
divided by the speed factor) before publishing. A lost command is still announced in
lockstep (``delivered = false``) so the plant knows the controller answered.
"""

from __future__ import annotations

import heapq
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgspec

from bus.keys import Keys
from bus.link import LinkModel
from bus.messages import (
    Event,
    Measurement,
    MessageError,
    SmesCommand,
    SsscCommand,
    decode,
    encode,
    make,
)
from bus.scenario import Scenario
from bus.session import publisher
from bus.stats import count_and_should_report, percentiles
from controller_node.base import SEED_OFFSET, make_controller
from measurement.local import LocalFrame

END_GRACE_S = 2.0  # wall time to wait for measurements still in flight at the end


@dataclass
class ControllerStats:
    received: int = 0
    gaps: int = 0  # measurements never seen (seq jumps)
    duplicates: int = 0
    rejected: Counter = field(default_factory=Counter)
    sent: int = 0
    lost_by_link: int = 0
    step_ns: list[int] = field(default_factory=list)


class ControllerNode:
    def __init__(self, session: Any, scn: Scenario, device: str, run_id: str, *, clock: str,
                 speed: float = 1.0, log: Callable[[str], None] = print) -> None:
        if scn.control.estimator == "ideal":
            raise ValueError("the ideal estimator reads plant truth: it exists in-process only "
                             "(use --estimator phasor or paper on the bus)")
        self.s, self.scn, self.device, self.keys = session, scn, device, Keys(run_id)
        self.clock, self.speed, self.log = clock, speed, log
        self.ctrl = make_controller(scn, device)
        self.state = self.ctrl.initial_state()
        self.link = LinkModel.from_params(scn.link, SEED_OFFSET[device])
        self.dt = scn.sim.control_period
        self.stats = ControllerStats()
        self.cls = SmesCommand if device == "smes" else SsscCommand
        self.inbox: queue.Queue[tuple[str, bytes, int]] = queue.Queue()
        self.stop = threading.Event()
        self.end_reason = ""
        self.last_seq = -1
        self.last_answer: bytes | None = None
        self.cmd_seq = 0
        self.event_seq = 0
        self.end_seq = -1
        self.end_deadline: float | None = None
        self.pub = publisher(session, self.keys.command(device))
        self.pub_event = publisher(session, self.keys.events, realtime=False)
        # With nothing to wait for (lockstep, or no injected delay) a measurement is handled
        # and answered on the subscriber's own thread: one thread hand-off less per round trip.
        lk = scn.link
        self.direct = clock == "lockstep" or (lk.delay == 0.0 and lk.jitter == 0.0)
        self._lock = threading.Lock()
        self._subs = [
            session.declare_subscriber(self.keys.measurement,
                                       self._direct if self.direct else self._cb("m")),
            session.declare_subscriber(self.keys.events, self._cb("e")),
        ]
        self._live = session.liveliness().declare_subscriber(
            self.keys.alive("plant"), self._on_plant_alive, history=True)
        self.plant_seen = False
        # the token goes last: once the plant sees it, this node's subscribers exist
        self._token = session.liveliness().declare_token(self.keys.alive(device))

    def _cb(self, tag: str) -> Callable[[Any], None]:
        def cb(sample: Any) -> None:
            self.inbox.put((tag, sample.payload.to_bytes(), time.time_ns()))
        return cb

    def _direct(self, sample: Any) -> None:
        with self._lock:
            out = self.handle(sample.payload.to_bytes())
            if out is not None:
                self.pub.put(out[0])
                self.stats.sent += 1

    def _on_plant_alive(self, sample: Any) -> None:
        import zenoh

        if sample.kind == zenoh.SampleKind.PUT:
            self.plant_seen = True
        elif self.plant_seen:
            self.end_reason = "plant gone (liveliness lost)"
            self.stop.set()
            self.inbox.put(("wake", b"", 0))

    def _event(self, kind: str, detail: str) -> None:
        self.pub_event.put(encode(make(Event, seq=self.event_seq, t=0.0, source=self.device,
                                       kind=kind, detail=detail[:500])))
        self.event_seq += 1

    def reject(self, where: str, reason: str, detail: str) -> None:
        """Count a rejected payload and report it on events (rate-limited)."""
        n = count_and_should_report(self.stats.rejected, f"{where}:{reason}")
        if n:
            self._event("rejected", f"{self.device}: {where} #{n}: {detail}")

    def handle(self, payload: bytes) -> tuple[bytes, float] | None:
        """One measurement -> (command payload, wall delay in s), or None (nothing to send)."""
        try:
            m = decode(Measurement, payload)
        except MessageError as e:
            self.reject("measurement", e.reason, str(e))
            return None
        if m.seq < self.last_seq:
            self.reject("measurement", "stale", f"seq {m.seq} after {self.last_seq}")
            return None
        if m.seq == self.last_seq:
            self.stats.duplicates += 1
            if self.clock == "lockstep" and self.last_answer:
                return self.last_answer, 0.0  # the plant re-asked: answer again, identically
            return None
        frame = LocalFrame(m.P_A, m.P_B, m.Q_A, m.Q_B, m.I_A, m.I_B, m.V_M)
        t0 = time.perf_counter_ns()
        try:
            state, cmd, est = self.ctrl.step(self.state, frame, self.dt,
                                             u_applied=(m.u_P, m.u_Q, m.u_sssc))
            fields = dict(zip(("u_P", "u_Q") if self.device == "smes" else ("u",), cmd,
                              strict=True))
            probe = make(self.cls, seq=self.cmd_seq, t=m.t, answers=m.seq, t_meas=m.t,
                         meas_wall_ns=m.wall_ns, t_apply=m.t, delta_hat=float(est.delta),
                         omega_hat=float(est.omega), valid=bool(est.valid), **fields)
        except (ArithmeticError, ValueError, MessageError) as e:
            # a well-formed frame the controller cannot use (e.g. a degenerate phasor):
            # rejected and counted, the controller's state untouched
            self.reject("measurement", "unusable", repr(e))
            return None
        self.stats.step_ns.append(time.perf_counter_ns() - t0)
        if self.last_seq >= 0 and m.seq > self.last_seq + 1:
            self.stats.gaps += m.seq - self.last_seq - 1
        self.last_seq = m.seq
        self.stats.received += 1
        self.state = state
        transit = self.link.transit()
        if transit is None:
            self.stats.lost_by_link += 1
            if self.clock != "lockstep":
                return None
        delay_wall = 0.0 if transit is None else transit / self.speed
        msg = msgspec.structs.replace(
            probe, t_apply=m.t + (transit if transit is not None else 0.0),
            delivered=transit is not None,
            injected_ns=int(delay_wall * 1e9) if self.clock == "realtime" else 0)
        self.cmd_seq += 1
        payload_out = encode(msg)
        self.last_answer = payload_out
        return payload_out, (delay_wall if self.clock == "realtime" else 0.0)

    def _on_event(self, payload: bytes) -> None:
        try:
            ev = decode(Event, payload)
        except MessageError as e:
            with self._lock:
                self.stats.rejected[f"events:{e.reason}"] += 1  # counted, not re-reported
            return
        if ev.source == "plant" and ev.kind == "end":
            # the end event may overtake the last measurements (another key, another
            # priority): stop once the last one announced is handled, or after END_GRACE_S
            self.end_reason = f"plant ended the run ({ev.detail})"
            self.end_seq = int(ev.value)
            self.end_deadline = time.monotonic() + END_GRACE_S
            self._maybe_stop()

    def _maybe_stop(self) -> None:
        if self.end_deadline is not None and (self.last_seq >= self.end_seq
                                              or time.monotonic() >= self.end_deadline):
            self.stop.set()

    def run(self) -> dict[str, Any]:
        """Serve until the plant ends the run, disappears, or we are interrupted."""
        pending: list[tuple[int, int, bytes]] = []  # (due wall ns, order, payload)
        order = 0
        while not self.stop.is_set():
            timeout = 0.5 if self.end_deadline is None else 0.05
            if pending:
                timeout = max(0.0, (pending[0][0] - time.monotonic_ns()) / 1e9)
            try:
                tag, payload, _ = self.inbox.get(timeout=timeout)
            except queue.Empty:
                tag, payload = "", b""
            if tag == "m":
                out = self.handle(payload)
                if out is not None:
                    body, delay = out
                    if delay <= 0.0:
                        self.pub.put(body)
                        self.stats.sent += 1
                    else:
                        heapq.heappush(pending, (time.monotonic_ns() + int(delay * 1e9),
                                                 order, body))
                        order += 1
            elif tag == "e":
                self._on_event(payload)
            with self._lock:
                self._maybe_stop()
            now = time.monotonic_ns()
            while pending and pending[0][0] <= now:
                self.pub.put(heapq.heappop(pending)[2])
                self.stats.sent += 1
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
                "rejected_total": sum(st.rejected.values()), "commands_sent": st.sent,
                "lost_by_link": st.lost_by_link, "link_sent": self.link.sent,
                "step_us": percentiles(st.step_ns, 1e-3)}
