"""The plant process: the Zenoh router, the plant core, a lockstep or a realtime clock.

Per grid instant k: read the outputs, publish the measurement (every control period) and
the true state, take in the controllers' commands, apply those due (zero-order hold,
clamped to the ratings), record the CSV row, step. Lockstep waits for every expected
controller's answer to each measurement; realtime paces steps to absolute wall deadlines
and applies whatever has arrived. Bad input is rejected, counted and reported on
``events``; nothing a client sends can crash the plant.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO, Any

from bus.clock import sleep_until, tighten_timer_slack
from bus.errors import SwingloopError
from bus.keys import Keys
from bus.link import CommandQueue
from bus.messages import (
    Command,
    Event,
    Measurement,
    MessageError,
    PlantState,
    SmesCommand,
    SsscCommand,
    decode,
    encode,
    make,
)
from bus.scenario import Scenario
from bus.session import publisher
from bus.stats import count_and_should_report, percentiles
from plant_node.output import SwingMonitor, csv_header, csv_row, format_row
from plant_node.plant import Output, Plant

COMMAND_TYPES: dict[str, type[Command]] = {"smes": SmesCommand, "sssc": SsscCommand}


class NodeAbort(SwingloopError):
    """The run cannot go on (silent controller under the abort policy, too many overruns)."""


@dataclass
class PlantStats:
    received: Counter = field(default_factory=Counter)  # valid commands per device
    rejected: Counter = field(default_factory=Counter)  # per "device:reason"
    stale: Counter = field(default_factory=Counter)
    duplicates: Counter = field(default_factory=Counter)
    answer_gaps: Counter = field(default_factory=Counter)  # measurements never answered
    not_delivered: Counter = field(default_factory=Counter)  # lockstep: lost by the link
    watchdog: Counter = field(default_factory=Counter)
    clamped_reports: dict[str, int] = field(default_factory=dict)
    overrun_reports: dict[str, int] = field(default_factory=dict)
    resent: int = 0
    overruns: int = 0
    max_late_s: float = 0.0
    rtt_ns: dict[str, list[int]] = field(default_factory=dict)  # transport round trip
    silent: list[str] = field(default_factory=list)


class PlantNode:
    """One run of the plant on an open Zenoh session."""

    def __init__(self, session: Any, scn: Scenario, run_id: str, *, clock: str,
                 speed: float = 1.0, csv: IO[str] | None = None,
                 wait_for: tuple[str, ...] = (),
                 log: Callable[[str], None] = print) -> None:
        self.s, self.scn, self.keys = session, scn, Keys(run_id)
        self.clock, self.speed, self.csv, self.log = clock, speed, csv, log
        self.devices = scn.control.device_list
        self.wait_for = tuple(self.devices) + tuple(wait_for)  # nodes that must be up first
        self.plant = Plant(scn)
        self.stats = PlantStats()
        self.inbox: queue.Queue[tuple[str, bytes, int]] = queue.Queue()
        self.queues = {d: CommandQueue() for d in self.devices}
        self.active = set(self.devices)  # devices whose controller is still expected
        self.meas_seq = 0
        self.state_seq = 0
        self.event_seq = 0
        self.alive: set[str] = set()
        self._alive_cv = threading.Condition()
        self.pub_meas = publisher(session, self.keys.measurement)
        self.pub_state = publisher(session, self.keys.state, realtime=False)
        self.pub_event = publisher(session, self.keys.events, realtime=False)
        self._subs = [session.declare_subscriber(self.keys.command(d), self._callback(d))
                      for d in ("smes", "sssc")]
        self._live_sub = session.liveliness().declare_subscriber(
            self.keys.alive_all, self._on_alive, history=True)
        self._token = session.liveliness().declare_token(self.keys.alive("plant"))
        self.mon = SwingMonitor(self.plant.x[0], self.plant.t_on)
        self.t0 = time.perf_counter()
        self.answered: dict[str, int] = {}  # lockstep: last measurement each device answered
        self.last_meas: Measurement | None = None

    # -- inputs ----------------------------------------------------------------------------

    def _callback(self, device: str) -> Callable[[Any], None]:
        def cb(sample: Any) -> None:
            self.inbox.put((device, sample.payload.to_bytes(), time.time_ns()))
        return cb

    def _on_alive(self, sample: Any) -> None:
        import zenoh

        node = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._alive_cv:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(node)
            else:
                self.alive.discard(node)
            self._alive_cv.notify_all()

    def wait_for_controllers(self) -> None:
        deadline = time.monotonic() + self.scn.bus.startup_timeout
        with self._alive_cv:
            while not set(self.wait_for) <= self.alive:
                left = deadline - time.monotonic()
                if left <= 0:
                    missing = sorted(set(self.wait_for) - self.alive)
                    raise NodeAbort(f"node(s) {', '.join(missing)} did not come up "
                                    f"within {self.scn.bus.startup_timeout} s")
                self._alive_cv.wait(left)

    def event(self, kind: str, detail: str = "", value: float = 0.0) -> None:
        msg = make(Event, seq=self.event_seq, t=self.plant.t, source="plant", kind=kind,
                   detail=detail[:500], value=value if math.isfinite(value) else 0.0)
        self.event_seq += 1
        self.pub_event.put(encode(msg))

    def reject(self, device: str, reason: str, detail: str) -> None:
        """Count a rejected command and report it on events (rate-limited)."""
        n = count_and_should_report(self.stats.rejected, f"{device}:{reason}")
        if n:
            self.event("rejected", f"{device}/command #{n}: {detail}")

    def ingest(self, device: str, payload: bytes, recv_ns: int) -> Command | None:
        """Decode one command; a bad one is counted and reported, never raised."""
        try:
            cmd = decode(COMMAND_TYPES[device], payload)
        except MessageError as e:
            self.reject(device, e.reason, str(e))
            return None
        if device not in self.devices:
            self.reject(device, "unexpected_device", f"no {device} in this scenario")
            return None
        if cmd.answers >= self.meas_seq:
            self.reject(device, "future", f"answers measurement {cmd.answers}, not yet "
                        f"published")
            return None
        self.stats.received[device] += 1
        if cmd.delivered:
            rtt = recv_ns - cmd.meas_wall_ns - cmd.injected_ns
            self.stats.rtt_ns.setdefault(device, []).append(rtt)
        return cmd

    # -- outputs ---------------------------------------------------------------------------

    def publish(self, k: int, out: Output) -> None:
        f, u = out.frame, self.plant.u
        if k % self.scn.sim.steps_per_control == 0:
            m = make(Measurement, seq=self.meas_seq, t=out.t, P_A=f.P_A, P_B=f.P_B, Q_A=f.Q_A,
                     Q_B=f.Q_B, I_A=f.I_A, I_B=f.I_B, V_M=f.V_M, u_P=u[0], u_Q=u[1],
                     u_sssc=u[2])
            self.pub_meas.put(encode(m))
            self.last_meas = m
            self.meas_seq += 1
        if k % self.scn.bus.state_every == 0:
            x = out.x
            st = make(PlantState, seq=self.state_seq, t=out.t, delta=x[0], omega=x[1],
                      eqp=x[2], edp=x[3], efd=x[4], pm=x[5], pe=out.pe,
                      delta_line=out.delta_line, fault=bool(out.fault))
            self.pub_state.put(encode(st))
            self.state_seq += 1

    def apply(self, device: str, cmd: Command) -> None:
        u = self.plant.u
        new = (cmd.u_P, cmd.u_Q, u[2]) if device == "smes" else (u[0], u[1], cmd.u)
        if self.plant.apply(*new):
            n = count_and_should_report(self.stats.clamped_reports, device)
            if n:
                self.event("clamped", f"{device} command beyond its rating (#{n})", n)

    def zero(self, device: str) -> None:
        u = self.plant.u
        self.plant.apply(*((0.0, 0.0, u[2]) if device == "smes" else (u[0], u[1], 0.0)))

    def _fault_events(self, prev_fault: bool, out: Output) -> bool:
        if bool(out.fault) != prev_fault:
            self.event("fault_on" if out.fault else "fault_off", f"t = {out.t:.6f} s")
        return bool(out.fault)

    def _row(self, out: Output) -> None:
        if self.csv is not None:
            self.csv.write(format_row(csv_row(out, self.plant.u)))

    def _step(self) -> None:
        self.plant.step()
        self.mon.update(self.plant.t, self.plant.x[0])

    # -- lockstep --------------------------------------------------------------------------

    def _await_answers(self, seq: int) -> None:
        """Block until every active controller answered measurement ``seq``."""
        bus = self.scn.bus
        pending = set(self.active)
        start = time.monotonic()
        resend_at = start + bus.resend_after
        while pending:
            now = time.monotonic()
            if now - start > bus.answer_timeout:
                for dev in sorted(pending):
                    self.stats.silent.append(dev)
                    self.event("silent", f"{dev} controller did not answer measurement {seq} "
                               f"within {bus.answer_timeout} s", seq)
                    if bus.silent == "abort":
                        raise NodeAbort(f"the {dev} controller did not answer measurement "
                                        f"{seq} (t = {self.last_meas.t:.6f} s) within "
                                        f"{bus.answer_timeout} s")
                    self.log(f"plant: {dev} controller silent: its device is held at zero")
                    self.active.discard(dev)
                    self.zero(dev)
                return
            try:
                dev, payload, recv_ns = self.inbox.get(timeout=max(0.0, min(
                    resend_at, start + bus.answer_timeout) - now))
            except queue.Empty:
                if time.monotonic() >= resend_at and self.last_meas is not None:
                    self.pub_meas.put(encode(self.last_meas))  # identical payload: idempotent
                    self.stats.resent += 1
                    resend_at = time.monotonic() + bus.resend_after
                continue
            cmd = self.ingest(dev, payload, recv_ns)
            if cmd is None:
                continue
            if dev not in pending or cmd.answers == self.answered.get(dev):
                self.stats.duplicates[dev] += 1  # a repeat answer (after a re-publish)
                continue
            if cmd.answers < seq:
                self.reject(dev, "stale", f"answers measurement {cmd.answers} while "
                            f"measurement {seq} is awaited")
                continue
            pending.discard(dev)
            self.answered[dev] = seq
            if cmd.delivered:
                self.queues[dev].push(cmd.t_apply, cmd.answers, cmd)
            else:
                self.stats.not_delivered[dev] += 1

    def run_lockstep(self, n: int) -> None:
        spc = self.scn.sim.steps_per_control
        fault = False
        for k in range(n + 1):
            out = self.plant.output()
            fault = self._fault_events(fault, out)
            self.publish(k, out)
            if k % spc == 0 and self.active:
                self._await_answers(self.meas_seq - 1)
            for dev in self.devices:
                cmd = self.queues[dev].pop_due(out.t)
                if cmd is not None and dev in self.active:
                    self.apply(dev, cmd)
            self._row(out)
            if k < n:
                self._step()

    # -- realtime --------------------------------------------------------------------------

    def _drain(self, last: dict[str, int], latest: dict[str, Command]) -> None:
        while True:
            try:
                dev, payload, recv_ns = self.inbox.get_nowait()
            except queue.Empty:
                return
            cmd = self.ingest(dev, payload, recv_ns)
            if cmd is None:
                continue
            seen = last.get(dev, -1)
            if cmd.answers <= seen:
                self.stats.stale[dev] += 1
                continue
            if seen >= 0 and cmd.answers > seen + 1:
                self.stats.answer_gaps[dev] += cmd.answers - seen - 1
            last[dev] = cmd.answers
            latest[dev] = cmd

    def run_realtime(self, n: int) -> None:
        bus, h = self.scn.bus, self.scn.sim.step
        dt_ns = h / self.speed * 1e9
        thr_ns = bus.overrun_threshold * 1e9
        watchdog_ns = bus.watchdog / self.speed * 1e9
        last: dict[str, int] = {}
        latest: dict[str, Command] = {}
        tripped: set[str] = set()
        fault = False
        t0 = time.monotonic_ns()
        last_rx = {d: t0 for d in self.devices}
        tighten_timer_slack()
        for k in range(n + 1):
            deadline = t0 + int(k * dt_ns)
            sleep_until(deadline)
            now = time.monotonic_ns()
            late = now - deadline
            if late > thr_ns:
                self.stats.overruns += 1
                self.stats.max_late_s = max(self.stats.max_late_s, late / 1e9)
                n_rep = count_and_should_report(self.stats.overrun_reports, "overrun")
                if n_rep:
                    self.event("overrun", f"step {k} started {late / 1e6:.2f} ms late "
                               f"(#{n_rep})", late / 1e9)
                if self.stats.overruns > bus.max_overruns and bus.overrun_policy == "abort":
                    raise NodeAbort(f"{self.stats.overruns} overruns beyond "
                                    f"{bus.overrun_threshold * 1e3:g} ms (max_overruns = "
                                    f"{bus.max_overruns})")
            out = self.plant.output()
            fault = self._fault_events(fault, out)
            self.publish(k, out)
            self._drain(last, latest)
            for dev in self.devices:
                cmd = latest.pop(dev, None)
                if cmd is not None:
                    last_rx[dev] = now
                    if dev in tripped:
                        tripped.discard(dev)
                        self.event("resumed", f"{dev} commands again at t = {out.t:.6f} s")
                    if cmd.delivered:
                        self.apply(dev, cmd)
                elif dev not in tripped and now - last_rx[dev] > watchdog_ns:
                    tripped.add(dev)
                    self.stats.watchdog[dev] += 1
                    self.zero(dev)
                    self.event("watchdog", f"{dev} silent for more than {bus.watchdog * 1e3:g} "
                               f"ms at t = {out.t:.6f} s: device set to zero", out.t)
                    self.log(f"plant: watchdog: {dev} silent, device set to zero at "
                             f"t = {out.t:.3f} s")
            self._row(out)
            if k < n:
                self._step()

    # -- the run ---------------------------------------------------------------------------

    def run(self, duration: float | None = None) -> dict[str, Any]:
        n = int(round((self.scn.sim.duration if duration is None else duration)
                      / self.scn.sim.step))
        if self.csv is not None:
            self.csv.write(csv_header())
        self.t0 = time.perf_counter()
        error = None
        try:
            self.wait_for_controllers()
            self.event("started", f"{self.clock}, {n} steps, devices: "
                       f"{', '.join(self.devices) or 'none'}")
            self.t0 = time.perf_counter()
            if self.clock == "lockstep":
                self.run_lockstep(n)
            else:
                self.run_realtime(n)
        except NodeAbort as e:
            error = str(e)
        summary = self.summary(self.elapsed(), error)
        self.event("summary", json.dumps(summary))
        # value: the last measurement's seq, so subscribers can finish what is still in flight
        self.event("end", error or "completed", self.meas_seq - 1)
        return summary

    def elapsed(self) -> float:
        """Wall seconds since the run started stepping."""
        return time.perf_counter() - self.t0

    def summary(self, wall: float, error: str | None) -> dict[str, Any]:
        st, m, c = self.stats, self.mon, self.plant.counters
        return {
            "node": "plant", "clock": self.clock, "speed": self.speed, "error": error,
            "completed": error is None, "steps": c.steps, "sim_time_s": self.plant.t,
            "wall_s": wall, "steps_per_s": c.steps / wall if wall > 0 else 0.0,
            "stable": m.stable, "t_unstable_s": None if m.stable else m.t_unstable,
            "first_swing_peak_deg": None if math.isnan(m.peak) else math.degrees(m.peak),
            "max_excursion_deg": math.degrees(m.max_excursion),
            "measurements_published": self.meas_seq, "states_published": self.state_seq,
            "events_published": self.event_seq + 2,  # + the summary and end events
            "commands_received": dict(st.received), "rejected": dict(st.rejected),
            "rejected_total": sum(st.rejected.values()), "stale": dict(st.stale),
            "duplicates": dict(st.duplicates), "answer_gaps": dict(st.answer_gaps),
            "not_delivered": dict(st.not_delivered), "watchdog": dict(st.watchdog),
            "silent": st.silent, "resent": st.resent,
            "clamped": {"smes": c.clamped_smes, "sssc": c.clamped_sssc},
            "overruns": st.overruns, "overrun_rate": st.overruns / max(c.steps, 1),
            "max_late_ms": st.max_late_s * 1e3,
            "rtt_ms": {d: percentiles(v, 1e-6) for d, v in st.rtt_ns.items()},
        }
