"""An external controller process on a private loopback router, asked one measurement at a
time: what replay and the conformance check use to drive a controller written in any
language.

The harness plays the plant's side of the wire contract (docs/WIRE.md): it is the Zenoh
router on ``tcp/127.0.0.1:<free port>``, declares the plant's liveliness token, starts the
command with the SWINGLOOP_* environment, waits for the controller's token, publishes
measurement payloads and collects command payloads, and ends the run with the plant's
``end`` event. The process is stopped by its own process group, never by name.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from plant_node.model import for_controllers
from swingloop.bus.errors import SwingloopError
from swingloop.bus.keys import Keys, new_run_id
from swingloop.bus.messages import Event, encode, make
from swingloop.bus.scenario import Scenario, to_toml
from swingloop.bus.session import config, free_port, open_session, publisher
from swingloop.launch import external_env


class ExternalError(SwingloopError):
    """The external controller could not be started or did not connect."""


class ExternalController:
    """Context manager: the process, its router session and its answers."""

    def __init__(self, device: str, command: str, scn: Scenario, *, clock: str = "lockstep",
                 startup_timeout: float = 20.0, log_path: Path | None = None) -> None:
        self.device, self.command, self.scn, self.clock = device, command, scn, clock
        self.startup_timeout = startup_timeout
        self.run_id = new_run_id()
        self.keys = Keys(self.run_id)
        self.answers: queue.Queue[tuple[bytes, int]] = queue.Queue()
        self._tmp = tempfile.TemporaryDirectory(prefix="swingloop-ext-")
        self.log_path = log_path or Path(self._tmp.name) / f"{device}.log"
        self.proc: subprocess.Popen[bytes] | None = None
        self._session: Any = None
        self._alive = queue.Queue[bool]()
        self._event_seq = 0

    def __enter__(self) -> ExternalController:
        try:
            self._start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _start(self) -> None:
        import zenoh

        self.port = free_port()
        self._session = open_session(config("router", port=self.port))
        s = self._session
        self._sub = s.declare_subscriber(self.keys.command(self.device), lambda smp: (
            self.answers.put((smp.payload.to_bytes(), time.monotonic_ns()))))
        self._live = s.liveliness().declare_subscriber(
            self.keys.alive(self.device),
            lambda smp: self._alive.put(smp.kind == zenoh.SampleKind.PUT), history=True)
        self._token = s.liveliness().declare_token(self.keys.alive("plant"))
        self.pub_meas = publisher(s, self.keys.measurement)
        self.pub_event = publisher(s, self.keys.events, realtime=False)
        scen = Path(self._tmp.name) / "scenario.toml"
        scen.write_text(to_toml(for_controllers(self.scn)), encoding="utf-8")
        env = {**os.environ, "PYTHONUNBUFFERED": "1",
               **external_env(self.run_id, f"tcp/127.0.0.1:{self.port}", self.device,
                              self.clock, 1.0, scen)}
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(["/bin/sh", "-c", self.command], stdout=self._log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     env=env, start_new_session=True)
        self._wait_alive()

    def _wait_alive(self) -> None:
        deadline = time.monotonic() + self.startup_timeout
        while time.monotonic() < deadline:
            if self.proc is not None and self.proc.poll() is not None:
                raise ExternalError(f"the {self.device} controller exited with code "
                                    f"{self.proc.returncode} before connecting:\n"
                                    f"{self.log_tail()}")
            try:
                if self._alive.get(timeout=0.1):
                    return
            except queue.Empty:
                continue
        raise ExternalError(f"the {self.device} controller did not declare its liveliness "
                            f"token {self.keys.alive(self.device)} within "
                            f"{self.startup_timeout:g} s:\n{self.log_tail()}")

    @property
    def session(self) -> Any:
        """The router session the controller is connected to (None before start)."""
        return self._session

    def log_tail(self, n: int = 12) -> str:
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-n:])

    def cpu_ns(self) -> int | None:
        """On-CPU time so far (ns) of every thread of every process in the controller's
        session (the shell and what it started), from /proc's per-thread schedstat; None
        where /proc cannot tell (another OS, the process gone)."""
        if self.proc is None:
            return None
        return session_cpu_ns(self.proc.pid)

    def publish(self, payload: bytes) -> int:
        """Publish a measurement payload; returns the wall time (monotonic ns)."""
        t = time.monotonic_ns()
        self.pub_meas.put(payload)
        return t

    def ask(self, payload: bytes, seq: int, *, timeout: float = 5.0,
            resend_after: float | None = None) -> tuple[bytes | None, list[bytes]]:
        """Publish a measurement and wait for a command answering ``seq``; returns it (or None
        after ``timeout`` s) and every other command payload that arrived meanwhile.
        ``resend_after`` re-publishes the same payload, as a lockstep plant does."""
        self.publish(payload)
        others: list[bytes] = []
        start = time.monotonic()
        resend_at = start + resend_after if resend_after else float("inf")
        while True:
            left = start + timeout - time.monotonic()
            if left <= 0:
                return None, others
            try:
                body, _ = self.answers.get(timeout=min(left, max(1e-3, resend_at -
                                                                   time.monotonic())))
            except queue.Empty:
                if time.monotonic() >= resend_at:
                    self.publish(payload)
                    resend_at = time.monotonic() + (resend_after or 0.0)
                continue
            if peek(body) == seq:
                return body, others
            others.append(body)

    def drain(self, wait: float = 0.0) -> list[bytes]:
        """Command payloads that arrive within ``wait`` s (and any already waiting)."""
        out = []
        deadline = time.monotonic() + wait
        while True:
            try:
                out.append(self.answers.get(timeout=max(0.0, deadline - time.monotonic()))[0])
            except queue.Empty:
                return out

    def end(self, last_seq: int) -> None:
        """The plant's end-of-run event (``value`` = the last measurement's seq)."""
        ev = make(Event, seq=self._event_seq, t=0.0, source="plant", kind="end",
                  detail="completed", value=float(last_seq))
        self._event_seq += 1
        self.pub_event.put(encode(ev))

    def wait_exit(self, timeout: float) -> tuple[int | None, float]:
        """(exit code or None if still running, wall s waited) after :meth:`end`."""
        t0 = time.monotonic()
        if self.proc is None:
            return None, 0.0
        try:
            return self.proc.wait(timeout=timeout), time.monotonic() - t0
        except subprocess.TimeoutExpired:
            return None, time.monotonic() - t0

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            for sig, grace in ((None, 3.0), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
                if sig is not None:
                    try:
                        os.killpg(self.proc.pid, sig)
                    except ProcessLookupError:
                        break
                try:
                    self.proc.wait(timeout=grace)
                    break
                except subprocess.TimeoutExpired:
                    continue
        if self._session is not None:
            self._session.close()
            self._session = None
        if getattr(self, "_log", None) is not None:
            self._log.close()
        self._tmp.cleanup()


def session_cpu_ns(sid: int) -> int | None:
    """Sum of the run time (ns) of every thread of the processes whose session id is
    ``sid`` (/proc/PID/stat field 6, /proc/PID/task/TID/schedstat field 1)."""
    total, found = 0, False
    try:
        pids = [p for p in os.listdir("/proc") if p.isdigit()]
    except OSError:
        return None
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            if int(stat.rsplit(")", 1)[1].split()[3]) != sid:
                continue
            for tid in os.listdir(f"/proc/{pid}/task"):
                total += int(Path(f"/proc/{pid}/task/{tid}/schedstat").read_text().split()[0])
            found = True
        except (OSError, ValueError, IndexError):
            continue  # a process or thread that ended meanwhile
    return total if found else None


def peek(body: bytes) -> int | None:
    """The ``answers`` of a command payload without trusting it: None when it is missing or
    not an integer (a payload strict decoding would reject is still told apart by what it
    claims to answer)."""
    try:
        d = json.loads(body)
    except (ValueError, UnicodeDecodeError):
        return None
    if not isinstance(d, dict):
        return None
    a = d.get("answers")
    return a if _is_int(a) else None


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)
