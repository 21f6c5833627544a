"""The controller under test: a Python law through the node's own answer path, or an
external process on a private router; and the transport echo that splits latency."""

from __future__ import annotations

import queue
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from controller_node.runner import Answerer, Runner
from swingloop.bus.devices import device as device_row
from swingloop.bus.errors import ParameterError, SwingloopError
from swingloop.bus.scenario import Scenario
from swingloop.bus.session import config, open_session, publisher
from swingloop.bus.stats import Histogram
from swingloop.check.base import ECHO_ROUND_TRIPS
from swingloop.external import ExternalController
from swingloop.launch import END_EXIT_S


class LawEndpoint:
    """A Python law behind the controller node's answer path; answers synchronously."""

    waits = False  # nothing arrives later than publish() returns

    def __init__(self, scn: Scenario, device: str, law: str) -> None:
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
            self.out.append((out, time.monotonic_ns()))
        return t0

    def receive(self, timeout: float) -> tuple[bytes, int] | None:
        return self.out.popleft() if self.out else None

    def exited(self) -> str | None:
        return self.crash

    def why_silent(self) -> str:
        return self.last_error or "the law gave no answer"

    def compute_ns(self) -> Histogram:
        return self.answerer.stats.step_ns

    def transport_ns(self) -> list[int] | None:
        return None

    def cpu_ns(self) -> int | None:
        return None

    exit = None  # a law has no process to exit

    def finish(self, last_seq: int) -> None:
        pass


class ExternalEndpoint:
    """An external process on a private router (its answers arrive on a queue)."""

    waits = True

    def __init__(self, ext: Any) -> None:
        self.ext = ext
        self.exit: tuple[int | None, float] | None = None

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

    def compute_ns(self) -> Histogram | None:
        return None

    def cpu_ns(self) -> int | None:
        return self.ext.cpu_ns()

    def transport_ns(self) -> list[int] | None:
        try:
            return echo_round_trips(self.ext, ECHO_ROUND_TRIPS)
        except SwingloopError:
            return None  # no estimate: the latency is reported whole

    def finish(self, last_seq: int) -> None:
        """The end of the run, and how the process took it (``exit``: code, wall s)."""
        self.ext.end(last_seq)
        self.exit = self.ext.wait_exit(END_EXIT_S)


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

    root = f"swingloop-check/{ext.run_id}"
    router = ext.session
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
