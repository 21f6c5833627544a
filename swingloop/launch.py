"""`swingloop launch`: plant and controllers as separate processes on loopback, supervised.

The launcher writes the complete scenario into the run folder (every node loads that one
file), picks a free loopback port, starts the plant (the Zenoh router) and the scenario's
controllers, and watches them. When a node dies the others are stopped (unless
``keep_going``, where the plant's watchdog carries on without it) and the exit code says
so; Ctrl-C stops everyone cleanly. The summary merges the nodes' own summaries.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from plant_node.model import for_controllers, nominal_frequency
from swingloop.bus.channel import is_ideal
from swingloop.bus.cli import summary_fallback
from swingloop.bus.devices import NAMES as DEVICE_NAMES
from swingloop.bus.devices import device as device_row
from swingloop.bus.errors import ParameterError, SwingloopError
from swingloop.bus.keys import frames_suffix, new_run_id
from swingloop.bus.rt import child_report, for_child
from swingloop.bus.scenario import Scenario, reporting_rates, to_toml
from swingloop.bus.session import ROUTER_MAX_PAYLOAD, free_port
from swingloop.c37118 import latency_text
from swingloop.engine.inprocess import run
from swingloop.netns import A_IP

POLL_S = 0.05  # supervision period (process liveness, not synchronisation)
END_EXIT_S = 5.0  # wall s a node has to exit after the plant ended the run (docs/WIRE.md)


@dataclass
class Node:
    name: str
    argv: list[str]
    log_path: Path
    summary_path: Path
    env: dict[str, str] = field(default_factory=dict)  # added to the launcher's environment
    proc: subprocess.Popen[bytes] | None = None
    log: IO[bytes] | None = None
    preexec: Any = None  # an external controller: the realtime settings it can inherit

    def start(self, env: dict[str, str]) -> None:
        self.log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(self.argv, stdout=self.log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env={**env, **self.env},
                                     start_new_session=True, preexec_fn=self.preexec)

    @property
    def code(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def signal(self, sig: int) -> None:
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)  # its own group: only this node and children
            except ProcessLookupError:
                pass

    def summary(self) -> dict[str, Any] | None:
        """The node's summary: from its file, or from where a node puts it when its own
        disk refused it (bus.cli.summary_fallback)."""
        for p in (self.summary_path, summary_fallback(self.summary_path)):
            try:
                return json.loads(p.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
        return None

    def log_tail(self, n: int = 8) -> str:
        try:
            lines = self.log_path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(lines[-n:])


@dataclass
class LaunchResult:
    run_id: str
    run_dir: Path
    clock: str
    codes: dict[str, int | None]
    summaries: dict[str, dict[str, Any] | None]
    died: list[str] = field(default_factory=list)
    interrupted: bool = False
    csv: str | None = None
    tolerated: set[str] = field(default_factory=set)  # nodes the run may lose (policy)

    @property
    def ok(self) -> bool:
        plant = self.summaries.get("plant") or {}
        died = [n for n in self.died if n not in self.tolerated]
        codes = [c for n, c in self.codes.items() if n not in self.tolerated]
        return (not died and not self.interrupted and all(c == 0 for c in codes)
                and bool(plant.get("completed")))

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 130
        return 0 if self.ok else 1


def node_argv(module: str, *args: str) -> list[str]:
    return [sys.executable, "-m", module, *args]


def external_env(run_id: str, endpoint: str, device: str, clock: str, speed: float,
                 scenario: Path, zenoh_config: str | None = None,
                 frames: str = "plant/measurement") -> dict[str, str]:
    """What an external controller finds in its environment (docs/WIRE.md)."""
    env = {"SWINGLOOP_RUN_ID": run_id, "SWINGLOOP_ENDPOINT": endpoint,
           "SWINGLOOP_DEVICE": device, "SWINGLOOP_CLOCK": clock,
           "SWINGLOOP_SPEED": repr(speed), "SWINGLOOP_SCENARIO": str(scenario),
           "SWINGLOOP_FRAMES": frames}
    if zenoh_config:
        env["SWINGLOOP_ZENOH_CONFIG"] = zenoh_config
    return env


def frames_of(scn: Scenario, device: str) -> str:
    """The key (under the run) a device's controller reads its frames from."""
    return frames_suffix(device, is_ideal(scn.channel(device, "up")))


def compile_first(scn: Scenario, skip: tuple[str, ...] = ()) -> None:
    """The kernels the nodes will need, compiled (or loaded) here before they start: 20 ms
    of the scenario in-process, its laws but those of ``skip`` (external controllers). The
    plant and controller processes then load them from the cache instead of compiling
    the same kernels at once (which costs both a cold start and risks racing on the
    cache); on a warm cache this costs a fraction of a second."""
    own = ",".join(d for d in scn.control.device_list if d not in skip) or "none"
    run(scn.replace(control__devices=own), duration=min(0.02, scn.sim.duration))


@dataclass(frozen=True)
class Wiring:
    """Where a run's nodes meet: its id and folder, the scenario file every node reads
    (absolute: external controllers may cd), the router's port and endpoint, the clock
    (``speed`` simulated s per wall s) and the Zenoh config files."""

    run_id: str
    run_dir: Path
    scenario: Path
    port: int
    endpoint: str
    clock: str
    speed: float
    router_config: str | None
    client_config: str | None

    @property
    def common(self) -> list[str]:
        """The arguments every node of ours takes."""
        return ["--scenario", str(self.scenario), "--run-id", self.run_id, "--clock",
                self.clock, "--port", str(self.port)]

    @property
    def client_zenoh(self) -> list[str]:
        """A client's Zenoh config argument (none without a config file)."""
        return ["--zenoh-config", self.client_config] if self.client_config else []

    def node(self, name: str, argv: list[str], **kw: Any) -> Node:
        """Node ``name`` logging to RUN_FOLDER/NAME.log, its summary RUN_FOLDER/NAME.json."""
        return Node(name, argv, self.run_dir / f"{name}.log", self.run_dir / f"{name}.json",
                    **kw)

    def summary_arg(self, name: str) -> list[str]:
        """Where node ``name`` writes its summary: RUN_FOLDER/NAME.json."""
        return ["--summary", str(self.run_dir / f"{name}.json")]


def launch(scn: Scenario, *, clock: str = "realtime", speed: float = 1.0,
           csv: str | None = None, runs_dir: Path = Path("runs"), run_id: str | None = None,
           port: int | None = None, router_config: str | None = None,
           client_config: str | None = None,
           duration: float | None = None, keep_going: bool = False, record: bool = True,
           view: str | None = None,
           extra_nodes: list[tuple[str, list[str]]] | None = None,
           external: dict[str, str | None] | None = None,
           hosts: Any = None, c37118: tuple[str, int] | None = None,
           c37118_rate: int | None = None, c37118_pdcs: int = 0,
           log: Any = None) -> LaunchResult:
    """Run one bus run to the end and return what happened.

    ``hosts`` (a :class:`swingloop.netns.TwoHosts`) puts the plant, the recorder and the
    viewer in its namespace A and the controllers in B, over its veth pair.
    ``external`` maps a device to the shell command of its controller (started with the
    SWINGLOOP_* environment, supervised like ours) or to None (nothing is started: the plant
    waits for that device's controller to connect, up to ``bus.startup_timeout``).
    ``c37118`` (host, port) also serves the bus-M phasors as a C37.118.2 stream at
    ``c37118_rate`` frames/s (:func:`pmu_rate`), the run held until ``c37118_pdcs`` PDCs
    have turned data on.

    Stages: the scenario with the external controllers' devices in the loop, the kernels
    compiled, the run folder written (:func:`prepare_run_folder`), the nodes built
    (:func:`plan_nodes`), announced, started and supervised (:func:`run_nodes`), and what
    they left collected (:func:`collect`).
    """
    log = log or (lambda m: print(m, file=sys.stderr, flush=True))
    external = dict(external or {})
    scn = with_external(scn, external)
    compile_first(scn, skip=tuple(external))
    run_id = run_id or new_run_id()
    run_dir, scen_path = prepare_run_folder(scn, runs_dir / run_id)
    port = port or free_port()
    if hosts is not None:
        router_config, client_config = hosts.zenoh_configs(run_dir, port)
    w = Wiring(run_id, run_dir, scen_path, port,
               f"tcp/{'127.0.0.1' if hosts is None else A_IP}:{port}", clock, speed,
               router_config, client_config)
    nodes = plan_nodes(scn, w, csv=csv, duration=duration, record=record, view=view,
                       extra_nodes=extra_nodes or [], external=external,
                       pmu=None if c37118 is None else (c37118, c37118_rate, c37118_pdcs))
    if hosts is not None:
        for n in nodes:
            n.argv = hosts.wrap("b" if n.name in scn.control.device_list else "a", n.argv)
    announce(log, scn, w, nodes, external, hosts)
    tolerate = {"recorder"} if scn.bus.record_failure == "continue" else set()
    died, interrupted = run_nodes(nodes, keep_going=keep_going, log=log, tolerate=tolerate)
    return collect(w, nodes, died, interrupted, csv, tolerate)


def with_external(scn: Scenario, external: dict[str, str | None]) -> Scenario:
    """The scenario with every externally controlled device in the loop (each name
    checked against the device table)."""
    for dev in external:
        device_row(dev)
    missing = [d for d in external if d not in scn.control.device_list]
    if not missing:
        return scn
    devs = tuple(d for d in DEVICE_NAMES if d in scn.control.device_list or d in missing)
    return scn.replace(control__devices=",".join(devs))


def prepare_run_folder(scn: Scenario, run_dir: Path) -> tuple[Path, Path]:
    """(run folder, its scenario.toml, absolute): the folder created and the complete
    scenario written in (``network.z_th`` included), the one file every node and external
    controller reads."""
    scen_path = (run_dir / "scenario.toml").absolute()  # external controllers may cd
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        scen_path.write_text(to_toml(for_controllers(scn)), encoding="utf-8")
    except OSError as e:
        raise SwingloopError(f"cannot create the run folder {run_dir}: {e.strerror}") from None
    return run_dir, scen_path


def plan_nodes(scn: Scenario, w: Wiring, *, csv: str | None, duration: float | None,
               record: bool, view: str | None, extra_nodes: list[tuple[str, list[str]]],
               external: dict[str, str | None],
               pmu: tuple[tuple[str, int], int | None, int] | None) -> list[Node]:
    """Every node of the run, the plant first: the controllers (ours, or the external
    commands), the recorder, the viewer, the C37.118 server (``pmu``: (host, port), rate,
    PDCs) and the ``extra_nodes``, in that order."""
    rate = None if pmu is None else pmu_rate(scn, pmu[1])
    nodes = [plant_node(w, csv=csv, duration=duration, record=record, view=view, pmu=rate)]
    nodes += controller_nodes(scn, w, external)
    if record:
        nodes.append(recorder_node(w))
    if view:
        nodes.append(viewer_node(w, view))
    if pmu is not None and rate is not None:
        nodes.append(pmu_node(w, pmu[0], rate[0], pmu[2]))
    nodes += [w.node(name, argv + w.summary_arg(name)) for name, argv in extra_nodes]
    return nodes


def plant_node(w: Wiring, *, csv: str | None, duration: float | None, record: bool,
               view: str | None, pmu: tuple[int, int] | None) -> Node:
    """The plant (the Zenoh router), waiting for the recorder, the viewer and the C37.118
    server when they run; ``pmu`` = (frames/s, control frames per C37.118 frame)."""
    args = [*w.common, "--speed", repr(w.speed), *w.summary_arg("plant")]
    if record:
        args += ["--wait-for", "recorder"]
    if view:
        args += ["--wait-for", "viewer"]
    if w.router_config:
        args += ["--zenoh-config", w.router_config]
    if csv:
        args += ["--csv", csv]
    if duration is not None:
        args += ["--duration", repr(duration)]
    if pmu is not None:
        args += ["--phasors-every", str(pmu[1]), "--wait-for", "c37118"]
    return w.node("plant", node_argv("plant_node", *args))


def controller_nodes(scn: Scenario, w: Wiring, external: dict[str, str | None]
                     ) -> list[Node]:
    """A controller node per device in the loop: ours, or an external command under
    ``/bin/sh -c`` with the SWINGLOOP_* environment (none for a device whose controller
    connects by itself)."""
    client = [*w.common, *w.client_zenoh]
    nodes = []
    for dev in scn.control.device_list:
        if dev not in external:
            nodes.append(w.node(dev, node_argv("controller_node", dev, *client,
                                               *w.summary_arg(dev))))
        elif external[dev] is not None:
            nodes.append(w.node(dev, ["/bin/sh", "-c", str(external[dev])],
                                env=external_env_of(scn, w, dev),
                                preexec=for_child("controller", scn.bus)))
    return nodes


def external_env_of(scn: Scenario, w: Wiring, dev: str) -> dict[str, str]:
    """What ``dev``'s external controller finds in its environment for this run."""
    return external_env(w.run_id, w.endpoint, dev, w.clock, w.speed, w.scenario,
                        w.client_config, frames_of(scn, dev))


def recorder_node(w: Wiring) -> Node:
    """The recorder, writing RUN_FOLDER/run.mcap."""
    rec = ["record", "--run", w.run_id, "-o", str(w.run_dir / "run.mcap"), "--scenario",
           str(w.scenario), "--port", str(w.port), *w.client_zenoh]
    return w.node("recorder", node_argv("recordings", *rec, *w.summary_arg("recorder")))


def viewer_node(w: Wiring, view: str) -> Node:
    """The live viewer: the native one (``spawn``), the web one (``web``), or saved to
    RUN_FOLDER/run.rrd (``save``)."""
    mode = {"spawn": ["--spawn", "--detach"], "web": ["--serve-web", "--detach"],
            "save": ["--save", str(w.run_dir / "run.rrd")]}[view]
    v = ["view", "--live", w.run_id, "--port", str(w.port), "--scenario", str(w.scenario),
         *mode, *w.client_zenoh]
    return w.node("viewer", node_argv("swingloop.cli", *v, *w.summary_arg("viewer")))


def pmu_node(w: Wiring, listen: tuple[str, int], rate: int, pdcs: int) -> Node:
    """The C37.118.2 server on ``listen`` at ``rate`` frames/s, holding the run until
    ``pdcs`` PDCs have turned data on."""
    args = [*w.common, "--listen", f"{listen[0]}:{listen[1]}", "--rate", str(rate),
            "--pdcs", str(pdcs), *w.client_zenoh]
    return w.node("c37118", node_argv("swingloop.c37118", *args, *w.summary_arg("c37118")))


def announce(log: Any, scn: Scenario, w: Wiring, nodes: list[Node],
             external: dict[str, str | None], hosts: Any) -> None:
    """The run's line (id, clock, endpoint, nodes, folder), and for each device whose
    controller connects by itself the environment it needs."""
    speed = "" if w.clock == "lockstep" else f", x{w.speed:g}"
    where = "" if hosts is None else " (namespace " + hosts.ns_a + ")"
    log(f"launch: run {w.run_id} ({w.clock}{speed}) on {w.endpoint}{where}; nodes: "
        f"{', '.join(n.name for n in nodes)}; folder {w.run_dir}")
    for dev, cmd in external.items():
        if cmd is None:
            env_text = " ".join(f"{k}={shlex.quote(v)}"
                                for k, v in external_env_of(scn, w, dev).items())
            log(f"launch: waiting up to {scn.bus.startup_timeout:g} s for your {dev} "
                f"controller: {env_text} (it must declare the liveliness token "
                f"swingloop/{w.run_id}/alive/{dev}; see docs/WIRE.md)")


def run_nodes(nodes: list[Node], *, keep_going: bool, log: Any, tolerate: set[str]
              ) -> tuple[list[str], bool]:
    """(nodes that died, interrupted): every node started, supervised to the end of the
    run (:func:`_supervise`), then stopped and its log closed, Ctrl-C included."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    died: list[str] = []
    interrupted = False
    try:
        for n in nodes:
            n.start(env)
            if n.preexec is not None and n.proc is not None:
                log(f"launch: external {n.name} runs {child_report(n.proc.pid)} (the "
                    "scheduling and CPUs of our controllers; mlock and gc are its own)")
        died = _supervise(nodes, keep_going, log, tolerate)
    except KeyboardInterrupt:
        interrupted = True
        log("launch: interrupted: stopping every node")
    finally:
        _stop_all(nodes, graceful=True)
        for n in nodes:
            if n.log is not None:
                n.log.close()
    return died, interrupted


def collect(w: Wiring, nodes: list[Node], died: list[str], interrupted: bool,
            csv: str | None, tolerate: set[str]) -> LaunchResult:
    """What the run left: each node's exit code and summary."""
    return LaunchResult(w.run_id, w.run_dir, w.clock, {n.name: n.code for n in nodes},
                        {n.name: n.summary() for n in nodes}, died, interrupted, csv,
                        tolerate)


def pmu_rate(scn: Scenario, rate: int | None) -> tuple[int, int]:
    """(frames/s, control frames per C37.118 frame) of the synchrophasor stream: ``rate``,
    or by default the control rate if C37.118.1 lists it, else the nominal frequency if it
    divides the control rate, else the largest listed rate that does. The rate must be one
    the standard lists for the plant's nominal frequency and divide the control rate."""
    f0 = nominal_frequency(scn)
    listed = reporting_rates(f0)
    control = 1.0 / scn.sim.control_period

    def divides(r: int) -> bool:
        every = control / r
        return abs(every - round(every)) <= 1e-9 * every and round(every) >= 1

    if rate is None:
        fits = [r for r in listed if divides(r)]
        rate = (int(round(control)) if round(control) in listed else
                int(round(f0)) if int(round(f0)) in fits else max(fits, default=listed[0]))
    if rate not in listed or not divides(rate):
        raise ParameterError(
            f"--c37118-rate {rate}: a C37.118 stream at {f0:g} Hz reports at "
            f"{', '.join(map(str, listed))} frames/s, and its rate must divide the control "
            f"rate ({control:g} frames/s, sim.control_period = {scn.sim.control_period:g} s)")
    return rate, int(round(control / rate))


def _supervise(nodes: list[Node], keep_going: bool, log: Any,
               tolerate: set[str] | None = None) -> list[str]:
    """Wait for the plant to finish; stop the rest when a node dies (unless ``keep_going``,
    or the node is one the run may lose, such as the recorder under
    ``bus.record_failure = "continue"``)."""
    plant, others = nodes[0], nodes[1:]
    died: list[str] = []
    while True:
        code = plant.code
        if code is not None:
            if code not in (0,):
                died.append("plant")
                log(f"launch: the plant exited with code {code}:\n{plant.log_tail()}")
            # controllers end by themselves when the plant ends the run
            _wait(others, timeout=END_EXIT_S)
            for n in others:
                if n.code is None:
                    died.append(n.name)
                    log(f"launch: {n.name} had not exited {END_EXIT_S:g} s after the plant "
                        "ended the run: stopped (a node exits once the plant's end event "
                        "says the run is over; docs/WIRE.md, 'End of run')")
            return died
        for n in others:
            c = n.code
            if c == 0:
                continue  # a node that ended cleanly (it saw the plant's end of run)
            if c is not None and n.name not in died:
                died.append(n.name)
                reason = (n.summary() or {}).get("error") or n.log_tail()
                log(f"launch: {n.name} died (exit code {c}): {reason}")
                if not keep_going and n.name not in (tolerate or set()):
                    return died
        time.sleep(POLL_S)


def _wait(nodes: list[Node], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    for n in nodes:
        if n.proc is None:
            continue
        try:
            n.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass


def _stop_all(nodes: list[Node], *, graceful: bool) -> None:
    """SIGINT (clean shutdown), then SIGTERM, then SIGKILL, a few seconds apart."""
    for sig, grace in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 2.0)):
        alive = [n for n in nodes if n.code is None]
        if not alive:
            return
        for n in alive:
            n.signal(sig)
        _wait(alive, grace)


def _fmt_ms(d: dict[str, Any] | None) -> str:
    if not d or not d.get("n"):
        return "-"
    return f"p50 {d['p50']:.3f} / p90 {d['p90']:.3f} / p99 {d['p99']:.3f} ms (n = {d['n']})"


def _reject_lines(node: str, examples: dict[str, list[str]], per_reason: int = 2
                  ) -> list[str]:
    """The first rejection reasons of each kind, in full (the node log has every one)."""
    out = []
    for kind, texts in sorted(examples.items()):
        for t in texts[:per_reason]:
            out.append(f"    {node} rejected {kind}: {t}")
    return out


def _hist_text(h: dict[str, int] | None) -> str:
    return ", ".join(f"{k} {v}" for k, v in (h or {}).items() if v) or "-"


def _timing_lines(p: dict[str, Any], clock: str) -> list[str]:
    """Timing quality: trust verdict, overrun causes, the lateness histogram, what each
    node was granted (realtime settings)."""
    tm = p.get("timing") or {}
    out = []
    if tm and clock == "realtime":
        causes = tm.get("overruns_by_cause") or {}
        out.append("  timing: " + ("trustworthy" if tm.get("trustworthy") else
                                   "NOT TRUSTWORTHY") + f" ({tm.get('why')}); overruns by "
                   "cause: " + ", ".join(f"{k.replace('_', ' ')} {v}"
                                          for k, v in causes.items()))
        win = tm.get("windows") or {}
        if win.get("count"):
            out.append(f"  trust windows ({win['length_s']:g} s): {win['text']}")
        out.append(f"  step lateness: {_hist_text((tm.get('late_ms') or {}).get('histogram'))}")
        scheduled = (p.get("realtime") or {}).get("sched", "other").startswith(("fifo", "rr"))
        if not tm.get("trustworthy") and not scheduled:
            out.append("  hint: --rt runs every node with realtime scheduling (see "
                       "`swingloop doctor`)")
    for dev, d in (p.get("rtt_ms") or {}).items():
        if d.get("histogram"):
            out.append(f"  round trip {dev}: {_hist_text(d['histogram'])}")
    return out


def _ingress_lines(p: dict[str, Any]) -> list[str]:
    """Per command key, when anything but valid commands came in: what arrived and where
    the rest was refused (the router's size filter drops larger puts before they arrive)."""
    out = []
    for dev, g in (p.get("ingress") or {}).items():
        bad = sum(v for k, v in (p.get("rejected") or {}).items() if k.startswith(f"{dev}:"))
        if not (bad or g.get("too_large") or g.get("rate_limited") or g.get("inbox_full")):
            continue
        out.append(f"  ingress {dev}/command: {g['payloads']} payloads, "
                   f"{g['bytes'] / 1e6:.2f} MB; refused unread: {g['too_large']} too large, "
                   f"{g['rate_limited']} over the rate limit, {g.get('inbox_full', 0)} "
                   f"with the plant's inbox full; rejected after decoding: {bad} "
                   f"(puts over {ROUTER_MAX_PAYLOAD} bytes never arrive: the router drops "
                   "them)")
    return out


def _granted_lines(r: LaunchResult) -> list[str]:
    out = []
    for name, s in r.summaries.items():
        g = (s or {}).get("realtime")
        asked = g and (g.get("sched") != "other" or g.get("mlock") or g.get("gc") != "auto"
                       or g.get("cpus") != "any" or g.get("refused"))
        if asked:
            out.append(f"  realtime {name}: {_granted_text(g)}")
    return out


def _granted_text(g: dict[str, Any]) -> str:
    text = (f"{g.get('sched')}, cpus {g.get('cpus')}, mlock {'on' if g.get('mlock') else 'off'},"
            f" gc {g.get('gc')}")
    return text + (f"; not granted: {'; '.join(g['refused'])}" if g.get("refused") else "")


def format_summary(r: LaunchResult) -> str:
    p = r.summaries.get("plant") or {}
    verdict = (p.get("verdict") or ("STABLE" if p.get("stable") else "UNSTABLE")) if p else ""
    # the verdict first: a run that completed is not a run that stayed in synchronism
    lines = [f"run {r.run_id} ({r.clock}): " + (f"{verdict.split(' ')[0]}; " if p else "")
             + ("the run completed" if r.ok else "the run FAILED")]
    if r.interrupted:
        lines.append("  interrupted by the user")
    if r.died:
        lines.append(f"  died: {', '.join(r.died)} (exit codes: "
                     + ", ".join(f"{k} {v}" for k, v in r.codes.items()) + ")")
    if p:
        if p.get("error"):
            lines.append(f"  plant: {p['error']}")
        peak = p.get("first_swing_peak_deg")
        lines.append(f"  {verdict}: first-swing peak "
                     + ("none (never turned back)" if peak is None else
                        f"{peak:.2f} deg (the angle itself)")
                     + f", max excursion {p.get('max_excursion_deg', math.nan):.2f} deg (from "
                     "the pre-fault angle), "
                     f"{p.get('steps')} steps in {p.get('wall_s', 0):.2f} s wall "
                     f"({p.get('steps_per_s', 0):.0f} steps/s)")
        for dev, d in (p.get("rtt_ms") or {}).items():
            lines.append(f"  loop round trip {dev} (the plant's clock): {_fmt_ms(d)}")
        for dev, c in (p.get("uplink") or {}).items():
            lines.append(f"  uplink {dev}: {c['sent']} frames, {c['delivered']} delivered, "
                         f"{c['dropped']} lost, {c['stale']} stale, {c['in_flight']} in "
                         "flight at the end")
        for dev, c in (p.get("downlink") or {}).items():
            lines.append(f"  downlink {dev}: {c['sent']} answers, {c['lost']} lost, "
                         f"{c['outage']} in outages, {c['held']} held back (FIFO), "
                         f"{(p.get('pending_at_end') or {}).get(dev, 0)} not yet due at the "
                         "end (taken in, to apply after the run's last step: the delay's "
                         f"worth); {(p.get('forged') or {}).get(dev, 0)} answers to frames it "
                         "never received (forged)")
        lines.append(f"  overruns (> threshold): {p.get('overruns', 0)} "
                     f"({100 * p.get('overrun_rate', 0):.3f} %), worst "
                     f"{p.get('max_late_ms', 0):.2f} ms late")
        lines += _timing_lines(p, r.clock)
        rej = p.get("rejected") or {}
        lines.append(f"  clamped: {p.get('clamped')}, rejected at the plant: "
                     f"{p.get('rejected_total', 0)}{f' {rej}' if rej else ''}, stale "
                     f"{p.get('stale') or 0}, watchdog {p.get('watchdog') or 0}")
    lines += _ingress_lines(p)
    lines += _reject_lines("plant", p.get("reject_examples") or {})
    for name, s in r.summaries.items():
        if name == "plant" or not s:
            continue
        if "measurements_received" in s:
            lines.append(f"  {name} ({s.get('law', '?')}): {s['measurements_received']} "
                         f"measurements, {s['gaps']} missed, {s['commands_sent']} commands "
                         f"sent, {s['rejected_total']} measurements rejected"
                         + (" (one the plant asks again counts each time)"
                            if s['rejected_total'] else ""))
            lines += _reject_lines(name, s.get("reject_examples") or {})
    pmu = r.summaries.get("c37118")
    if pmu:
        lines.append(f"  C37.118 at {pmu['address']} (IDCODE {pmu['idcode']}, {pmu['rate']} "
                     f"frames/s): {pmu['phasors_received']} frames from the plant, "
                     f"{len(pmu['pdcs'])} PDCs ("
                     + (", ".join(f"{c['address']} {c['data_frames']} data frames, "
                                  f"{c['ended']}" for c in pmu["pdcs"]) or "none")
                     + f"), {sum(pmu['refused'].values())} frames refused "
                     f"{pmu['refused'] or ''}, {pmu['dropped']} dropped for not reading"
                     + latency_text(pmu))
    rec = r.summaries.get("recorder")
    if rec and rec.get("error"):
        policy = ("the run went on without it (bus.record_failure = continue)"
                  if "recorder" in r.tolerated else "the run was stopped")
        lines.append(f"  recording: {rec['error']}; {policy}")
    elif rec:
        lines.append(f"  recording: {rec.get('file')}: {rec.get('messages', '?')} messages, "
                     f"{rec.get('gaps', '?')} sequence gaps, {rec.get('rejected', '?')} "
                     f"rejected payloads kept apart" + (" (interrupted, file finished)" if
                                                       rec.get("end") == "interrupted" else ""))
    lines += _granted_lines(r)
    lines.append(f"  files: {r.run_dir}" + (f", CSV {r.csv}" if r.csv else ""))
    return "\n".join(lines)
