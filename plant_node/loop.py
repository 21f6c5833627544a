"""The loop engine: one implementation of "measurement k, controller answers, link, command
queue, apply at the plant, step", driven by a clock.

Per grid instant k (simulated time ``t = k h``)::

    clock.before(k)                      # realtime: sleep to the deadline; others: nothing
    tick = loop.observe()                # outputs; a measurement frame every control period,
                                         # and the frames each uplink delivers now (inbox)
    for answer in clock.exchange(tick):  # in-process: call the runners; lockstep: publish
        loop.deliver(answer)             #   and wait for every answer; realtime: publish and
    clamped = loop.apply_due(tick.t)     #   take what has arrived
    clock.after(tick, clamped)           # CSV row, state publication, events
    loop.step()                          # RK4 over [t, t + h); the monitor's verdict

A frame goes through the PMU stage (noise on each phasor, timestamp quantisation) and then
through each device's uplink channel (``swingloop.bus.channel.Uplink``): an ideal uplink hands it to
the controller at once, an impaired one when it arrives (``t_recv``), in arrival order,
older-than-used frames dropped as stale. The plant owns the other direction too: each
answer goes through the device's downlink channel (``swingloop.bus.channel.Channel``, drawn for the
``seq`` it answers, sent at ``t_sent``: the instant its frame reached the controller, or in
realtime the grid instant the plant took it in), is lost there (counted) or applied from
the first grid instant at or after ``t_sent + tau`` (zero-order hold); among several due,
the one answering the newest measurement wins, older ones are stale (counted by the
queue). A controller only answers; it draws nothing. The in-process
runner, the lockstep and realtime plant nodes and the conformance check are clocks of this
one loop; lockstep equals in-process bit for bit because it is the same code, fed the same
replies.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, NamedTuple, Protocol

import numpy as np

from measurement.pmu import pmu_noise, pmu_stamp
from plant_node.model import PlantModel, make_model
from plant_node.output import NON_FINITE, SwingMonitor
from swingloop.bus.channel import APPLY_TOLERANCE, Channel, CommandQueue, Uplink
from swingloop.bus.devices import DEVICES, merge
from swingloop.bus.messages import Frame
from swingloop.bus.scenario import Scenario

PMU_SALT = 0x504D55  # the PMU's generator: default_rng([pmu.seed, PMU_SALT])


class Tick(NamedTuple):
    k: int
    t: float  # simulated s
    out: Any  # the model's outputs at t
    frame: Frame | None  # the measurement on control instants (at its source), else None
    fault: bool
    inbox: tuple[tuple[str, Frame], ...] = ()  # (device, frame) delivered now, arrival order


class Answer(NamedTuple):
    """A controller's command as the plant takes it in, before the downlink channel."""

    device: str
    answers: int  # seq of the measurement it answers
    t_sent: float  # simulated s it left the controller (its frame's arrival there)
    values: tuple[float, ...]  # the device's fields, table order


class Clock(Protocol):
    truth: bool  # frames carry the plant's truth (in-process ``ideal`` estimator only)

    def before(self, k: int) -> None: ...
    def exchange(self, tick: Tick) -> Iterable[Answer]: ...
    def after(self, tick: Tick, clamped: tuple[str, ...]) -> None: ...


class PlantLoop:
    """The plant half of the engine: model, command queues, swing monitor."""

    def __init__(self, scn: Scenario, *, clear: float | None = None,
                 devices: tuple[str, ...] | None = None, outputs: bool = True) -> None:
        self.scn = scn
        self.model: PlantModel = make_model(scn, clear=clear)
        self.devices = scn.control.device_list if devices is None else devices
        self.queues = {d: CommandQueue() for d in self.devices}
        self.muted: set[str] = set()  # held at zero (silent controller, watchdog)
        self.ignored: dict[str, int] = {}  # deliveries for muted devices
        self.spc = scn.sim.steps_per_control
        self.mon = SwingMonitor(self.model.angle, self.model.t_fault)
        self.seq = 0  # the next measurement's seq
        # without controllers nor an observer, outputs are not needed between steps
        self.outputs = outputs or bool(self.devices)
        self.uplinks = {d: Uplink(Channel.for_device(scn, d, "up")) for d in self.devices}
        self.downlinks = {d: Channel.for_device(scn, d, "down") for d in self.devices}
        self.ideal_up = tuple(d for d in self.devices if self.uplinks[d].ideal)
        self.impaired_up = tuple((d, self.uplinks[d]) for d in self.devices
                                 if not self.uplinks[d].ideal)
        self.pmu = Pmu(scn.pmu)

    @property
    def t(self) -> float:
        return self.model.t

    def observe(self, truth: bool = False) -> Tick:
        m = self.model
        k, t = m.k, m.t
        if not self.outputs:
            return Tick(k, t, None, None, False)
        out = m.output()
        frame = None
        inbox: tuple[tuple[str, Frame], ...] = ()
        if k % self.spc == 0:
            frame = self.pmu.frame(self.seq, t, m.frame(out), m.u,
                                   m.truth(out) if truth else None)
            self.seq += 1
            inbox = tuple([(d, frame) for d in self.ideal_up])
            for _, up in self.impaired_up:
                up.send(frame, t)
        if self.impaired_up:
            inbox += tuple((d, f) for d, up in self.impaired_up for f in up.due(t))
        return Tick(k, t, out, frame, m.fault_on(), inbox)

    def warm_up(self) -> None:
        """Run every compiled piece once on throwaway copies (the model, the PMU, the
        monitor), so that a realtime node compiles or loads its kernels before it announces
        itself, never mid-run. The loop's own state is untouched."""
        m = make_model(self.scn)
        m.frame(m.output())
        m.apply(m.u)
        m.step()
        Pmu(self.scn.pmu).frame(0, 0.0, (1.0,) * 7, m.u, None)
        SwingMonitor(0.0, 0.0).update(0.0, 0.0)

    def transit(self, a: Answer) -> float | None:
        """The downlink's draw for an answer (message index: the ``seq`` it answers, sent at
        ``t_sent``): its transit in s, or None when the channel loses it (counted there)."""
        return self.downlinks[a.device].transit(a.answers, a.t_sent)

    def enqueue(self, a: Answer, tau: float) -> None:
        """Queue an answer that crossed the downlink, to apply from ``t_sent + tau``; a
        device held at zero ignores it (counted in ``ignored``)."""
        if a.device in self.muted:
            self.ignored[a.device] = self.ignored.get(a.device, 0) + 1
            return
        self.queues[a.device].push(a.t_sent + tau, a.answers, a.values)

    def deliver(self, a: Answer) -> None:
        """An answer through its downlink and into its device's queue (or lost there)."""
        tau = self.transit(a)
        if tau is not None:
            self.enqueue(a, tau)

    def apply_due(self, t: float) -> tuple[str, ...]:
        """Apply every device's due command; returns the devices that had to be clamped."""
        u, changed = self.model.u, False
        for dev, q in self.queues.items():
            if dev in self.muted:  # held at zero: what falls due is dropped, counted
                keep = [c for c in q.pending if c[0] > t + APPLY_TOLERANCE]
                self.ignored[dev] = self.ignored.get(dev, 0) + len(q.pending) - len(keep)
                q.pending = keep
                continue
            vals = q.pop_due(t)
            if vals is not None:
                u, changed = merge(u, dev, vals), True
        return self.model.apply(u) if changed else ()

    def mute(self, device: str) -> None:
        """Hold ``device`` at zero and ignore its commands until :meth:`unmute`."""
        self.muted.add(device)
        zeros = (0.0,) * len(DEVICES[device].fields)
        self.model.apply(merge(self.model.u, device, zeros))

    def unmute(self, device: str) -> None:
        self.muted.discard(device)

    def step(self) -> bool:
        """Advance one grid step; True when the run has failed (synchronism lost, or a
        non-finite state)."""
        m = self.model
        m.step()
        return self.mon.update(m.t, m.angle)

    def counters(self) -> dict[str, Any]:
        q = self.queues
        out = {"steps": self.model.k,
               "clamped": dict(self.model.counters.clamped),
               "applied": {d: q[d].applied for d in q}, "stale": {d: q[d].stale for d in q},
               "superseded": {d: q[d].superseded for d in q},
               "pending": {d: len(q[d].pending) for d in q},
               "ignored": dict(self.ignored)}
        if self.impaired_up:
            out["uplink"] = {d: up.counters() for d, up in self.impaired_up}
        out["downlink"] = {d: ch.counters() for d, ch in self.downlinks.items()}
        return out


class Pmu:
    """The measurement as a PMU reports it (``measurement.pmu``: noise on each phasor, the
    timestamp rounded down to ``quantum``). Six normal draws per frame, from ``[pmu] seed``
    (``default_rng([seed, PMU_SALT])``). When the timestamp is rounded, the frame's
    ``t_recv`` keeps the true instant.
    """

    def __init__(self, p: Any) -> None:
        self.p, self.noisy, self.q = p, p.noisy, p.quantum
        self.rng = np.random.default_rng([p.seed, PMU_SALT])
        self._out = np.zeros(7)

    def frame(self, seq: int, t: float, f: Any, u: tuple[float, ...],
              truth: Any) -> Frame:
        if not self.noisy and self.q == 0:  # the common case: the exact frame
            return Frame(seq, t, f[0], f[1], f[2], f[3], f[4], f[5], f[6], u, truth)
        if self.noisy:
            pmu_noise(np.array(f, dtype=float), self.rng.standard_normal(6), self.p.mag_noise,
                      self.p.phase_noise, self._out)
            f = self._out.tolist()
        stamp, t_recv = t, None
        if self.q > 0:
            stamp = pmu_stamp(t, self.q)
            if stamp != t:
                t_recv = t
        return Frame(seq, stamp, f[0], f[1], f[2], f[3], f[4], f[5], f[6], u, truth, t_recv)


def drive(loop: PlantLoop, n: int, clock: Clock, *, stop_on_failure: bool = False) -> None:
    """Run grid instants 0..n (n steps) under ``clock``. A non-finite state always ends the
    run; loss of synchronism ends it when ``stop_on_failure``."""
    for k in range(n + 1):
        clock.before(k)
        tick = loop.observe(clock.truth)
        for d in clock.exchange(tick):
            loop.deliver(d)
        clock.after(tick, loop.apply_due(tick.t))
        if k == n:
            return
        if loop.step() and (stop_on_failure or loop.mon.status == NON_FINITE):
            return
