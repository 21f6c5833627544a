"""One graded run: the kit's lockstep clock (publishes each measurement, waits, probes
re-publish, gap and late re-publish) and the record of every answer it saw."""

from __future__ import annotations

import json
import statistics
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from plant_node.loop import Answer as LoopAnswer
from plant_node.loop import PlantLoop, Tick, drive
from swingloop.bus.channel import is_ideal
from swingloop.bus.devices import device as device_row
from swingloop.bus.errors import ParameterError
from swingloop.bus.messages import (
    FRAME_FIELDS,
    STATUS_FIELDS,
    Command,
    Frame,
    Measurement,
    MessageError,
    command_type,
    command_values,
    decode,
    encode,
    make,
)
from swingloop.bus.scenario import Scenario, UplinkParams
from swingloop.bus.stats import Histogram, count_reject
from swingloop.check.base import (
    DRAIN_S,
    EARLY_SAMPLES,
    GAP_AT,
    LATE_AFTER,
    LATE_OLD,
    MAX_UNANSWERED_IN_A_ROW,
    MIN_MEASUREMENTS,
    REPEAT_AT,
    Options,
    Stop,
)
from swingloop.check.endpoints import Controller
from swingloop.external import peek

# -- what one run records ---------------------------------------------------------------------


@dataclass
class MeasInfo:
    seq: int
    t: float
    wall_ns: int
    fault: bool
    payload: bytes


@dataclass
class Answer:
    """The payload taken as the reply to one measurement (valid or not)."""

    seq: int  # the measurement it was taken for
    body: bytes
    cmd: Command | None  # decoded and answering ``seq``; None otherwise
    latency_ns: int
    problems: list[str]

    @property
    def valid(self) -> bool:
        return self.cmd is not None and not self.problems

    @property
    def finite(self) -> bool:
        """Answered with numbers only (whatever else is wrong with it)."""
        return "non_finite" not in self.problems


@dataclass
class RunRecord:
    device: str
    meas: dict[int, MeasInfo] = field(default_factory=dict)
    published: Counter = field(default_factory=Counter)  # per seq, re-publishes included
    received: Counter = field(default_factory=Counter)  # payloads attributed to each seq
    replies: dict[int, Answer] = field(default_factory=dict)
    repeats: dict[int, list[tuple[bytes, Command | None]]] = field(default_factory=dict)
    doubles: dict[int, int] = field(default_factory=dict)  # seq -> answers beyond published
    late: list[tuple[int, int]] = field(default_factory=list)  # (answered, while asked)
    unanswered: list[tuple[int, str]] = field(default_factory=list)
    violations: dict[str, list[str]] = field(default_factory=dict)
    violation_count: Counter = field(default_factory=Counter)
    payloads: int = 0
    withheld: int | None = None
    late_probe: int | None = None
    late_before: int = 0  # repeat answers to it before the late probe (re-publish replies)
    repeat_probes: list[tuple[int, str | None]] = field(default_factory=list)  # (seq, error)
    stop: Stop | None = None

    def violate(self, reason: str, detail: str) -> None:
        count_reject(self.violation_count, self.violations, reason, detail)

    def commands(self) -> dict[int, tuple[float, ...]]:
        """The device's fields of every valid reply, by measurement seq."""
        return {s: command_values(self.device, a.cmd)
                for s, a in sorted(self.replies.items()) if a.valid and a.cmd is not None}

    def valid_replied(self) -> dict[int, tuple[str, ...]]:
        """What every valid reply said, by measurement seq."""
        return {s: reply_key(self.device, a.body) for s, a in sorted(self.replies.items())
                if a.valid}

    def replied(self) -> dict[int, tuple[str, ...]]:
        """What every reply said (valid or not, see :func:`reply_key`), by measurement seq."""
        return {s: reply_key(self.device, a.body) for s, a in sorted(self.replies.items())}

    def latencies(self) -> list[int]:
        return [a.latency_ns for a in self.replies.values()]


def reply_key(device: str, body: bytes) -> tuple[str, ...]:
    """(answers, t, the device's fields) of a payload as written, parsed leniently (repr'd,
    so NaN equals NaN): what a repeat and a second run must reproduce."""
    try:
        d = json.loads(body)
    except (ValueError, UnicodeDecodeError):
        return ("not JSON", repr(body))
    if not isinstance(d, dict):
        return ("not an object", repr(d))
    names = ("answers", "t", *device_row(device).field_names)
    return tuple(f"{n}={d.get(n)!r}" for n in names)


def _changed(a: bytes, b: bytes) -> str:
    """Which top-level fields of two JSON payloads differ (or that the bytes do)."""
    try:
        x, y = json.loads(a), json.loads(b)
    except ValueError:
        return "the bytes differ"
    if not (isinstance(x, dict) and isinstance(y, dict)):
        return "the bytes differ"
    keys = [k for k in dict.fromkeys([*x, *y]) if x.get(k) != y.get(k)]
    return (", ".join(f"{k} {x.get(k)!r} -> {y.get(k)!r}" for k in keys)
            or "the same fields, other bytes (key order or spacing)")


def _strict(device: str, body: bytes) -> tuple[Command | None, tuple[str, str] | None]:
    try:
        return decode(command_type(device), body), None
    except MessageError as e:
        reason, text = e.reason, str(e)
        if reason == "json" and any(tok in body for tok in (b"NaN", b"Infinity")):
            reason = "non_finite"
            text += " (the payload holds NaN or Infinity: non-finite numbers are not JSON)"
        return None, (reason, text)


# -- the clock: the kit as the lockstep plant ---------------------------------------------------


class CheckClock:
    """Lockstep over an endpoint: publish each measurement, wait (bounded) for its answer,
    re-publish it after ``resend_after`` like a lockstep plant, run the probes."""

    truth = False

    def __init__(self, ep: Any, scn: Scenario, device: str, rec: RunRecord, opts: Options,
                 *, probes: bool = True, watch_latency: bool = True) -> None:
        self.ep, self.scn, self.device, self.rec, self.opts = ep, scn, device, rec, opts
        self.probes, self.watch_latency = probes, watch_latency
        self.resend_after = scn.bus.resend_after
        self.unanswered_run = 0
        self.fault_frames = 0
        self.fault_probe: int | None = None
        self._wall = 0

    def before(self, k: int) -> None:
        pass

    def after(self, tick: Tick, clamped: tuple[str, ...]) -> None:
        pass

    def exchange(self, tick: Tick) -> list[LoopAnswer]:
        f = tick.frame
        if f is None:
            return []
        info = self._measurement(f, tick.fault)
        if self.probes and f.seq == GAP_AT:
            self.rec.withheld = f.seq
            return []
        ans = self.ask(info)
        if self.probes:
            self._probes(info, ans)
        if ans is None or not ans.valid or ans.cmd is None:
            return []
        c = ans.cmd  # it leaves when its frame arrived; the loop draws the downlink
        return [LoopAnswer(self.device, c.answers, f.received, command_values(self.device, c))]

    def _measurement(self, f: Frame, fault: bool) -> MeasInfo:
        self._wall = max(time.time_ns(), self._wall + 1)  # distinct: answers are told apart
        values = {n: getattr(f, n) for n in FRAME_FIELDS}
        values.update(zip(STATUS_FIELDS, f.u, strict=True))
        payload = encode(make(Measurement, seq=f.seq, t=f.t, wall_ns=self._wall, **values))
        info = MeasInfo(f.seq, f.t, self._wall, fault, payload)
        self.rec.meas[f.seq] = info
        return info

    # -- waiting and telling payloads apart ---------------------------------------------------

    def ask(self, info: MeasInfo) -> Answer | None:
        rec, ep = self.rec, self.ep
        pub_ns = self._publish(info.seq)
        start = time.monotonic()
        deadline, resend_at = start + self.opts.timeout, start + self.resend_after
        while info.seq not in rec.replies:
            now = time.monotonic()
            if now >= deadline:
                return self._silent(info)
            got = ep.receive(min(deadline, resend_at, now + 0.1) - now)
            if got is not None:
                self.classify(got[0], got[1], info.seq, pub_ns)
                continue
            if not ep.waits:  # a law answers within publish(): nothing more will come
                return self._silent(info)
            self._alive(info.seq)
            if time.monotonic() >= resend_at:
                self._publish(info.seq)  # identical bytes, as the lockstep plant does
                resend_at = time.monotonic() + self.resend_after
        self.unanswered_run = 0
        ans = rec.replies[info.seq]
        self._watch_latency(info.seq)
        return ans

    def _publish(self, seq: int) -> int:
        self.rec.published[seq] += 1
        return self.ep.publish(self.rec.meas[seq].payload)

    def _alive(self, seq: int) -> None:
        why = self.ep.exited()
        if why:
            raise Stop("crash", f"{why} (while measurement {seq} was awaited)", seq)

    def _silent(self, info: MeasInfo) -> None:
        self._alive(info.seq)
        waited = (f"within {self.opts.timeout:g} s (re-published every "
                  f"{self.resend_after:g} s)" if self.ep.waits else "")
        why = f"measurement {info.seq} (t = {info.t:.3f} s) not answered {waited}".rstrip()
        why += f": {self.ep.why_silent()}"
        self.rec.unanswered.append((info.seq, why))
        self.unanswered_run += 1
        if self.unanswered_run >= MAX_UNANSWERED_IN_A_ROW:
            raise Stop("unanswered", f"{why}; run stopped after {self.unanswered_run} "
                       "unanswered measurements in a row", info.seq)
        return None

    def _watch_latency(self, seq: int) -> None:
        """Every EARLY_SAMPLES answers: stop a run whose median latency over the last
        EARLY_SAMPLES exceeds twice the bound (it would fail anyway, slowly)."""
        n = len(self.rec.replies)
        if not self.watch_latency or n % EARLY_SAMPLES:
            return
        last = [a.latency_ns for a in list(self.rec.replies.values())[-EARLY_SAMPLES:]]
        med = statistics.median(last) * 1e-9
        if med > 2 * self.opts.latency_bound:
            raise Stop("slow", f"median answer latency {med * 1e3:.1f} ms over answers "
                       f"{n - EARLY_SAMPLES + 1}-{n} exceeds twice the p90 bound "
                       f"({2 * self.opts.latency_bound * 1e3:g} ms): run stopped at "
                       f"measurement {seq}", seq)

    def pump(self, until: Callable[[], bool], wait: float) -> None:
        """Take in payloads (no measurement outstanding) until ``until()`` or ``wait`` s."""
        deadline = time.monotonic() + wait
        while not until():
            left = deadline - time.monotonic()
            if left <= 0:
                return
            got = self.ep.receive(min(left, 0.1))
            if got is not None:
                self.classify(got[0], got[1], None, 0)
            elif not self.ep.waits:
                return

    def classify(self, body: bytes, recv_ns: int, outstanding: int | None, pub_ns: int
                 ) -> None:
        """Attribute one command payload by the ``answers`` it claims: the reply to the
        outstanding measurement, a repeat answer to an earlier one (expected after a
        re-publish, else an answer too many), a late answer, or a stray."""
        rec = self.rec
        rec.payloads += 1
        j = peek(body)
        cmd, err = _strict(self.device, body)
        if outstanding is not None and j == outstanding:
            self._reply(outstanding, body, cmd, err, recv_ns - pub_ns)
            return
        if j is not None and j in rec.meas and j in rec.replies:
            self._again(j, body, cmd, err, j)
            return
        if j is not None and j in rec.meas and j != rec.withheld:
            rec.received[j] += 1
            rec.late.append((j, -1 if outstanding is None else outstanding))
            self._violate_decode(f"a late answer to measurement {j}", err)
            return
        last = max(rec.meas) if rec.meas else -1
        names = (f"answers measurement {j}, never published (last published: {last})"
                 if j is not None else "names no measurement (answers missing or not an "
                 "integer)")
        if outstanding is None:
            rec.violate("answers", f"a command that {names}")
            self._violate_decode(f"a command answering {j!r}", err)
            return
        # in lockstep it can only be an attempt at the measurement outstanding
        rec.violate("answers", f"the answer to measurement {outstanding} {names}")
        self._reply(outstanding, body, None, err, recv_ns - pub_ns, problems=["answers"])

    def _again(self, j: int, body: bytes, cmd: Command | None, err: tuple[str, str] | None,
               says: int | None) -> None:
        """Another answer to measurement ``j`` (its ``answers`` says ``says``): a repeat if
        ``j`` was published again since, else an answer too many."""
        rec = self.rec
        if says != j:
            rec.violate("answers", f"a repeat answer to measurement {j}: answers = {says!r}")
        rec.received[j] += 1
        if rec.received[j] > rec.published[j]:
            rec.doubles[j] = rec.received[j] - rec.published[j]
        else:
            rec.repeats.setdefault(j, []).append((body, cmd))
        self._violate_decode(f"a repeat answer to measurement {j}", err)

    def _violate_decode(self, where: str, err: tuple[str, str] | None) -> None:
        if err is not None:
            self.rec.violate(err[0], f"{where}: {err[1]}")

    def _reply(self, seq: int, body: bytes, cmd: Command | None,
               err: tuple[str, str] | None, latency: int, problems: list[str] | None = None
               ) -> None:
        rec, m = self.rec, self.rec.meas[seq]
        rec.received[seq] += 1
        problems = list(problems or [])
        if err is not None:
            self._violate_decode(f"the answer to measurement {seq}", err)
            problems.append(err[0])
        elif cmd is not None and not problems:
            problems += self._semantics(seq, m, cmd)
        rec.replies[seq] = Answer(seq, body, cmd if not problems else None, latency, problems)

    def _semantics(self, seq: int, m: MeasInfo, cmd: Command) -> list[str]:
        rec, out = self.rec, []
        where = f"the answer to measurement {seq}"
        if cmd.answers != seq:
            rec.violate("answers", f"{where}: answers = {cmd.answers}, not the measurement "
                        f"asked ({seq})" + ("" if cmd.answers in rec.meas else
                                            "; no such measurement was published"))
            out.append("answers")
        if cmd.t != m.t:
            rec.violate("t", f"{where}: t = {cmd.t!r}, not the measurement's t ({m.t!r})")
            out.append("t")
        return out

    # -- probes --------------------------------------------------------------------------------

    def _probes(self, info: MeasInfo, ans: Answer | None) -> None:
        if info.fault:
            self.fault_frames += 1
        if info.seq == REPEAT_AT or (info.fault and self.fault_frames == 3
                                     and self.fault_probe is None):
            if info.fault:
                self.fault_probe = info.seq
            self._probe_repeat(info, ans)
        if info.seq == LATE_AFTER:
            self.rec.late_probe = LATE_OLD
            self.rec.late_before = len(self.rec.repeats.get(LATE_OLD, []))
            self._publish(LATE_OLD)  # its answer, if any, is taken in with the next ones

    def _probe_repeat(self, info: MeasInfo, ans: Answer | None) -> None:
        rec, seq = self.rec, info.seq
        if ans is None or not ans.valid:
            return  # nothing valid to re-ask: answers-every-measurement, wire-contract say so
        before = len(rec.repeats.get(seq, []))
        self._publish(seq)
        self.pump(lambda: len(rec.repeats.get(seq, [])) > before, self.opts.timeout)
        got = rec.repeats.get(seq, [])[before:]
        if not got:
            self._alive(seq)
            rec.repeat_probes.append((seq, f"measurement {seq} re-published: no answer "
                                           f"within {self.opts.timeout:g} s"))
            return
        a, b = reply_key(self.device, ans.body), reply_key(self.device, got[0][0])
        if a != b:
            why = f"answered {', '.join(b)} instead of {', '.join(a)}"
        elif got[0][0] != ans.body:  # the same command, but not the cached message
            why = ("the same command, but not the cached reply byte for byte (the law ran "
                   f"again?): {_changed(ans.body, got[0][0])}")
        else:
            why = None
        rec.repeat_probes.append((seq, None if why is None else
                                  f"measurement {seq} re-published: {why}"))


# -- one run -------------------------------------------------------------------------------------


@dataclass
class Run:
    record: RunRecord
    loop: PlantLoop | None
    clock: CheckClock | None
    compute_ns: Histogram | None
    transport_ns: list[int] | None
    wall_s: float
    cpu_ns: int | None = None  # the controller's processes' on-CPU time during the run
    exit: tuple[int | None, float] | None = None  # (code, wall s) after the end; None: a law


def graded_run(ctl: Controller, scn: Scenario, opts: Options, *, transport: bool) -> Run:
    """One lockstep run with the probes; raises ExternalError if the process never
    connects."""
    rec = RunRecord(ctl.device)
    t0 = time.perf_counter()
    with ctl.open(scn, opts.startup_timeout) as ep:
        loop = PlantLoop(scn, devices=(ctl.device,))
        clock = CheckClock(ep, scn, ctl.device, rec, opts)
        n = int(round(opts.duration / scn.sim.step))
        cpu0 = ep.cpu_ns()
        try:
            drive(loop, n, clock)
        except Stop as e:
            rec.stop = e
        cpu1 = ep.cpu_ns()
        clock.pump(lambda: False, DRAIN_S if ep.waits else 0.0)
        trans = ep.transport_ns() if transport and rec.stop is None else None
        clock.pump(lambda: False, 0.0)
        ep.finish(max(rec.meas) if rec.meas else 0)
        cpu = cpu1 - cpu0 if cpu0 is not None and cpu1 is not None else None
        return Run(rec, loop, clock, ep.compute_ns(), trans, time.perf_counter() - t0, cpu,
                   ep.exit)


def fault_note(scn: Scenario, kscn: Scenario) -> str:
    """Why the graded run is not the scenario as given (empty when it is): a moved fault,
    an uplink made ideal."""
    f, g = scn.fault, kscn.fault
    notes = []
    if not (f.enabled and (f.t_fault, f.clear) == (g.t_fault, g.clear)):
        was = (f"the scenario's fault at {f.t_fault:g} s cleared after {f.clear:g} s"
               if f.enabled else "the scenario has no fault")
        notes.append(f"fault moved to {g.t_fault:g}-{g.t_fault + g.clear:g} s: {was}, which "
                     f"does not fit a {kscn.sim.duration:g} s graded run with a 10 % margin "
                     "at its end (--duration lengthens the run; cct uses the scenario's own "
                     "fault)")
    dev = kscn.control.device_list[0]
    if not is_ideal(scn.channel(dev, "up")) and is_ideal(kscn.channel(dev, "up")):
        notes.append(f"the {dev} uplink made ideal for the lockstep runs (their probes need "
                     "every frame, on plant/measurement); the downlink stays the scenario's; "
                     "--clock realtime runs the scenario's impaired uplink (the frames on "
                     f"{dev}/measurement, SWINGLOOP_FRAMES)")
    return "; ".join(notes)


def kit_scenario(scn: Scenario, ctl: Controller, duration: float, *,
                 keep_uplink: bool = False) -> Scenario:
    """The scenario of a graded run: the device in the loop (with the law), the run's
    duration, and a fault that is on and cleared within it (moved to 0.1 duration, and
    shortened, when the scenario's does not fit)."""
    ch: dict[str, Any] = {"control__devices": ctl.device, "sim__duration": duration,
                          "fault__enabled": True}
    if ctl.law is not None:
        ch[f"control__{ctl.device}"] = ctl.law
    f = scn.fault
    margin = 0.1 * duration
    if not f.enabled or f.t_fault + f.clear > duration - margin or f.clear <= 0:
        ch["fault__t_fault"] = margin
        ch["fault__clear"] = min(f.clear, 0.5 * duration) if f.clear > 0 else 0.2 * duration
    if not keep_uplink and not is_ideal(scn.channel(ctl.device, "up")):  # probes: every frame
        scn = scn.replace(uplink=UplinkParams(),
                          channels=tuple(c for c in scn.channels if c[0] != "uplink"))
    out = scn.replace(**ch)
    n_meas = int(duration / out.sim.control_period + 1e-9) + 1
    if n_meas < MIN_MEASUREMENTS:
        raise ParameterError(f"duration = {duration!r} s gives {n_meas} measurements at "
                             f"sim.control_period = {out.sim.control_period!r} s; the checks "
                             f"need at least {MIN_MEASUREMENTS}")
    return out
