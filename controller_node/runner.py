"""One answer path for every mode: frame -> law.step -> reply (-> command message).

The in-process engine, the controller node (lockstep and realtime), replay and the
conformance check all answer a measurement through :meth:`Runner.answer`; only what they do
with the reply differs (hand it to the plant loop, publish it, compare it with a
recording). A controller only answers: the channel back to the plant is the plant's (it
draws the downlink for each answer it takes in, ``plant_node.loop``), in every mode.

Guarded: a law whose step raises, returns the wrong number of values or a non-finite value
raises :class:`LawError` naming the law, the device and the measurement, and the runner's
state is left as it was (the node counts and reports it; the in-process mode stops).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from controller_node.law import Law, LawError, make_law
from swingloop.bus.devices import device as device_row
from swingloop.bus.memory import MemoryProbe
from swingloop.bus.messages import (
    Command,
    Estimate,
    Frame,
    Measurement,
    MessageError,
    command_type,
    decode,
    encode,
    frame_of,
    make,
)
from swingloop.bus.scenario import Scenario
from swingloop.bus.stats import Histogram, count_reject

NO_ESTIMATE = (0.0, 0.0, True)


class Reply(NamedTuple):
    """A law's answer to one measurement."""

    device: str
    answers: int  # seq of the measurement
    t_meas: float  # its timestamp, simulated s
    values: tuple[float, ...]  # the device's command fields, table order
    estimate: Any  # (delta rad, omega rad/s, valid): the law's triple


class Runner:
    """A device's law with its state."""

    def __init__(self, scn: Scenario, device: str, *, law: str | None = None,
                 record: bool = False) -> None:
        self.row = device_row(device)
        self.device = self.row.name
        self.name, self.law = make_law(scn, device, law)
        self.state = self.law.initial_state()
        self.dt = scn.sim.control_period
        self.last_seq = -1
        self.n_fields = len(self.row.fields)
        self.history: list[tuple[float, float, float, bool]] | None = [] if record else None

    def compute(self, frame: Frame) -> tuple[Any, tuple[float, ...], Any]:
        """(new state, command, estimate) for one frame; LawError when the law fails.

        The law's ``dt`` is the time since the frame it last used: the reporting period
        times the seq gap (a frame lost or dropped as stale widens it)."""
        gap = frame.seq - self.last_seq if 0 <= self.last_seq < frame.seq else 1
        try:
            out = self.law.step(self.state, frame, self.dt * gap)
            state, values = out[0], tuple(out[1])
            est = out[2] if len(out) > 2 and out[2] is not None else NO_ESTIMATE
        except LawError:
            raise
        except Exception as e:  # noqa: BLE001 - any failure of user code is named, not fatal
            raise LawError(f"law {self.name!r} driving {self.device}: step raised "
                           f"{type(e).__name__}: {e} on measurement {frame.seq} "
                           f"(t = {frame.t:.6f} s)") from e
        if len(values) != self.n_fields:
            want = self.row.field_names
            raise LawError(f"law {self.name!r} driving {self.device}: returned {len(values)} "
                           f"value(s); the {self.device} command has {len(want)} "
                           f"({', '.join(want)})")
        try:  # one C call on the hot path; the slow path names the culprit
            fine = math.isfinite(sum(values) + est[0] + est[1])
        except TypeError:
            fine = False
        if not fine:
            self._name_the_bad_value(values, est, frame)
        return state, values, est

    def _name_the_bad_value(self, values: tuple[Any, ...], est: Any, frame: Frame) -> None:
        for name, v in zip((*self.row.field_names, "delta", "omega"), (*values, *est[:2]),
                           strict=True):
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise LawError(f"law {self.name!r} driving {self.device}: {name} = {v!r} "
                               f"is not finite on measurement {frame.seq} "
                               f"(t = {frame.t:.6f} s)")

    def warm_up(self, frame: Frame) -> None:
        """Run the law once on ``frame`` from a fresh state and forget the result (the
        state and the history are untouched): first-call costs (imports, caches,
        allocations) are paid before the run, not on its first measurement (about 5 ms
        measured here, more with locked memory). The state is made afresh afterwards: a law
        that keeps state of its own (an FMU) is reset by its ``initial_state()``."""
        with contextlib.suppress(LawError):
            self.state = self.law.initial_state()
            try:
                self.compute(frame)
            finally:
                self.state = self.law.initial_state()

    def answer(self, frame: Frame) -> Reply:
        state, values, est = self.compute(frame)
        self.state = state
        self.last_seq = frame.seq
        if self.history is not None:
            self.history.append((frame.t, est[0], est[1], bool(est[2])))
        return Reply(self.device, frame.seq, frame.t, values, est)


def command_message(reply: Reply, *, seq: int) -> Command:
    """The wire command for a reply."""
    fields = {f: float(v) for f, v in zip(device_row(reply.device).field_names, reply.values,
                                          strict=True)}  # numpy scalars too
    e = reply.estimate
    return make(command_type(reply.device), seq=seq, t=reply.t_meas, answers=reply.answers,
                estimate=Estimate(delta=float(e[0]), omega=float(e[1]), valid=bool(e[2])),
                **fields)


@dataclass
class AnswerStats:
    received: int = 0
    gaps: int = 0  # measurements never seen (seq jumps)
    duplicates: int = 0
    rejected: Counter = field(default_factory=Counter)
    reject_examples: dict[str, list[str]] = field(default_factory=dict)
    sent: int = 0
    step_ns: Histogram = field(default_factory=Histogram)  # the law's step, fixed memory


class Answerer:
    """A controller's whole answer path on payloads, without transport: decode the
    measurement, drop stale ones, answer a repeat (a lockstep re-publish) with the cached
    reply, run the runner (a failing law is rejected and counted, its state untouched),
    encode the command. The controller node, replay and the conformance check share it.

    ``report(where, reason, n, detail)`` is called for the rejections worth reporting (the
    first 100 of a kind, then every 1000th); the counters stay exact.
    """

    def __init__(self, runner: Runner, *, clock: str,
                 report: Callable[[str, str, int, str], None] | None = None) -> None:
        self.runner, self.clock, self.report = runner, clock, report
        self.stats = AnswerStats()
        self.memory = MemoryProbe()
        self.memory.start()
        self.last_seq = -1
        self.last_answer: bytes | None = None
        self.cmd_seq = 0

    def reject(self, where: str, reason: str, detail: str) -> None:
        n = count_reject(self.stats.rejected, self.stats.reject_examples, f"{where}:{reason}",
                         detail)
        if n and self.report is not None:
            self.report(where, reason, n, detail)

    def handle(self, payload: bytes) -> bytes | None:
        """One measurement payload -> the command payload answering it, or None."""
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
                return self.last_answer  # the plant re-asked: answer again, identically
            return None
        t0 = time.perf_counter_ns()
        try:
            reply = self.runner.answer(frame_of(m))
        except LawError as e:
            # a frame the law cannot use (e.g. a degenerate phasor), or a failing law
            self.reject("measurement", "law_error", str(e))
            return None
        self.stats.step_ns.add(time.perf_counter_ns() - t0)
        if self.last_seq >= 0 and m.seq > self.last_seq + 1:
            self.stats.gaps += m.seq - self.last_seq - 1
        self.last_seq = m.seq
        self.stats.received += 1
        self.memory.count(self.stats.received)
        msg = command_message(reply, seq=self.cmd_seq)
        self.cmd_seq += 1
        self.last_answer = encode(msg)
        return self.last_answer


__all__ = ["Answerer", "Law", "LawError", "Reply", "Runner", "command_message"]
