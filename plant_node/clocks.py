"""The plant node's two clocks: thin drivers of :func:`plant_node.loop.drive`.

- :class:`LockstepClock`: step k waits until every active controller has answered
  measurement k (re-publishing it identically after ``bus.resend_after``); each answer
  leaves the controller when its frame arrived there (``t_recv``, or ``t``) and crosses the
  downlink the loop draws. Deterministic: equal to the in-process run bit for bit.
- :class:`RealtimeClock`: absolute wall deadlines ``t0 + k h / speed``; an answer taken in
  at step k leaves at ``t_k`` and applies from the first step at or after ``t_k + tau`` (the
  downlink's draw, so it is held ``tau / speed`` of wall time); a device silent past
  ``bus.watchdog`` is held at zero until it speaks again.

Both time the loop from the plant's own clock only (:meth:`PlantNode.first_answer`): the
first valid answer to a published frame, its arrival minus the frame's publication.

Both publish through the node (:meth:`PlantNode.publish`) and take its inbox
(:meth:`PlantNode.inputs`); neither touches the plant but through the loop.
"""

from __future__ import annotations

import time
from typing import Any

from plant_node.loop import Answer, Tick
from swingloop.bus.clock import prompt_callbacks, sleep_until
from swingloop.bus.errors import SwingloopError
from swingloop.bus.messages import Command, command_values
from swingloop.bus.rt import safe_point
from swingloop.bus.stats import count_and_should_report

PlantNode = Any  # plant_node.node.PlantNode (not imported: the node imports this module)


class NodeAbort(SwingloopError):
    """The run cannot go on (silent controller under the abort policy, too many overruns,
    a non-finite plant state)."""


class LockstepClock:
    """Step k waits until every active controller answered measurement k (re-publishing it,
    identically, after ``bus.resend_after``); a silent controller aborts the run or is held
    at zero (``bus.silent``)."""

    truth = False

    def __init__(self, node: PlantNode) -> None:
        self.node = node
        self.answered: dict[str, int] = {}  # the last measurement each device answered

    def before(self, k: int) -> None:
        now = time.monotonic_ns()
        self.node.timing.woke(now, now, now)  # no deadline: lateness 0, the rest timed
        self.node.closed_windows()

    def exchange(self, tick: Tick) -> list[Answer]:
        node = self.node
        x0 = time.monotonic_ns()
        try:
            node.publish(tick)
            expected: dict[str, dict[int, float]] = {}  # device -> {seq: arrival there}
            for dev, f in tick.inbox:
                if dev in node.active:
                    expected.setdefault(dev, {})[f.seq] = f.received
            if not expected:
                # nothing to wait for: still take in what arrived (each one counted)
                for dev, cmd, _ in node.inputs():
                    self._extra(dev, cmd, node.meas_seq - 1)
                return []
            # the downlink draws in message order: answers sorted, whatever order they came
            return sorted(self._await(expected, tick.t), key=lambda a: a.answers)
        finally:  # an aborting step is timed too
            node.timing.exchanged(x0, time.monotonic_ns())

    def _extra(self, dev: str, cmd: Command, seq: int) -> None:
        """A command that is not an awaited answer: a repeat, stale, or an answer to a
        frame this device never received (forged)."""
        node = self.node
        if dev in node.published and node.published[dev].get(cmd.answers) is None:
            node.stats.forged[dev] += 1
        elif cmd.answers == self.answered.get(dev) or cmd.answers >= seq:
            node.stats.duplicates[dev] += 1  # a repeat answer (after a re-publish)
        else:
            node.reject(dev, "stale", f"answers measurement {cmd.answers} while "
                        f"measurement {seq} is awaited")

    def _await(self, expected: dict[str, dict[int, float]], t: float) -> list[Answer]:
        """Wait for an answer to every frame delivered now (``expected``: device -> seqs)."""
        node, bus = self.node, self.node.scn.bus
        out: list[Answer] = []
        start = time.monotonic()
        resend_at = start + bus.resend_after
        while expected:
            now = time.monotonic()
            if now - start > bus.answer_timeout:
                self._silent(sorted(expected), min(min(s) for s in expected.values()), t)
                return out
            wait = max(1e-4, min(resend_at, start + bus.answer_timeout) - now)
            got = False
            for dev, cmd, recv_ns in node.inputs(timeout=wait):
                got = True
                seqs = expected.get(dev)
                if not seqs or cmd.answers not in seqs:
                    self._extra(dev, cmd, min(seqs) if seqs else node.meas_seq - 1)
                    continue
                t_sent = seqs.pop(cmd.answers)
                if not seqs:
                    del expected[dev]
                self.answered[dev] = cmd.answers
                node.first_answer(dev, cmd.answers, recv_ns)
                out.append(Answer(dev, cmd.answers, t_sent, command_values(dev, cmd)))
            if not got and time.monotonic() >= resend_at and node.sent_now:
                for pub, body in node.sent_now:  # identical payloads: idempotent
                    pub.put(body)
                node.stats.resent += 1
                resend_at = time.monotonic() + bus.resend_after
        return out

    def _silent(self, devices: list[str], seq: int, t: float) -> None:
        node, bus = self.node, self.node.scn.bus
        for dev in devices:
            node.stats.silent.append(dev)
            node.event("silent", f"{dev} controller did not answer measurement {seq} "
                       f"within {bus.answer_timeout} s", seq)
            if bus.silent == "abort":
                raise NodeAbort(f"the {dev} controller did not answer measurement {seq} "
                                f"(awaited at t = {t:.6f} s) within {bus.answer_timeout} s")
            node.log(f"plant: {dev} controller silent: its device is held at zero")
            node.active.discard(dev)
            node.loop.mute(dev)

    def after(self, tick: Tick, clamped: tuple[str, ...]) -> None:
        self.node.after(tick, clamped)
        safe_point()  # lockstep: no deadline, any point between steps is safe


class RealtimeClock:
    """Absolute wall deadlines ``t0 + k h / speed``; each step applies the newest command
    that has arrived per device; a device silent past ``bus.watchdog`` is held at zero
    until its controller speaks again."""

    truth = False

    def __init__(self, node: PlantNode) -> None:
        self.node = node
        bus, h = node.scn.bus, node.scn.sim.step
        self.dt_ns = h / node.speed * 1e9
        self.thr_ns = bus.overrun_threshold * 1e9
        self.watchdog_ns = bus.watchdog / node.speed * 1e9
        self.spin_ns = int(bus.spin * 1e9)
        self.last: dict[str, int] = {}  # newest measurement answered, per device
        self.tripped: set[str] = set()
        self.t0 = time.monotonic_ns()
        self.now = self.t0
        self.last_rx = {d: self.t0 for d in node.devices}
        prompt_callbacks()

    def before(self, k: int) -> None:
        node, bus, timing = self.node, self.node.scn.bus, self.node.timing
        entered = time.monotonic_ns()
        deadline = self.t0 + int(k * self.dt_ns)
        sleep_until(deadline, self.spin_ns)
        self.now = time.monotonic_ns()
        late = timing.woke(deadline, self.now, entered)
        node.closed_windows()
        if late > self.thr_ns:
            n_rep = count_and_should_report(node.stats.overrun_reports, "overrun")
            if n_rep:
                node.event("overrun", f"step {k} started {late / 1e6:.2f} ms late "
                           f"(#{n_rep})", late / 1e9)
            if timing.overruns > bus.max_overruns and bus.overrun_policy == "abort":
                raise NodeAbort(f"{timing.overruns} overruns beyond "
                                f"{bus.overrun_threshold * 1e3:g} ms (max_overruns = "
                                f"{bus.max_overruns})")

    def exchange(self, tick: Tick) -> list[Answer]:
        x0 = time.monotonic_ns()
        try:
            self._exchange(tick)
            return []  # the answers went through the downlink here, as they came
        finally:  # an aborting step is timed too
            self.node.timing.exchanged(x0, time.monotonic_ns())

    def _exchange(self, tick: Tick) -> None:
        """Publish, then take in every fresh answer: it leaves at this grid instant and
        crosses the downlink (lost there, or queued to apply ``tau`` later); only an answer
        that crossed counts as the controller heard by the device (the watchdog)."""
        node, loop = self.node, self.node.loop
        node.publish(tick)
        heard: set[str] = set()
        for dev, cmd, recv_ns in node.inputs():
            seen = self.last.get(dev, -1)
            if cmd.answers <= seen:
                node.stats.stale[dev] += 1
                continue
            if not node.first_answer(dev, cmd.answers, recv_ns):
                continue  # answers a frame never delivered to it: counted as forged
            if seen >= 0 and cmd.answers > seen + 1:  # frames it had and did not answer
                pub = node.published[dev]
                node.skipped(dev, sum(pub.get(j) is not None
                                      for j in range(seen + 1, cmd.answers)))
            self.last[dev] = cmd.answers
            a = Answer(dev, cmd.answers, tick.t, command_values(dev, cmd))
            tau = loop.transit(a)
            if tau is None:
                continue  # lost by the downlink (counted by the channel)
            heard.add(dev)
            if dev in self.tripped:
                self.tripped.discard(dev)
                loop.unmute(dev)
                node.event("resumed", f"{dev} commands again at t = {tick.t:.6f} s")
            loop.enqueue(a, tau)
        for dev in node.devices:
            if dev in heard:
                self.last_rx[dev] = self.now
            elif dev not in self.tripped and self.now - self.last_rx[dev] > self.watchdog_ns:
                self._trip(dev, tick.t)

    def _trip(self, dev: str, t: float) -> None:
        node = self.node
        self.tripped.add(dev)
        node.stats.watchdog[dev] += 1
        node.loop.mute(dev)
        node.event("watchdog", f"{dev} silent for more than {node.scn.bus.watchdog * 1e3:g} "
                   f"ms at t = {t:.6f} s: device set to zero", t)
        node.log(f"plant: watchdog: {dev} silent, device set to zero at t = {t:.3f} s")

    def after(self, tick: Tick, clamped: tuple[str, ...]) -> None:
        self.node.after(tick, clamped)
        # a young-generation collection (gc = "frozen") only with half a step of slack left
        if self.t0 + (tick.k + 1) * self.dt_ns - time.monotonic_ns() > self.dt_ns / 2:
            safe_point()
