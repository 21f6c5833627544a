"""The conformance kit: run one controller against the plant in lockstep and grade it.

A controller is either a Python law (a registered name or ``module:Class``, answered through
the controller node's own :class:`~controller_node.runner.Answerer`) or an external process
(started by :class:`~swingloop.external.ExternalController` on a private loopback router).
The kit plays the lockstep plant: it drives :class:`~plant_node.loop.PlantLoop` through a
clock of its own that publishes each measurement, waits (bounded) for the answer, and hands
valid answers to the loop as deliveries. A short run (default 1 s of simulated time) with a
fault in it is graded by these checks, each with a name, a status and a detail line:

- ``starts``: the law builds, or the process starts and declares its liveliness token;
- ``answers-every-measurement``: every published measurement gets an answer within
  ``timeout`` (the run stops after :data:`MAX_UNANSWERED_IN_A_ROW` unanswered in a row);
- ``wire-contract``: every command payload decodes strictly (schema version, non-finite
  values, missing or unknown fields, types) and answers the measurement that was asked,
  echoing its ``meas_wall_ns`` and ``t_meas`` (``t_apply`` not before ``t_meas``);
- ``one-answer-each``: no measurement is answered more often than it was published;
- ``republish``: a measurement published again (identical bytes, as a lockstep plant does
  after ``bus.resend_after``), once before and once during the fault, gets the same reply;
- ``deterministic``: a second run, with a fresh controller, gives identical commands;
- ``fault-frames``: every fault-on measurement is answered, with finite values;
- ``sequence-gap``: after measurement 19, measurement 20 is withheld: 21 is answered;
- ``late-republish``: measurement 25 is re-published after 30: nothing crashes and 31 is
  answered (the robustness checks judge "answered" and "finite"; every other defect of a
  payload is the wire contract's, so one defect fails one check);
- ``answers-in-time``: answer latency p90 within ``latency_bound`` (default
  :data:`LATENCY_P90_BOUND_S`, generous: a lockstep answer normally takes well under a
  millisecond), split into the controller's compute and the transport (Python laws: the
  Answerer's step times; external processes: an echo round trip over the same router,
  compute = latency - transport). A run whose median latency over any
  :data:`EARLY_SAMPLES` consecutive answers exceeds twice the bound is stopped early;
- ``within-rating``: the commands beyond the device rating are counted (the plant clamps
  them; a failure only with ``strict_rating``);
- ``cct`` (optional): the critical clearing time achieved against the uncontrolled one,
  on the scenario as given (a law: in-process :func:`~swingloop.studies.find_cct`; a
  process: bisection on lockstep runs through this harness, a fresh process each).

Payloads are told apart by ``answers`` and by the ``meas_wall_ns`` they echo (every
measurement's ``wall_ns`` is distinct), so a wrong ``answers`` is reported as such rather
than as a silence.

Every wait is bounded; nothing here parses command lines (see
``swingloop.commands.check_controller``).
"""

from __future__ import annotations

import json
import math
import queue
import statistics
import time
import xml.etree.ElementTree as ET
from collections import Counter, deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any

from bus.devices import device as device_row
from bus.errors import ParameterError, SwingloopError
from bus.messages import (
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
from bus.scenario import Scenario
from bus.stats import percentiles
from plant_node.loop import Delivery, PlantLoop, Tick, drive

PASS, FAIL, SKIP = "pass", "fail", "skip"

DEFAULT_DURATION_S = 1.0  # simulated time of a graded run
ANSWER_TIMEOUT_S = 2.0  # wall time to wait for one answer
MAX_UNANSWERED_IN_A_ROW = 3  # then the run stops (a silent controller fails in ~3 timeouts)
LATENCY_P90_BOUND_S = 0.050  # "answers in time": p90 of the answer latency (wall)
EARLY_SAMPLES = 20  # answers after which a clearly slow run (median > 2 bound) is stopped
STARTUP_TIMEOUT_S = 15.0  # wall time for an external process to declare its token
DRAIN_S = 0.3  # after a run: wait this long for late or duplicate answers
ECHO_ROUND_TRIPS = 200
MIN_MEASUREMENTS = 50  # the probes below need this many
DEFAULT_CCT_TOL_S = 1e-3
EXAMPLES_PER_REASON = 3

REPEAT_AT = 10  # re-published (identically) once answered
GAP_AT = 20  # withheld: the controller sees 19 then 21
LATE_AFTER, LATE_OLD = 30, 25  # once 30 is answered, 25 is published again

CHECKS = ("starts", "answers-every-measurement", "wire-contract", "one-answer-each",
          "republish", "deterministic", "fault-frames", "sequence-gap", "late-republish",
          "answers-in-time", "within-rating", "cct")


@dataclass(frozen=True)
class Options:
    """How the kit runs and grades (seconds are simulated unless they say wall)."""

    duration: float = DEFAULT_DURATION_S
    timeout: float = ANSWER_TIMEOUT_S  # wall
    latency_bound: float = LATENCY_P90_BOUND_S  # wall
    startup_timeout: float = STARTUP_TIMEOUT_S  # wall
    strict_rating: bool = False
    cct: bool = False
    cct_tol: float = DEFAULT_CCT_TOL_S
    cct_window: float | None = None  # default: the scenario's study.window

    def check(self) -> None:
        for name in ("duration", "timeout", "latency_bound", "startup_timeout", "cct_tol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} = {v!r} must be a finite number > 0")
        if self.cct_window is not None and not (math.isfinite(self.cct_window)
                                                and self.cct_window > 0):
            raise ParameterError(f"cct_window = {self.cct_window!r} must be a finite number "
                                 "> 0")


@dataclass
class Check:
    """One graded property."""

    name: str
    status: str  # pass, fail, skip
    detail: str
    data: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return self.status == PASS


def check(name: str, ok: bool, detail: str, **data: Any) -> Check:
    return Check(name, PASS if ok else FAIL, detail, data)


def skipped(name: str, why: str) -> Check:
    return Check(name, SKIP, f"not evaluated: {why}")


# -- the controller under test ----------------------------------------------------------------


class Stop(Exception):
    """Ends a graded run early: ``kind`` is unanswered, crash or slow."""

    def __init__(self, kind: str, detail: str, seq: int) -> None:
        super().__init__(detail)
        self.kind, self.detail, self.seq = kind, detail, seq


class LawEndpoint:
    """A Python law behind the controller node's answer path; answers synchronously."""

    waits = False  # nothing arrives later than publish() returns

    def __init__(self, scn: Scenario, device: str, law: str) -> None:
        from controller_node.runner import Answerer, Runner

        self.answerer = Answerer(Runner(scn, device, law=law), clock="lockstep",
                                 report=self._report)
        self.out: deque[tuple[bytes, int]] = deque()
        self.last_error: str | None = None
        self.crash: str | None = None

    def _report(self, where: str, reason: str, n: int, detail: str) -> None:
        self.last_error = detail

    def publish(self, payload: bytes) -> int:
        self.last_error = None
        t0 = time.monotonic_ns()
        try:
            out = self.answerer.handle(payload)
        except Exception as e:  # noqa: BLE001 - the answer path must never raise: graded
            self.crash = f"the answer path raised {type(e).__name__}: {e}"
            return t0
        if out is not None:
            self.out.append((out[0], time.monotonic_ns()))
        return t0

    def receive(self, timeout: float) -> tuple[bytes, int] | None:
        return self.out.popleft() if self.out else None

    def exited(self) -> str | None:
        return self.crash

    def why_silent(self) -> str:
        return self.last_error or "the law gave no answer"

    def compute_ns(self) -> list[int]:
        return list(self.answerer.stats.step_ns)

    def transport_ns(self) -> list[int] | None:
        return None

    def finish(self, last_seq: int) -> None:
        pass


class ExternalEndpoint:
    """An external process on a private router (its answers arrive on a queue)."""

    waits = True

    def __init__(self, ext: Any) -> None:
        self.ext = ext

    def publish(self, payload: bytes) -> int:
        return int(self.ext.publish(payload))

    def receive(self, timeout: float) -> tuple[bytes, int] | None:
        try:
            return self.ext.answers.get(timeout=max(0.0, timeout))
        except queue.Empty:
            return None

    def exited(self) -> str | None:
        proc = self.ext.proc
        if proc is None or proc.poll() is None:
            return None
        tail = self.ext.log_tail()
        return f"the controller process exited with code {proc.returncode}" + (
            f"; its output ends: {tail!r}" if tail else "")

    def why_silent(self) -> str:
        return "no answer"

    def compute_ns(self) -> list[int] | None:
        return None

    def transport_ns(self) -> list[int] | None:
        try:
            return echo_round_trips(self.ext, ECHO_ROUND_TRIPS)
        except SwingloopError:
            return None  # no estimate: the latency is reported whole

    def finish(self, last_seq: int) -> None:
        self.ext.end(last_seq)


@dataclass(frozen=True)
class Controller:
    """What is graded: a Python law (``law``) or a shell command (``command``)."""

    device: str
    law: str | None = None
    command: str | None = None

    def __post_init__(self) -> None:
        device_row(self.device)
        if self.law is None and self.command is None:
            raise ParameterError("name the controller to check: a Python law (--law NAME or "
                                 "package.module:Class) or an external command (-- CMD ...)")
        if self.law is not None and self.command is not None:
            raise ParameterError("a Python law and an external command: check one "
                                 "controller at a time")
        if self.command is not None and not self.command.strip():
            raise ParameterError("the external controller's command is empty")

    @property
    def kind(self) -> str:
        return "law" if self.law is not None else "external"

    @property
    def label(self) -> str:
        return f"law {self.law}" if self.law is not None else f"external `{self.command}`"

    @contextmanager
    def open(self, scn: Scenario, startup_timeout: float) -> Iterator[Any]:
        """An endpoint for one run: a fresh law, or a freshly started process."""
        if self.law is not None:
            yield LawEndpoint(scn, self.device, self.law)
            return
        from swingloop.external import ExternalController

        assert self.command is not None
        with ExternalController(self.device, self.command, scn, clock="lockstep",
                                startup_timeout=startup_timeout) as ext:
            yield ExternalEndpoint(ext)


# -- the transport estimate -------------------------------------------------------------------


def echo_round_trips(ext: Any, n: int, timeout: float = 0.5) -> list[int]:
    """Round trips (ns) of a small payload from the harness's router session to a client
    session on the same router and back: the transport part of an external answer (the
    echo runs in this process, so process wake-up of the controller counts as compute).
    Bounded: at most about 10 s however the echo fares."""
    from bus.session import config, open_session, publisher

    root = f"swingloop-check/{ext.run_id}"
    router = ext._session  # ExternalController keeps its router session private
    client = open_session(config("client", port=ext.port), retry_for=5.0)
    got: queue.Queue[tuple[bytes, int]] = queue.Queue()
    handles: list[Any] = []
    try:
        back = publisher(client, f"{root}/pong")
        handles.append(client.declare_subscriber(
            f"{root}/ping", lambda s: back.put(s.payload.to_bytes())))
        handles.append(router.declare_subscriber(
            f"{root}/pong", lambda s: got.put((s.payload.to_bytes(), time.monotonic_ns()))))
        ping = publisher(router, f"{root}/ping")
        handles.append(ping)
        return _ping(ping, got, n, timeout)
    finally:
        for h in handles:
            h.undeclare()
        client.close()


def _ping(ping: Any, got: queue.Queue[tuple[bytes, int]], n: int, timeout: float
          ) -> list[int]:
    out: list[int] = []
    warm = time.monotonic() + 5.0  # the echo's subscription may take a moment to propagate
    give_up = warm + 5.0
    i = 0
    while len(out) < n and time.monotonic() < give_up:
        tag = b"%d" % i
        i += 1
        t0 = time.monotonic_ns()
        ping.put(tag)
        deadline = time.monotonic() + (0.05 if not out else timeout)
        while True:
            try:
                body, t1 = got.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            if body == tag:
                out.append(t1 - t0)
                break
        if not out and time.monotonic() > warm:
            return out
    return out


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
    by_wall: dict[int, int] = field(default_factory=dict)  # measurement wall_ns -> seq
    payloads: int = 0
    withheld: int | None = None
    late_probe: int | None = None
    repeat_probes: list[tuple[int, str | None]] = field(default_factory=list)  # (seq, error)
    stop: Stop | None = None

    def violate(self, reason: str, detail: str) -> None:
        self.violation_count[reason] += 1
        ex = self.violations.setdefault(reason, [])
        if len(ex) < EXAMPLES_PER_REASON:
            ex.append(detail)

    def commands(self) -> dict[int, tuple[tuple[float, ...], float, bool]]:
        """(values, t_apply, delivered) of every valid reply, by measurement seq."""
        return {s: (command_values(self.device, a.cmd), a.cmd.t_apply, a.cmd.delivered)
                for s, a in sorted(self.replies.items()) if a.valid and a.cmd is not None}

    def replied(self) -> dict[int, tuple[str, ...]]:
        """What every reply said (valid or not, see :func:`reply_key`), by measurement seq."""
        return {s: reply_key(self.device, a.body) for s, a in sorted(self.replies.items())}

    def latencies(self) -> list[int]:
        return [a.latency_ns for a in self.replies.values()]


def _peek(body: bytes) -> tuple[int | None, int | None]:
    """(answers, meas_wall_ns) of a payload, without trusting it."""
    try:
        d = json.loads(body)
    except (ValueError, UnicodeDecodeError):
        return None, None
    if not isinstance(d, dict):
        return None, None
    a, w = d.get("answers"), d.get("meas_wall_ns")
    return (a if _is_int(a) else None), (w if _is_int(w) else None)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def reply_key(device: str, body: bytes) -> tuple[str, ...]:
    """(answers, the device's fields, t_apply, delivered) of a payload as written, parsed
    leniently (repr'd, so NaN equals NaN): what a repeat and a second run must reproduce."""
    try:
        d = json.loads(body)
    except (ValueError, UnicodeDecodeError):
        return ("not JSON", repr(body))
    if not isinstance(d, dict):
        return ("not an object", repr(d))
    names = ("answers", *device_row(device).field_names, "t_apply", "delivered")
    return tuple(f"{n}={d.get(n)!r}" for n in names)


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

    def exchange(self, tick: Tick) -> list[Delivery]:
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
        c = ans.cmd
        return [Delivery(self.device, c.answers, c.t_apply, command_values(self.device, c))]

    def _measurement(self, f: Frame, fault: bool) -> MeasInfo:
        self._wall = max(time.time_ns(), self._wall + 1)  # distinct: answers are told apart
        values = {n: getattr(f, n) for n in FRAME_FIELDS}
        values.update(zip(STATUS_FIELDS, f.u, strict=True))
        payload = encode(make(Measurement, seq=f.seq, t=f.t, wall_ns=self._wall, **values))
        info = MeasInfo(f.seq, f.t, self._wall, fault, payload)
        self.rec.meas[f.seq] = info
        self.rec.by_wall[self._wall] = f.seq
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
        """Attribute one command payload: the reply to the outstanding measurement (it
        names it or echoes its wall clock), a repeat answer to an earlier one (expected
        after a re-publish, else an answer too many), a late answer, or a stray."""
        rec = self.rec
        rec.payloads += 1
        j, w = _peek(body)
        cmd, err = _strict(self.device, body)
        if outstanding is not None and (j == outstanding
                                        or w == rec.meas[outstanding].wall_ns):
            self._reply(outstanding, body, cmd, err, recv_ns - pub_ns)
            return
        if w in rec.by_wall and rec.by_wall[w] in rec.replies:  # it echoes an earlier one
            self._again(rec.by_wall[w], body, cmd, err, j)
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
        if cmd.meas_wall_ns != m.wall_ns:
            rec.violate("meas_wall_ns", f"{where}: meas_wall_ns = {cmd.meas_wall_ns}, not "
                        f"the measurement's wall_ns echoed ({m.wall_ns})")
            out.append("meas_wall_ns")
        if cmd.t_meas != m.t:
            rec.violate("t_meas", f"{where}: t_meas = {cmd.t_meas!r}, not the measurement's "
                        f"t ({m.t!r})")
            out.append("t_meas")
        if cmd.t_apply < cmd.t_meas:
            rec.violate("t_apply", f"{where}: t_apply = {cmd.t_apply!r} is before t_meas = "
                        f"{cmd.t_meas!r}")
            out.append("t_apply")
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
            self._publish(LATE_OLD)  # its answer, if any, is taken in with the next ones

    def _probe_repeat(self, info: MeasInfo, ans: Answer | None) -> None:
        rec, seq = self.rec, info.seq
        if ans is None:
            return  # not answered at all: answers-every-measurement says so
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
        rec.repeat_probes.append((seq, None if a == b else (
            f"measurement {seq} re-published: answered {', '.join(b)} instead of "
            f"{', '.join(a)}")))


# -- one run -------------------------------------------------------------------------------------


@dataclass
class Run:
    record: RunRecord
    loop: PlantLoop | None
    clock: CheckClock | None
    compute_ns: list[int] | None
    transport_ns: list[int] | None
    wall_s: float


def graded_run(ctl: Controller, scn: Scenario, opts: Options, *, transport: bool) -> Run:
    """One lockstep run with the probes; raises ExternalError if the process never
    connects."""
    rec = RunRecord(ctl.device)
    t0 = time.perf_counter()
    with ctl.open(scn, opts.startup_timeout) as ep:
        loop = PlantLoop(scn, devices=(ctl.device,))
        clock = CheckClock(ep, scn, ctl.device, rec, opts)
        n = int(round(opts.duration / scn.sim.step))
        try:
            drive(loop, n, clock)
        except Stop as e:
            rec.stop = e
        clock.pump(lambda: False, DRAIN_S if ep.waits else 0.0)
        trans = ep.transport_ns() if transport and rec.stop is None else None
        clock.pump(lambda: False, 0.0)
        ep.finish(max(rec.meas) if rec.meas else 0)
        return Run(rec, loop, clock, ep.compute_ns(), trans, time.perf_counter() - t0)


def kit_scenario(scn: Scenario, ctl: Controller, duration: float) -> Scenario:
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
    out = scn.replace(**ch)
    n_meas = int(duration / out.sim.control_period + 1e-9) + 1
    if n_meas < MIN_MEASUREMENTS:
        raise ParameterError(f"duration = {duration!r} s gives {n_meas} measurements at "
                             f"sim.control_period = {out.sim.control_period!r} s; the checks "
                             f"need at least {MIN_MEASUREMENTS}")
    return out


# -- grading -------------------------------------------------------------------------------------


def _stopped(rec: RunRecord) -> str:
    return f"the run stopped at measurement {rec.stop.seq}" if rec.stop else ""


def grade_answers(rec: RunRecord) -> Check:
    asked = sorted(rec.meas.keys() - {rec.withheld})
    answered = [s for s in asked if s in rec.replies]
    invalid = sum(1 for s in answered if not rec.replies[s].valid)
    n, a = len(asked), len(answered)
    data = {"published": n, "answered": a, "invalid": invalid,
            "unanswered": [s for s, _ in rec.unanswered], "late": len(rec.late)}
    if rec.stop is not None and rec.stop.kind == "unanswered":
        return check("answers-every-measurement", False, f"{a} of {n} published measurements "
                     f"answered; first unanswered: {rec.unanswered[0][1]}; the run stopped "
                     f"after {MAX_UNANSWERED_IN_A_ROW} unanswered in a row (at measurement "
                     f"{rec.stop.seq})", **data)
    if rec.stop is not None and rec.stop.kind == "crash":
        return check("answers-every-measurement", False, f"{a} of {n} published measurements "
                     f"answered; {rec.stop.detail}", **data)
    if rec.unanswered:
        late = f"; {len(rec.late)} answer(s) arrived late" if rec.late else ""
        return check("answers-every-measurement", False, f"{a} of {n} published measurements "
                     f"answered; first unanswered: {rec.unanswered[0][1]}{late}", **data)
    bad = f" ({invalid} of them invalid: see wire-contract)" if invalid else ""
    stop = f" ({_stopped(rec)})" if rec.stop else ""
    return check("answers-every-measurement", True,
                 f"{a} of {n} published measurements answered{bad}{stop}", **data)


def grade_contract(rec: RunRecord) -> Check:
    total = sum(rec.violation_count.values())
    data = {"payloads": rec.payloads, "violations": dict(rec.violation_count),
            "examples": rec.violations}
    if not total:
        return check("wire-contract", True, f"all {rec.payloads} command payloads decode "
                     "strictly and answer the measurement asked, echoing meas_wall_ns and "
                     "t_meas", **data)
    parts = [f"{r} x{c} (first: {rec.violations[r][0]})"
             for r, c in rec.violation_count.most_common()]
    return check("wire-contract", False, f"{total} violation(s) in {rec.payloads} payloads: "
                 + "; ".join(parts), **data)


def grade_once(rec: RunRecord) -> Check:
    data = {"answered_more_than_published": len(rec.doubles),
            "extra_answers": sum(rec.doubles.values()),
            "republished": sum(c - 1 for c in rec.published.values() if c > 1)}
    if rec.doubles:
        s = min(rec.doubles)
        return check("one-answer-each", False, f"{len(rec.doubles)} measurement(s) answered "
                     f"more often than published ({data['extra_answers']} extra answers); "
                     f"first: measurement {s} answered {rec.received[s]} times, published "
                     f"{rec.published[s]} time(s)", **data)
    return check("one-answer-each", True, "no measurement answered more often than it was "
                 f"published ({data['republished']} re-publishes)", **data)


def grade_republish(rec: RunRecord, fault_probe: int | None) -> Check:
    probes = rec.repeat_probes
    data = {"probes": [s for s, _ in probes], "fault_probe": fault_probe}
    if not probes:
        return skipped("republish", _stopped(rec) or "no measurement was re-published")
    bad = [e for _, e in probes if e]
    if bad:
        return check("republish", False, f"{len(bad)} of {len(probes)} re-published "
                     f"measurement(s) not answered with the same reply: {bad[0]}", **data)
    seqs = ", ".join(f"{s}{' (fault on)' if s == fault_probe else ''}" for s, _ in probes)
    missing = "" if fault_probe is not None else (
        f"; the fault-on probe was not reached ({_stopped(rec) or 'no fault frames'})")
    return check("republish", True, f"measurement(s) {seqs} published again: the same "
                 f"answers, values and t_apply{missing}", **data)


def grade_deterministic(a: RunRecord, b: RunRecord | None) -> Check:
    if b is None:
        return skipped("deterministic", f"the first run did not complete ({_stopped(a)})")
    if b.stop is not None:
        return check("deterministic", False, f"the second run stopped early: {b.stop.detail}")
    ca, cb = a.replied(), b.replied()
    for s in sorted(ca.keys() | cb.keys()):
        x, y = ca.get(s), cb.get(s)
        if x != y:
            def say(k: tuple[str, ...] | None) -> str:
                return "nothing" if k is None else ", ".join(k)

            return check("deterministic", False, f"measurement {s}: run 1 answered "
                         f"{say(x)}; run 2 {say(y)}", first_difference=s, compared=len(ca))
    return check("deterministic", True, f"two runs with a fresh controller: {len(ca)} "
                 "identical answers (values, t_apply, delivered)", compared=len(ca))


def grade_fault(rec: RunRecord) -> Check:
    seqs = [s for s, m in sorted(rec.meas.items()) if m.fault and s != rec.withheld]
    if not seqs:
        return skipped("fault-frames", _stopped(rec) or "no fault-on measurement")
    bad = [s for s in seqs if s not in rec.replies or not rec.replies[s].finite]
    data = {"fault_on": len(seqs), "bad": len(bad)}
    if bad:
        s = bad[0]
        why = ("not answered" if s not in rec.replies else
               "answered with a non-finite value (see wire-contract)")
        return check("fault-frames", False, f"{len(bad)} of {len(seqs)} fault-on measurements "
                     f"without a finite answer; first: measurement {s} "
                     f"(t = {rec.meas[s].t:.3f} s) {why}", **data)
    stop = f" ({_stopped(rec)})" if rec.stop else ""
    return check("fault-frames", True, f"all {len(seqs)} fault-on measurements answered, with "
                 f"finite values{stop}", **data)


def grade_gap(rec: RunRecord) -> Check:
    nxt = GAP_AT + 1
    if rec.withheld is None or nxt not in rec.meas:
        return skipped("sequence-gap", _stopped(rec) or "no gap was made")
    a = rec.replies.get(nxt)
    ok = a is not None and a.finite
    how = "answered" if ok else ("not answered" if a is None else "answered with NaN")
    return check("sequence-gap", ok, f"measurement {nxt} after {GAP_AT - 1} "
                 f"({GAP_AT} withheld) {how}")


def grade_late(rec: RunRecord) -> Check:
    nxt = LATE_AFTER + 1
    if rec.late_probe is None:
        return skipped("late-republish", _stopped(rec) or "no late re-publish was made")
    old = rec.late_probe
    if rec.stop is not None and rec.stop.kind == "crash" and rec.stop.seq <= nxt + 1:
        return check("late-republish", False, f"measurement {old} re-published after "
                     f"{LATE_AFTER}: {rec.stop.detail}")
    a = rec.replies.get(nxt)
    ok = a is not None and a.finite
    again = len(rec.repeats.get(old, []))
    note = (f"; it answered the old measurement again ({again}x)" if again else
            "; the old measurement was ignored")
    how = "answered" if ok else ("not answered" if a is None else "answered with NaN")
    return check("late-republish", ok, f"measurement {old} re-published after {LATE_AFTER}: "
                 f"no crash, measurement {nxt} {how}{note}", answered_old=again)


def latency_split(lat: list[int], compute: list[int] | None, transport: list[int] | None
                  ) -> dict[str, Any]:
    """p50/p90 (ms) of the answer latency, the controller's compute and the transport."""
    out: dict[str, Any] = {"latency_ms": percentiles(lat, 1e-6)}
    if compute is not None:  # a Python law: compute measured, transport = the rest
        out["compute_ms"] = percentiles(compute, 1e-6)
        out["transport_ms"] = _difference(out["latency_ms"], out["compute_ms"])
        out["transport_source"] = "in-process: decode + encode (latency - compute)"
    elif transport:  # external: transport measured by an echo, compute = the rest
        out["transport_ms"] = percentiles(transport, 1e-6)
        out["compute_ms"] = _difference(out["latency_ms"], out["transport_ms"])
        out["transport_source"] = (f"echo round trip over the same router "
                                   f"({len(transport)} samples); compute = latency - "
                                   "transport")
    return out


def _difference(a: dict[str, float], b: dict[str, float]) -> dict[str, float]:
    return {k: max(0.0, a[k] - b[k]) for k in ("p50", "p90") if k in a and k in b}


def grade_time(rec: RunRecord, split: dict[str, Any], bound: float) -> Check:
    lat = split["latency_ms"]
    if rec.stop is not None and rec.stop.kind == "slow":
        return check("answers-in-time", False, rec.stop.detail, **split)
    if not lat.get("n"):
        return skipped("answers-in-time", _stopped(rec) or "no answer")
    p90 = lat["p90"]

    def ms(d: dict[str, float] | None) -> str:
        return f"p50 {d['p50']:.3f} / p90 {d['p90']:.3f} ms" if d and "p90" in d else "n/a"

    text = (f"latency {ms(lat)} (compute {ms(split.get('compute_ms'))}, transport "
            f"{ms(split.get('transport_ms'))}) over {lat['n']} answers; bound p90 <= "
            f"{bound * 1e3:g} ms")
    return check("answers-in-time", p90 <= bound * 1e3, text, **split)


def grade_rating(rec: RunRecord, scn: Scenario, strict: bool) -> Check:
    row = device_row(rec.device)
    u_max = row.u_max(scn)
    cmds = rec.commands()
    beyond = sum(1 for v, _, _ in cmds.values() if row.clamp(v, u_max)[1])
    data = {"commands": len(cmds), "beyond_rating": beyond, "u_max": u_max}
    if not beyond:
        return check("within-rating", True, f"all {len(cmds)} commands within the rating "
                     f"({row.rating_text}, u_max = {u_max:g})", **data)
    return check("within-rating", not strict, f"{beyond} of {len(cmds)} commands beyond the "
                 f"rating ({row.rating_text}, u_max = {u_max:g}): the plant clamped them"
                 + (" (strict: a failure)" if strict else ""), **data)


# -- the CCT ---------------------------------------------------------------------------------------


def bisect_cct(stable: Callable[[float], bool], t_max: float, tol: float,
               guess: float | None = None) -> tuple[float, bool, int]:
    """(largest stable clearing time, bounded, evaluations) by bisection on [0, t_max]
    (a zero-length fault is taken as stable); ``guess`` is tried first."""
    lo, hi, evals = 0.0, t_max, 0

    def ok(t: float) -> bool:
        nonlocal evals
        evals += 1
        return stable(t)

    if guess is not None and 0.0 < guess < t_max:
        lo, hi = (guess, t_max) if ok(guess) else (0.0, guess)
    if hi == t_max and ok(t_max):
        return t_max, False, evals
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo, True, evals


def lockstep_stable(ctl: Controller, scn: Scenario, clear: float, window: float,
                    opts: Options) -> bool:
    """One trajectory through the harness with a fresh controller (no probes); a
    controller that stops answering or crashes raises Stop."""
    rec = RunRecord(ctl.device)
    with ctl.open(scn, opts.startup_timeout) as ep:
        loop = PlantLoop(scn, clear=clear, devices=(ctl.device,))
        clock = CheckClock(ep, scn, ctl.device, rec, opts, probes=False,
                           watch_latency=False)
        n = int(round((scn.fault.t_fault + window) / scn.sim.step))
        try:
            drive(loop, n, clock, stop_on_failure=True)
        finally:
            ep.finish(max(rec.meas) if rec.meas else 0)
        if rec.unanswered:
            raise Stop("unanswered", rec.unanswered[0][1], rec.unanswered[0][0])
        return loop.mon.stable


def grade_cct(ctl: Controller, scn: Scenario, opts: Options) -> Check:
    """The CCT with the controller against the uncontrolled one (same window, resolution)."""
    from swingloop.external import ExternalError
    from swingloop.studies import find_cct

    window = scn.study.window if opts.cct_window is None else opts.cct_window
    base = scn.replace(fault__enabled=True, control__devices=ctl.device)
    none = find_cct(base.replace(control__devices="none"), window=window, tol=opts.cct_tol)
    if ctl.law is not None:
        r = find_cct(base.replace(**{f"control__{ctl.device}": ctl.law}), window=window,
                     tol=opts.cct_tol)
        cct, bounded, evals, how = r.cct_s, r.bounded, r.evaluations, "in-process find_cct"
    else:
        try:
            cct, bounded, evals = bisect_cct(
                lambda c: lockstep_stable(ctl, base, c, window, opts), base.study.t_max,
                opts.cct_tol, guess=none.cct_s)
        except Stop as e:
            return check("cct", False, f"a CCT trajectory failed: {e.detail}",
                         uncontrolled_s=none.cct_s)
        except ExternalError as e:
            return check("cct", False, f"a CCT trajectory could not start: {e}",
                         uncontrolled_s=none.cct_s)
        how = "bisection on lockstep runs, a fresh process each"
    data = {"cct_s": cct, "uncontrolled_s": none.cct_s, "bounded": bounded,
            "tol_s": opts.cct_tol, "window_s": window, "evaluations": evals, "method": how}
    gain = (cct - none.cct_s) * 1e3
    more = "" if bounded else f" (stable even at t_max = {cct:g} s)"
    return check("cct", cct >= none.cct_s - opts.cct_tol,
                 f"CCT {cct:.4f} s{more} with the controller vs {none.cct_s:.4f} s "
                 f"uncontrolled ({gain:+.1f} ms; resolution {opts.cct_tol * 1e3:g} ms, window "
                 f"{window:g} s, {evals} runs, {how})", **data)


# -- the kit -------------------------------------------------------------------------------------


@dataclass
class Report:
    device: str
    controller: str
    kind: str
    scenario: str
    duration_s: float
    measurements: int
    fault_s: tuple[float, float]
    checks: list[Check]
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def check(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def failed(self) -> list[str]:
        return [c.name for c in self.checks if c.status == FAIL]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["passed"] = self.passed
        d["failed"] = self.failed()
        return d

    def table(self) -> str:
        """The terminal report: a header, one row per check, a verdict line."""
        w = max(len(c.name) for c in self.checks)
        on, off = self.fault_s
        lines = [f"check-controller: {self.device} <- {self.controller}",
                 f"scenario {self.scenario}: {self.duration_s:g} s simulated, lockstep, "
                 f"{self.measurements} measurements, fault {on:.3f}-{off:.3f} s"]
        lines += [f"  {c.status.upper():4}  {c.name:{w}}  {_one_line(c.detail)}"
                  for c in self.checks]
        n = Counter(c.status for c in self.checks)
        lines.append(f"{'PASS' if self.passed else 'FAIL'}: {len(self.checks)} checks, "
                     f"{n[PASS]} passed, {n[FAIL]} failed, {n[SKIP]} not evaluated "
                     f"[{self.wall_s:.1f} s]")
        return "\n".join(lines)

    def junit(self) -> str:
        """JUnit XML: one testcase per check; a failure or a skip carries the detail."""
        n = Counter(c.status for c in self.checks)
        suite = ET.Element("testsuite", name=f"swingloop.check-controller.{self.device}",
                           tests=str(len(self.checks)), failures=str(n[FAIL]), errors="0",
                           skipped=str(n[SKIP]), time=f"{self.wall_s:.3f}")
        props = ET.SubElement(suite, "properties")
        for k, v in (("controller", self.controller), ("scenario", self.scenario),
                     ("duration_s", self.duration_s)):
            ET.SubElement(props, "property", name=k, value=str(v))
        for c in self.checks:
            tc = ET.SubElement(suite, "testcase", name=c.name,
                               classname=f"swingloop.check_controller.{self.device}",
                               time=f"{c.wall_s:.3f}")
            if c.status == FAIL:
                ET.SubElement(tc, "failure", message=c.detail[:500],
                              type="CheckFailed").text = c.detail
            elif c.status == SKIP:
                ET.SubElement(tc, "skipped", message=c.detail[:500])
            else:
                ET.SubElement(tc, "system-out").text = c.detail
        root = ET.Element("testsuites", name="swingloop check-controller",
                          tests=str(len(self.checks)), failures=str(n[FAIL]))
        root.append(suite)
        ET.indent(root)
        return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def _one_line(text: str) -> str:
    return " ".join(x.strip() for x in text.splitlines() if x.strip())


def validate(ctl: Controller, scn: Scenario) -> None:
    """Bad usage before any run: a law that cannot be loaded is a ParameterError."""
    if ctl.law is not None:
        from controller_node.law import make_law

        make_law(scn, ctl.device, ctl.law)


def run_kit(ctl: Controller, scn: Scenario, opts: Options | None = None,
            log: Callable[[str], None] | None = None) -> Report:
    """Grade ``ctl`` on ``scn`` (the scenario is adapted by :func:`kit_scenario`)."""
    from controller_node.law import LawError
    from swingloop.external import ExternalError

    opts = opts or Options()
    opts.check()
    say = log or (lambda m: None)
    t0 = time.perf_counter()
    kscn = kit_scenario(scn, ctl, opts.duration)
    f = kscn.fault
    report = Report(ctl.device, ctl.label, ctl.kind, scn.name, opts.duration,
                    int(opts.duration / kscn.sim.control_period + 1e-9) + 1,
                    (f.t_fault, f.t_fault + f.clear), [])
    try:
        validate(ctl, kscn)  # an unknown law is bad usage: ParameterError, before any run
        say(f"run 1: {ctl.label} on {scn.name}")
        first = graded_run(ctl, kscn, opts, transport=True)
    except (ExternalError, LawError) as e:
        report.checks = [check("starts", False, str(e))] + [
            skipped(n, "the controller did not start") for n in CHECKS[1:]
            if n != "cct" or opts.cct]
        report.wall_s = time.perf_counter() - t0
        return report
    second = None
    if first.record.stop is None:
        say("run 2: the same with a fresh controller")
        try:
            second = graded_run(ctl, kscn, opts, transport=False)
        except (ExternalError, LawError) as e:
            second = Run(RunRecord(ctl.device, stop=Stop("crash", str(e), 0)), None, None,
                         None, None, 0.0)
    report.checks = grade_all(ctl, kscn, first, second, opts)
    if opts.cct:  # on the scenario as given: its fault instant, not the graded run's
        say("cct: bisection on the clearing time")
        t1 = time.perf_counter()
        c = grade_cct(ctl, scn, opts)
        c.wall_s = time.perf_counter() - t1
        report.checks.append(c)
    report.wall_s = time.perf_counter() - t0
    return report


def grade_all(ctl: Controller, scn: Scenario, first: Run, second: Run | None,
              opts: Options) -> list[Check]:
    """Every check but the CCT, from the two runs."""
    rec, rec2 = first.record, (second.record if second else None)
    started = ("the law built" if ctl.law is not None else
               "the process started and declared its liveliness token")
    lat = rec.latencies() + (rec2.latencies() if rec2 else [])
    compute = None
    if first.compute_ns is not None:
        compute = first.compute_ns + ((second.compute_ns or []) if second else [])
    split = latency_split(lat, compute, first.transport_ns)
    checks = [check("starts", True, started), grade_answers(rec), grade_contract(rec),
              grade_once(rec),
              grade_republish(rec, first.clock.fault_probe if first.clock else None),
              grade_deterministic(rec, rec2), grade_fault(rec), grade_gap(rec),
              grade_late(rec), grade_time(rec, split, opts.latency_bound),
              grade_rating(rec, scn, opts.strict_rating)]
    return checks


def write_json(report: Report, path: str) -> None:
    with open(path, "w", encoding="utf-8") as f:
        json.dump(report.to_dict(), f, indent=1, default=str)
        f.write("\n")


def write_junit(report: Report, path: str) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(report.junit())
