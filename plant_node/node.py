"""The plant process: the Zenoh router, and the loop engine under a lockstep or realtime clock.

The node is a driver of :func:`plant_node.loop.drive`: its clocks publish each measurement
(and the true state), take in the controllers' commands and hand them to the loop, which
draws each one's downlink (the plant owns the channel both ways). Lockstep waits for every
expected controller's answer to each measurement; realtime paces steps to absolute wall
deadlines and takes in whatever has arrived. Bad input is rejected, counted, reported on
``events`` and logged with its reason; nothing a client sends can crash the plant.

The loop's round trip is timed from the plant's clock alone: for each device, the instant
the plant published each frame to it (the last :data:`PUBLISHED_RING` kept) and the
arrival of the first valid answer to it. Nothing a command says enters the figure;
duplicates, stale, rejected answers and answers to frames the device never received
(``forged``) are counted apart.

Every statistic is kept in fixed memory, whatever the run's length (round trips in
:class:`swingloop.bus.stats.Histogram`, counters, a ring), and is also tallied per trust window
(:class:`WindowTally`): the summary gives the round trips and answer counts of the windows
whose timing held apart, so a stall in one part of a long run leaves the rest judgeable.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import IO, Any

from measurement.local import phasors_of_frame
from plant_node.clocks import LockstepClock, NodeAbort, RealtimeClock
from plant_node.ingress import DROPPED, INBOX_MAX, Ingress
from plant_node.loop import PlantLoop, Tick, drive
from plant_node.model import truth_fields
from plant_node.output import NON_FINITE, csv_header, format_row
from plant_node.timing import StepTiming, Window, histogram, timing_histogram
from swingloop.bus.devices import DEVICES
from swingloop.bus.errors import SwingloopError
from swingloop.bus.keys import Keys
from swingloop.bus.memory import MemoryProbe
from swingloop.bus.messages import (
    Command,
    Event,
    MessageError,
    Phasors,
    Timing,
    TimingWindow,
    command_type,
    decode,
    encode,
    make,
    measurement_payload,
)
from swingloop.bus.rt import Granted
from swingloop.bus.scenario import Scenario
from swingloop.bus.session import publisher
from swingloop.bus.stats import count_and_should_report, count_reject

PUBLISHED_RING = 4096  # frames per device whose publication instant the plant keeps


@dataclass
class PlantStats:
    received: Counter = field(default_factory=Counter)  # valid commands per device
    rejected: Counter = field(default_factory=Counter)  # per "device:reason"
    reject_examples: dict[str, list[str]] = field(default_factory=dict)
    stale: Counter = field(default_factory=Counter)
    duplicates: Counter = field(default_factory=Counter)
    answer_gaps: Counter = field(default_factory=Counter)  # measurements never answered
    forged: Counter = field(default_factory=Counter)  # answers to frames never sent to it
    watchdog: Counter = field(default_factory=Counter)
    clamped_reports: dict[str, int] = field(default_factory=dict)
    overrun_reports: dict[str, int] = field(default_factory=dict)
    resent: int = 0
    silent: list[str] = field(default_factory=list)  # at most one entry per device


class WindowTally:
    """Per device, the round trips (the plant's clock), the frames it had and the frames it
    skipped, for the whole run and for the trust windows whose timing held. The open
    window's tally is folded into the trusted totals when the step timing closes it as
    trustworthy (an answer is counted in the window it arrived in). Fixed memory: three
    histograms and a few counters per device."""

    KEYS = ("frames", "gaps")

    def __init__(self, devices: tuple[str, ...]) -> None:
        self.rtt = {d: timing_histogram() for d in devices}
        self.rtt_trusted = {d: timing_histogram() for d in devices}
        self._rtt_open = {d: timing_histogram() for d in devices}
        self.counts: Counter[tuple[str, str]] = Counter()
        self.trusted: Counter[tuple[str, str]] = Counter()
        self._open: Counter[tuple[str, str]] = Counter()
        self.windows = self.windows_trusted = 0

    def round_trip(self, device: str, ns: int) -> None:
        self.rtt[device].add(ns)
        self._rtt_open[device].add(ns)

    def count(self, key: str, device: str, n: int = 1) -> None:
        self.counts[key, device] += n
        self._open[key, device] += n

    def close(self, trustworthy: bool) -> None:
        self.windows += 1
        if trustworthy:
            self.windows_trusted += 1
            for d, h in self._rtt_open.items():
                self.rtt_trusted[d].merge(h)
            self.trusted.update(self._open)
        self._rtt_open = {d: timing_histogram() for d in self._rtt_open}
        self._open.clear()

    def summary(self) -> dict[str, Any]:
        """Per device: the round trip over the trustworthy windows, and the frames the
        device had and skipped in them."""
        return {"windows": self.windows, "windows_trustworthy": self.windows_trusted,
                "devices": {d: {"rtt_ms": {**h.percentiles(1e-6), "histogram": histogram(h)},
                                **{k: self.trusted[k, d] for k in self.KEYS}}
                            for d, h in self.rtt_trusted.items()}}


class Published:
    """When the plant published each of a device's last :data:`PUBLISHED_RING` frames
    (monotonic ns): a fixed ring, whatever the run's length; a re-publish keeps the first."""

    def __init__(self, size: int = PUBLISHED_RING) -> None:
        self.seq = [-1] * size
        self.ns = [0] * size

    def put(self, seq: int, ns: int) -> None:
        i = seq % len(self.seq)
        if self.seq[i] != seq:
            self.seq[i], self.ns[i] = seq, ns

    def get(self, seq: int) -> int | None:
        i = seq % len(self.seq)
        return self.ns[i] if self.seq[i] == seq else None


class PlantNode:
    """One run of the plant on an open Zenoh session."""

    def __init__(self, session: Any, scn: Scenario, run_id: str, *, clock: str,
                 speed: float = 1.0, csv: IO[str] | None = None,
                 wait_for: tuple[str, ...] = (), phasors_every: int = 0,
                 log: Callable[[str], None] = print) -> None:
        self.s, self.scn, self.keys = session, scn, Keys(run_id)
        self.clock, self.speed, self.csv, self.log = clock, speed, csv, log
        self.loop = PlantLoop(scn)
        self.loop.warm_up()  # kernels compiled or loaded now, before the token below
        self.devices = self.loop.devices
        self.wait_for = tuple(dict.fromkeys(self.devices + tuple(wait_for)))
        self.stats = PlantStats()
        self.timing = StepTiming.for_run(scn.bus, scn.sim.step)
        self.tally = WindowTally(self.devices)
        self.memory = MemoryProbe()
        self._windows: list[Window] = []  # closed trust windows not yet on plant/timing
        self.granted: Granted | None = None  # realtime settings (bus.rt), set by the caller
        self.timing_seq = 0
        self.inbox: queue.Queue[tuple[str, Command | MessageError, int]] = queue.Queue(
            INBOX_MAX)
        self.ingress = {d: Ingress(scn.bus.max_command_rate, scn.bus.max_command_burst)
                        for d in DEVICES}
        self._ingress_lock = threading.Lock()
        self.active = set(self.devices)  # devices whose controller is still expected
        self.state_seq = 0
        self.event_seq = 0
        self.alive: set[str] = set()
        self._alive_cv = threading.Condition()
        self.pub_meas = publisher(session, self.keys.measurement)
        # a device whose uplink is impaired reads the frames its channel delivers, here
        self.pub_up = {d: publisher(session, self.keys.delivered(d))
                       for d, _ in self.loop.impaired_up}
        self.sent_now: list[tuple[Any, bytes]] = []  # this instant's frames (lockstep resend)
        # per device: the plant's monotonic ns when it first published frame seq to it
        self.published = {d: Published() for d in self.devices}
        self.pub_state = publisher(session, self.keys.state, realtime=False)
        # the bus-M phasors of every phasors_every-th frame (the synchrophasor server's)
        # (observational: dropped rather than ever holding the plant up)
        self.phasors_every = phasors_every
        self.pub_phasors = (publisher(session, self.keys.phasors, realtime=False, drop=True)
                            if phasors_every > 0 else None)
        self.phasors_seq = 0
        self.wall0_ns, self.step_wall_ns = 0, 0.0  # realtime: the wall clock of step 0
        self.pub_event = publisher(session, self.keys.events, realtime=False)
        self.pub_timing = publisher(session, self.keys.timing, realtime=False)
        # every device of the table: a command for a device not in this run is rejected
        self._subs = [session.declare_subscriber(self.keys.command(d), self._callback(d))
                      for d in DEVICES]
        self._live_sub = session.liveliness().declare_subscriber(
            self.keys.alive_all, self._on_alive, history=True)
        self._token = session.liveliness().declare_token(self.keys.alive("plant"))
        self.t0 = time.perf_counter()
        self._fault = False

    @property
    def meas_seq(self) -> int:
        """Measurements published so far (the next one's seq)."""
        return self.loop.seq

    # -- inputs ----------------------------------------------------------------------------

    def _callback(self, device: str) -> Callable[[Any], None]:
        """Admission on Zenoh's thread, off the stepping path: the size is checked before
        the payload is copied into Python, the key's rate limit applied, the payload
        decoded; the main loop gets a Command or the MessageError to count."""
        ingress = self.ingress[device]
        ctype = command_type(device)

        def cb(sample: Any) -> None:
            recv = time.monotonic_ns()
            n = len(sample.payload)
            with self._ingress_lock:
                refused = ingress.admit(n, time.monotonic())
            if refused is DROPPED:
                return
            item: Command | MessageError | None = refused
            if item is None:
                try:
                    item = decode(ctype, sample.payload.to_bytes())
                except MessageError as e:
                    item = e
            try:
                self.inbox.put_nowait((device, item, recv))
            except queue.Full:  # the loop is stalled: drop the newest, counted
                with self._ingress_lock:
                    ingress.inbox_full += 1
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
        msg = make(Event, seq=self.event_seq, t=self.loop.t, source="plant", kind=kind,
                   detail=detail[:500], value=value if math.isfinite(value) else 0.0)
        self.event_seq += 1
        self.pub_event.put(encode(msg))

    def reject(self, device: str, reason: str, detail: str) -> None:
        """Count a rejected command; report it on events and in the log (rate-limited) and
        keep the first few reasons per kind, in full, for the summary."""
        n = count_reject(self.stats.rejected, self.stats.reject_examples,
                         f"{device}:{reason}", detail)
        if n:
            self.event("rejected", f"{device}/command #{n}: {detail}")
            self.log(f"plant: rejected {device}/command ({reason}, #{n}): {detail}")

    def ingest(self, device: str, item: Command | MessageError, recv_ns: int
               ) -> Command | None:
        """Check one decoded command (or count the error that decoding it raised); a bad
        one is counted and reported, never raised."""
        if isinstance(item, MessageError):
            self.reject(device, item.reason, str(item))
            return None
        cmd = item
        if device not in self.devices:
            self.reject(device, "unexpected_device", f"no {device} in this run (devices: "
                        f"{', '.join(self.devices) or 'none'})")
            return None
        if cmd.answers >= self.meas_seq:
            self.reject(device, "future", f"answers measurement {cmd.answers}, not yet "
                        f"published (last published: {self.meas_seq - 1})")
            return None
        self.stats.received[device] += 1
        return cmd

    def first_answer(self, device: str, seq: int, recv_ns: int) -> bool:
        """The first valid answer of ``device`` to frame ``seq`` arrived at ``recv_ns``
        (monotonic): its round trip, from the plant's own publication of that frame, enters
        the statistics. False (counted as ``forged``) when the plant never published that
        frame to this device, or too long ago to tell."""
        sent = self.published[device].get(seq)
        if sent is None:
            self.stats.forged[device] += 1
            return False
        self.tally.round_trip(device, recv_ns - sent)
        return True

    def skipped(self, device: str, n: int) -> None:
        """``device`` answered past ``n`` frames it had (they are never answered)."""
        self.stats.answer_gaps[device] += n
        self.tally.count("gaps", device, n)

    def inputs(self, timeout: float | None = None) -> Iterator[tuple[str, Command, int]]:
        """Valid commands waiting in the inbox with their arrival (monotonic ns; the first
        one waited for up to ``timeout``)."""
        while True:
            try:
                dev, item, recv_ns = (self.inbox.get(timeout=timeout) if timeout
                                      else self.inbox.get_nowait())
            except queue.Empty:
                return
            timeout = None
            cmd = self.ingest(dev, item, recv_ns)
            if cmd is not None:
                yield dev, cmd, recv_ns

    # -- outputs ---------------------------------------------------------------------------

    def publish(self, tick: Tick) -> None:
        """The measurement (control instants), the frames impaired uplinks deliver now, and
        the true state (every state_every)."""
        try:
            sent = self.sent_now = []
            if tick.frame is not None:
                body = measurement_payload(tick.frame)
                now = time.monotonic_ns()  # before put: a blocked put is in the round trip
                self.pub_meas.put(body)
                sent.append((self.pub_meas, body))
                for dev in self.loop.ideal_up:
                    self.published[dev].put(tick.frame.seq, now)
                    self.tally.count("frames", dev)
                if self.pub_phasors is not None and tick.frame.seq % self.phasors_every == 0:
                    self.publish_phasors(tick)
            for dev, f in tick.inbox:
                pub = self.pub_up.get(dev)
                if pub is not None:
                    body = measurement_payload(f)
                    self.published[dev].put(f.seq, time.monotonic_ns())
                    self.tally.count("frames", dev)
                    pub.put(body)
                    sent.append((pub, body))
            if tick.k % self.scn.bus.state_every == 0:
                st = make(self.loop.model.TRUTH, seq=self.state_seq, t=tick.t,
                          **truth_fields(self.loop.model, tick.out))
                self.pub_state.put(encode(st))
                self.state_seq += 1
        except (ValueError, MessageError) as e:
            self.loop.mon.mark_non_finite(tick.t)
            raise NodeAbort(f"non-finite plant output at t = {tick.t:.6f} s ({e}); the step "
                            "is likely too large for the fastest time constant") from None

    def publish_phasors(self, tick: Tick) -> None:
        """The frame's phasors with the voltage's angle (bus.messages.Phasors)."""
        f, m = tick.frame, self.loop.model
        v, i_a, i_b = phasors_of_frame(f.P_A, f.P_B, f.Q_A, f.Q_B, f.V_M, m.angle_m(tick.out))
        msg = make(Phasors, seq=self.phasors_seq, t=f.t, frame=f.seq, v_re=v.real,
                   v_im=v.imag, ia_re=i_a.real, ia_im=i_a.imag, ib_re=i_b.real,
                   ib_im=i_b.imag, fault=m.fault_on(),
                   stamp_ns=self.wall0_ns + int(tick.k * self.step_wall_ns) if self.wall0_ns
                   else 0)
        self.pub_phasors.put(encode(msg))
        self.phasors_seq += 1

    def after(self, tick: Tick, clamped: tuple[str, ...]) -> None:
        """Events and the CSV row, once the due commands are applied."""
        for dev in clamped:
            n = count_and_should_report(self.stats.clamped_reports, dev)
            if n:
                self.event("clamped", f"{dev} command beyond its rating (#{n})", n)
        if tick.fault != self._fault:
            self._fault = tick.fault
            self.event("fault_on" if tick.fault else "fault_off", f"t = {tick.t:.6f} s")
        if self.csv is not None:
            self.csv.write(format_row(self.loop.model.csv_row(tick.out, self.loop.model.u)))
        self.publish_timing(self.timing.batch())
        self.memory.count(tick.k + 1)

    def closed_windows(self) -> None:
        """Fold the windows the step timing closed into the tally; queue them for
        plant/timing. The clocks call it right after the step timing woke an instant (which
        closes a window), so that instant's frames and answers count in the new window."""
        for w in self.timing.new_windows():
            self.tally.close(w.trustworthy)
            self._windows.append(w)

    def publish_timing(self, batch: tuple[int, list[float], list[float], list[float]] | None,
                       *, final: bool = False) -> None:
        """One Timing message for a batch of closed steps, with the trust windows closed
        since the last one (observational, best effort)."""
        if final:  # the last window closes at the end, after the clocks' last call
            self.closed_windows()
        if batch is None and final and self._windows:
            batch = (self.timing.steps, [], [], [])  # the last window, closed at the end
        if batch is None:
            return
        k0, late, work, bus = batch
        h = self.scn.sim.step
        windows = [TimingWindow(index=w.index, t0=w.k_start * h, t1=w.k_end * h,
                                steps=w.steps, overruns=w.overruns,
                                worst_late_us=w.worst_ns / 1e3, trustworthy=w.trustworthy)
                   for w in self._windows]
        self._windows.clear()
        msg = make(Timing, seq=self.timing_seq, t=k0 * h, k0=k0, step=h,
                   late_us=late, work_us=work, bus_us=bus, overruns=self.timing.overruns,
                   **({"windows": windows} if windows else {}))
        self.timing_seq += 1
        self.pub_timing.put(encode(msg))

    # -- the run ---------------------------------------------------------------------------

    def run(self, duration: float | None = None) -> dict[str, Any]:
        n = int(round((self.scn.sim.duration if duration is None else duration)
                      / self.scn.sim.step))
        if self.csv is not None:
            self.csv.write(csv_header(self.loop.model.csv_columns))
        self.t0 = time.perf_counter()
        error = None
        try:
            self.wait_for_controllers()
            self.event("started", f"{self.clock}, {n} steps, devices: "
                       f"{', '.join(self.devices) or 'none'}")
            self.t0 = time.perf_counter()
            self.memory.start()
            clock = LockstepClock(self) if self.clock == "lockstep" else RealtimeClock(self)
            if isinstance(clock, RealtimeClock):  # step k's deadline on the wall clock
                self.wall0_ns = time.time_ns() - (time.monotonic_ns() - clock.t0)
                self.step_wall_ns = clock.dt_ns
            try:
                drive(self.loop, n, clock)
            finally:
                self.timing.finish(time.monotonic_ns())
                self.publish_timing(self.timing.rest(), final=True)
            if self.loop.mon.status == NON_FINITE:
                raise NodeAbort(self.loop.mon.verdict())
        except SwingloopError as e:  # NodeAbort, or a channel that cannot go on (a trace
            error = str(e)           # shorter than the run): the run ends with a summary
        summary = self.summary(self.elapsed(), error)
        self.event("summary", json.dumps(summary))
        for dev, up in self.loop.impaired_up:  # where each impaired uplink's stream ended
            self.event("uplink_end", dev, up.last_seq)
        # value: the last measurement's seq, so subscribers can finish what is still in flight
        self.event("end", error or "completed", self.meas_seq - 1)
        return summary

    def elapsed(self) -> float:
        """Wall seconds since the run started stepping."""
        return time.perf_counter() - self.t0

    def summary(self, wall: float, error: str | None) -> dict[str, Any]:
        st, m, c, tm = self.stats, self.loop.mon, self.loop.model.counters, self.timing
        lc = self.loop.counters()  # the loop's own accounting: queues and channels
        return {  # the verdict first: a completed run is not a stable one
            "verdict": m.verdict(self.loop.t, self.scn.study.window),
            "node": "plant", "clock": self.clock, "speed": self.speed, "error": error,
            "completed": error is None, "status": m.status, "devices": list(self.devices),
            "steps": c.steps, "sim_time_s": self.loop.t,
            "wall_s": wall, "steps_per_s": c.steps / wall if wall > 0 else 0.0,
            "stable": m.stable, "t_unstable_s": None if m.stable else m.t_unstable,
            "first_swing_peak_deg": None if math.isnan(m.peak) else math.degrees(m.peak),
            "max_excursion_deg": math.degrees(m.max_excursion),
            "measurements_published": self.meas_seq, "states_published": self.state_seq,
            # + the summary, uplink_end (one per impaired uplink) and end events
            "events_published": self.event_seq + 2 + len(self.loop.impaired_up),
            "uplink": {d: up.counters() for d, up in self.loop.impaired_up},
            "commands_received": dict(st.received), "rejected": dict(st.rejected),
            "rejected_total": sum(st.rejected.values()),
            "reject_examples": st.reject_examples, "stale": dict(st.stale),
            "duplicates": dict(st.duplicates), "answer_gaps": dict(st.answer_gaps),
            "forged": dict(st.forged), "watchdog": dict(st.watchdog),
            "downlink": lc["downlink"],
            "silent": st.silent, "resent": st.resent,
            "clamped": {d: c.clamped.get(d, 0) for d in self.devices},
            # what the devices' queues did with the answers that crossed the downlink
            "applied": lc["applied"], "superseded": lc["superseded"],
            "stale_at_device": lc["stale"], "pending_at_end": lc["pending"],
            "ignored_while_held": dict(self.loop.ignored),
            "overruns": tm.overruns, "overrun_rate": tm.overruns / max(tm.steps, 1),
            "max_late_ms": tm.late.hi / 1e6,
            "rtt_ms": {d: {**h.percentiles(1e-6), "histogram": histogram(h)}
                       for d, h in self.tally.rtt.items() if h.n},
            "trusted_windows": self.tally.summary(),
            "timing": tm.summary(self.scn.bus, self.clock, self.scn.sim.step),
            "timing_published": self.timing_seq,
            "realtime": self.granted.as_dict() if self.granted else None,
            "ingress": {d: g.as_dict() for d, g in self.ingress.items() if g.payloads},
            "memory": self.memory.summary(),
        }
