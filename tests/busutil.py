"""Helpers for tests that run real node processes on loopback."""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from swingloop.bus.scenario import Scenario, to_toml
from swingloop.bus.session import client_config_dict, free_port

ROOT = Path(__file__).resolve().parent.parent


class Run:
    """Plant and controllers started directly (python -m ...), with known pids."""

    def __init__(self, tmp: Path, scn: Scenario, *, clock: str, run_id: str = "t",
                 devices: tuple[str, ...] | None = None, plant_args: tuple[str, ...] = (),
                 record: bool = False):
        self.tmp, self.clock, self.run_id = tmp, clock, run_id
        self.port = free_port()
        self.scen = tmp / "scenario.toml"
        self.scen.write_text(to_toml(scn))
        self.devices = scn.control.device_list if devices is None else devices
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        # with record=True the plant waits for a recorder writing tmp/r.mcap
        self.record = record
        self.plant_args = (*plant_args, "--wait-for", "recorder") if record else plant_args

    def _start(self, name: str, argv: list[str]) -> None:
        log = open(self.tmp / f"{name}.log", "wb")
        self.procs[name] = subprocess.Popen([sys.executable, *argv], cwd=ROOT, stdout=log,
                                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                            env={**os.environ, "PYTHONUNBUFFERED": "1"})

    def common(self) -> list[str]:
        return ["--scenario", str(self.scen), "--run-id", self.run_id, "--clock", self.clock,
                "--port", str(self.port)]

    def start_plant(self) -> None:
        self._start("plant", ["-m", "plant_node", *self.common(), "--summary",
                              str(self.tmp / "plant.json"), "--csv",
                              str(self.tmp / "plant.csv"), *self.plant_args])

    def start_controller(self, dev: str, tag: str = "") -> None:
        self._start(dev + tag, ["-m", "controller_node", dev, *self.common(), "--summary",
                                str(self.tmp / f"{dev}{tag}.json")])

    def start_recorder(self, path: Path) -> None:
        self._start("recorder", ["-m", "recordings", "record", "--run", self.run_id, "-o",
                                 str(path), "--port", str(self.port), "--summary",
                                 str(self.tmp / "recorder.json")])

    def start(self) -> Run:
        self.start_plant()
        for d in self.devices:
            self.start_controller(d)
        if self.record:
            self.start_recorder(self.tmp / "r.mcap")
        return self

    def wait(self, name: str, timeout: float = 120) -> int:
        return self.procs[name].wait(timeout=timeout)

    def summary(self, name: str) -> dict[str, Any]:
        return json.loads((self.tmp / f"{name}.json").read_text())

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        p = self.procs[name]
        if p.poll() is None:
            p.send_signal(sig)

    def close(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)


@contextlib.contextmanager
def running(run: Run) -> Iterator[Run]:
    try:
        yield run.start()
    finally:
        run.close()


@contextlib.contextmanager
def bus_client(port: int) -> Iterator[Any]:
    """A loopback Zenoh client session for the test itself."""
    import zenoh

    zenoh.init_log_from_env_or("error")
    cfg = zenoh.Config.from_json5(json.dumps(client_config_dict(port)))
    deadline = time.monotonic() + 20
    while True:
        try:
            s = zenoh.open(cfg)
            break
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)  # back-off while the router process starts
    try:
        yield s
    finally:
        s.close()


def subscribe(session: Any, key: str) -> queue.Queue[bytes]:
    q: queue.Queue[bytes] = queue.Queue()
    session.declare_subscriber(key, lambda s: q.put(s.payload.to_bytes()))
    return q


def first(q: queue.Queue[bytes], pred: Any = lambda b: True, timeout: float = 30) -> bytes:
    """The first message satisfying pred (bounded wait)."""
    deadline = time.monotonic() + timeout
    while True:
        b = q.get(timeout=max(0.01, deadline - time.monotonic()))
        if pred(b):
            return b
