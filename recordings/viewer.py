"""Bus or MCAP -> Rerun, with a blueprint that opens on simulated time.

Rerun cannot decode JSON MCAP channels, so messages are converted here: each message
becomes rows of a few scalar entities, batched and sent with ``send_columns`` (per-message
``rr.log`` left a live viewer seconds behind at 1 kHz). Entities:

- ``/swing/delta_true`` (the angle the plant's swing monitor watches), ``/swing/delta_line``
  (the angle the estimators rebuild), both the plant's truth, deg; ``/swing/<dev>_estimate``
- ``/omega/true`` (the rate of ``delta_line``), ``/omega/<dev>_estimate`` (rad/s)
- ``/machines/<name>``: every machine's rotor angle from the inertia centre (deg), for a
  plant model of several machines (its truth's ``machines`` and ``delta_coi``)
- ``/line/P_A``, ``/line/P_B``, ``/line/V_M`` (pu)
- ``/control/<status>``: the commands in force at the plant (``u_P``, ``u_Q``, ``u_sssc``,
  the status fields every measurement carries: after the downlink and the clamp), pu
- ``/latency/<dev>_uplink_sim_ms``: a frame's age when an impaired uplink delivered it
  (simulated ms); ``/latency/<dev>_transport_wall_ms``: the wall round trip as the recorder
  saw it (a command's arrival minus the arrival of the frame it answers, one clock; no
  stamp a sender wrote enters it), which adds to the loop delay in realtime only
- ``/timing/late_ms``, ``work_ms``, ``bus_ms``: the plant's per-step wall timing (the
  ``plant/timing`` channel: lateness, computing, bus), ms; ``/timing/window_worst_ms``: each
  trust window's latest step, held over the window, and ``/timing/windows``, a warning line
  per untrustworthy window (its stretch, worst step and overruns)
- ``/phase/<dev>``: the (delta, omega) phase plane of the controller's estimate (Fig 14),
  a static strip (x = delta in deg, y = 20 omega in rad/s, drawn upwards) re-sent whole;
  past :data:`PHASE_POINTS` points every other one is dropped and the rest kept at half the
  rate, so a long run keeps its whole trajectory in fixed memory

The converter's memory is fixed whatever the run's length: columns are sent and dropped
every batch, frame arrivals are a bounded map, re-published measurements are recognised by
their seq.

Viewers are always started by us with ``--bind 127.0.0.1`` and analytics off.
"""

from __future__ import annotations

import functools
import math
import subprocess
import time
from collections import defaultdict
from collections.abc import Callable, Iterable
from typing import Any, ClassVar

from msgspec import UNSET

from recordings.legacy import RecordedState, read
from recordings.mcapio import message_type
from swingloop.bus.devices import DEVICES, STATUS_FIELDS
from swingloop.bus.messages import (
    COMMAND_TYPES,
    Command,
    Event,
    Measurement,
    MessageError,
    Phasors,
    PlantState,
    Timing,
    decode,
)

TIMELINE = "sim_time"
_DEVICE_OF = {cls: dev for dev, cls in COMMAND_TYPES.items()}
FRAME_LOG = 8192  # frames whose arrival is kept for the round trip
PHASE_POINTS = 20000  # phase-plane points kept per device (then thinned by half)
BATCH_S = 0.05  # live mode: send what accumulated every 50 ms of wall time


# Every series gets an explicit colour (the web viewer otherwise draws some pairs, such as
# u_P and u_Q, in one colour): per view, the leaves in this order take the palette in turn.
PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))
LATENCY_KINDS = (("uplink_sim_ms", "measurement age on arrival (simulated ms, t_recv - t; "
                  "impaired uplinks only)"),
                 ("transport_wall_ms", "transport round trip (wall ms; adds to the loop "
                  "delay in realtime)"))
SERIES: dict[str, tuple[str, ...]] = {
    "/swing": ("delta_true", "delta_line", *(f"{d}_estimate" for d in DEVICES)),
    "/omega": ("true", *(f"{d}_estimate" for d in DEVICES)),
    "/line": ("P_A", "P_B", "V_M"),
    "/control": STATUS_FIELDS,
    "/latency": tuple(f"{d}_{k}" for d in DEVICES for k, _ in LATENCY_KINDS),
    "/timing": ("late_ms", "work_ms", "bus_ms", "window_worst_ms"),
}


def _part(name: str) -> str:
    """A name as one entity-path part (Rerun escapes all but letters, digits, _ - .)."""
    return "".join(c if c.isalnum() or c in "_-." else "_" for c in name)


def colour(entity: str) -> tuple[int, int, int]:
    """The fixed colour of a series entity."""
    origin, _, leaf = entity.rpartition("/")
    leaves = SERIES.get(origin, ())
    i = leaves.index(leaf) if leaf in leaves else sum(map(ord, leaf))
    return PALETTE[i % len(PALETTE)]


def blueprint() -> Any:
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/swing", name="power angle (deg)"),
                rrb.TimeSeriesView(origin="/omega", name="omega (rad/s)"),
                rrb.TimeSeriesView(origin="/line", name="line power and voltage at M (pu)"),
                rrb.TimeSeriesView(origin="/machines", name="every machine's angle from the "
                                   "inertia centre (deg)"),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/control", name="device commands (pu)"),
                rrb.TimeSeriesView(origin="/latency", name="loop delay: link model "
                                   "(simulated ms) and transport (wall ms)"),
                rrb.TimeSeriesView(origin="/timing", name="plant step timing (wall ms): "
                                   "lateness, computing, bus"),
                rrb.TextLogView(origin="/timing/windows", name="untrustworthy windows"),
                rrb.Spatial2DView(origin="/phase", name="phase plane: delta (deg) vs omega"),
            ),
        ),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )


class Converter:
    """Messages -> column batches (entity -> (times, values)); pure bookkeeping."""

    def __init__(self, omega_s: float = 2 * math.pi * 50.0) -> None:
        self.omega_s = omega_s  # rad/s per pu of speed (the scenario's nominal frequency)
        self.cols: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
        self.phase: dict[str, Thinned] = defaultdict(Thinned)
        self.texts: list[tuple[str, float, str]] = []  # (entity, t, warning) to send
        self.counts: dict[str, int] = defaultdict(int)
        self.skipped = 0
        self.styled: set[str] = set()  # entities whose colour and name were sent
        self.meas_last = -1  # the newest measurement drawn (a re-publication repeats it)
        self.frame_log: dict[tuple[str, int], int] = {}  # (frames key, seq) -> log ns

    def _log_frame(self, key: tuple[str, int], log_ns: int) -> None:
        """Remember when a frame was recorded (the first time), bounded to FRAME_LOG."""
        log = self.frame_log
        log.setdefault(key, log_ns)
        while len(log) > FRAME_LOG:  # bounded, whatever the run's length
            del log[next(iter(log))]

    @staticmethod
    def label(entity: str) -> str:
        leaf = entity.rpartition("/")[2]
        for kind, text in LATENCY_KINDS:
            if leaf.endswith(kind):
                return f"{leaf[: -len(kind) - 1]}: {text}"
        return leaf

    def _add(self, entity: str, t: float, v: float) -> None:
        if math.isfinite(v):
            ts, vs = self.cols[entity]
            ts.append(t)
            vs.append(v)

    def feed(self, topic: str, payload: bytes, log_ns: int) -> None:
        cls = message_type(topic)
        if cls is None:
            self.skipped += 1
            return
        try:
            m = read(cls, payload)
        except MessageError:
            self.skipped += 1
            return
        self.counts[cls.__name__] += 1
        handler = handler_of(type(m))
        if handler is not None:
            handler(self, topic, m, log_ns)

    def _on_state(self, topic: str, m: PlantState, log_ns: int) -> None:
        t = m.t
        self._add("/swing/delta_true", t, math.degrees(m.monitored))
        self._add("/swing/delta_line", t, math.degrees(m.line_angle))
        self._add("/omega/true", t, m.line_rate)
        for name, d in zip(getattr(m, "machines", ()), getattr(m, "delta_coi", ()),
                           strict=True):
            self._add(f"/machines/{_part(name)}", t, math.degrees(d))

    def _on_recorded_state(self, topic: str, m: RecordedState, log_ns: int) -> None:
        """A plant/state recorded before the models' own truth (``omega`` in pu)."""
        t = m.t
        self._add("/swing/delta_true", t, math.degrees(m.delta))
        self._add("/swing/delta_line", t, math.degrees(m.delta_line))
        self._add("/omega/true", t, self.omega_s * (m.omega - 1.0))

    def _on_measurement(self, topic: str, m: Measurement, log_ns: int) -> None:
        """The plant's own frames, or those a device's uplink delivered (its own key)."""
        if topic.endswith("/plant/measurement"):
            self._on_plant_frame(m, log_ns)
        else:
            self._on_device_frame(topic.rsplit("/", 2)[-2], m, log_ns)

    def _on_device_frame(self, dev: str, m: Measurement, log_ns: int) -> None:
        self._log_frame((dev, m.seq), log_ns)
        if m.t_recv is not UNSET:  # a frame as an impaired uplink delivered it
            self._add(f"/latency/{dev}_uplink_sim_ms", m.t, (m.t_recv - m.t) * 1e3)

    def _on_plant_frame(self, m: Measurement, log_ns: int) -> None:
        self._log_frame(("plant", m.seq), log_ns)
        if m.seq <= self.meas_last:
            return  # a lockstep re-publication: already drawn
        self.meas_last = m.seq
        t = m.t
        self._add("/line/P_A", t, m.P_A)
        self._add("/line/P_B", t, m.P_B)
        self._add("/line/V_M", t, m.V_M)
        for name in STATUS_FIELDS:
            self._add(f"/control/{name}", t, getattr(m, name))

    def _on_command(self, topic: str, m: Command, log_ns: int) -> None:
        """The estimate a command carries, and its transport round trip (wall ms)."""
        dev, t = _DEVICE_OF[type(m)], m.t
        e = m.estimate
        if e is not UNSET and e.valid:
            self._add(f"/swing/{dev}_estimate", t, math.degrees(e.delta))
            self._add(f"/omega/{dev}_estimate", t, e.omega)
            self.phase[dev].append((math.degrees(e.delta), e.omega))
        log = self.frame_log
        sent = log.get((dev, m.answers), log.get(("plant", m.answers)))
        if sent is not None:
            self._add(f"/latency/{dev}_transport_wall_ms", t, (log_ns - sent) / 1e6)

    def _on_timing(self, topic: str, m: Timing, log_ns: int) -> None:
        """Per-step lateness, computing and bus time (us on the wire, ms drawn), and the
        trust windows: each one's worst step, and a warning line per untrustworthy one."""
        for i, (late, work, bus) in enumerate(zip(m.late_us, m.work_us, m.bus_us,
                                                  strict=True)):
            ti = m.t + i * m.step
            self._add("/timing/late_ms", ti, late / 1e3)
            self._add("/timing/work_ms", ti, work / 1e3)
            self._add("/timing/bus_ms", ti, bus / 1e3)
        for w in m.windows or ():
            for tw in (w.t0, w.t1):
                self._add("/timing/window_worst_ms", tw, w.worst_late_us / 1e3)
            if not w.trustworthy:
                self.texts.append(("/timing/windows", w.t0, (
                    f"untrustworthy window {w.t0:g}-{w.t1:g} s: worst step "
                    f"{w.worst_late_us / 1e3:.3g} ms late, {w.overruns} overruns in "
                    f"{w.steps} steps")))

    # message type -> what it draws, (self, topic, message, log ns) -> None; None: only
    # counted (the time series carry the story of events; phasors repeat the frame)
    ON: ClassVar[dict[type, Callable[..., None] | None]] = {
        PlantState: _on_state, RecordedState: _on_recorded_state,
        Measurement: _on_measurement, Command: _on_command, Timing: _on_timing,
        Event: None, Phasors: None}

    def flush(self, rec: Any) -> int:
        """Send every accumulated column to ``rec``; returns rows sent."""
        import numpy as np
        import rerun as rr

        n = 0
        for entity, (ts, vs) in self.cols.items():
            if entity not in self.styled:
                self.styled.add(entity)
                rr.log(entity, rr.SeriesLines(colors=[colour(entity)],
                                              names=[self.label(entity)]),
                       static=True, recording=rec)
            if ts:
                rr.send_columns(entity, indexes=[rr.TimeColumn(
                    TIMELINE, duration=np.asarray(ts, dtype=np.float64))],
                    columns=rr.Scalars.columns(scalars=np.asarray(vs, dtype=np.float64)),
                    recording=rec)
                n += len(ts)
        self.cols.clear()
        for entity, t, text in self.texts:
            rr.set_time(TIMELINE, duration=t, recording=rec)
            rr.log(entity, rr.TextLog(text, level=rr.TextLogLevel.WARN), recording=rec)
        self.texts.clear()
        for dev, pts in self.phase.items():
            if pts.changed:
                # the whole trajectory so far as one strip (Fig 14); y up is omega
                rr.log(f"/phase/{dev}", rr.LineStrips2D([[(d, -w * 20.0)
                                                          for d, w in pts.points]]),
                       static=True, recording=rec)
                pts.changed = False
        return n


@functools.cache
def handler_of(kind: type) -> Callable[..., None] | None:
    """The row of :attr:`Converter.ON` for a message class: its own, else its nearest
    base's (each device's command and each plant model's truth subclass one type)."""
    return next((Converter.ON[c] for c in kind.__mro__ if c in Converter.ON), None)


class Thinned:
    """A trajectory in at most :data:`PHASE_POINTS` points: when full, every other point
    is dropped and from then on only every ``stride``-th new point is kept."""

    def __init__(self) -> None:
        self.points: list[tuple[float, float]] = []
        self.stride, self._skip, self.changed = 1, 0, False

    def append(self, p: tuple[float, float]) -> None:
        self._skip += 1
        if self._skip < self.stride:
            return
        self._skip = 0
        self.points.append(p)
        self.changed = True
        if len(self.points) >= PHASE_POINTS:
            del self.points[1:-1:2]  # the first and the newest stay
            self.stride *= 2


def open_recording(run_id: str | None = None, *, save: str | None = None,
                   connect: str | None = None) -> Any:
    import rerun as rr

    rec = rr.RecordingStream("swingloop", recording_id=run_id, make_default=False)
    if save:
        rec.save(save, default_blueprint=blueprint())
    elif connect:
        rec.connect_grpc(connect, default_blueprint=blueprint())
    return rec


def convert(records: Iterable[tuple[str, int, bytes]], rec: Any, *, batch: int = 20000,
            omega_s: float = 2 * math.pi * 50.0) -> dict[str, Any]:
    """(topic, log_time, data) messages (``mcapio.iter_raw``) into ``rec``, as fast as
    possible; returns counts."""
    conv = Converter(omega_s)
    n = rows = 0
    for topic, log_time, data in records:
        conv.feed(topic, data, log_time)
        n += 1
        if n % batch == 0:
            rows += conv.flush(rec)
    rows += conv.flush(rec)
    return {"messages": n, "rows": rows, "skipped": conv.skipped, "by_type": dict(conv.counts)}


def start_viewer(*, web: bool, port: int | None = None
                 ) -> tuple[subprocess.Popen[bytes], str, str | None]:
    """Start the viewer binary bound to 127.0.0.1.

    Returns (process, gRPC URL to log to, web page URL or None).
    """
    from urllib.parse import quote

    from recordings.rerun_env import analytics_off, rerun_bin
    from swingloop.bus.session import free_port

    analytics_off()
    port = port or free_port()
    argv = [str(rerun_bin()), "--bind", "127.0.0.1", "--port", str(port)]
    page = None
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    if web:
        web_port = free_port()
        argv += ["--serve-web", "--web-viewer-port", str(web_port)]
        page = f"http://127.0.0.1:{web_port}/?url={quote(url, safe='')}"
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, start_new_session=True)
    return proc, url, page


def live(session: Any, run_id: str, rec: Any, *, stop: Any, batch_s: float = BATCH_S,
         grace: float = 0.3, max_drain: float = 20.0,
         omega_s: float = 2 * math.pi * 50.0) -> dict:
    """Subscribe to a run on the bus and stream it into ``rec`` until the plant ends it
    (then until the bus has been quiet for ``grace`` s: other nodes' last messages may
    arrive after the plant's end event)."""
    import queue

    from swingloop.bus.keys import Keys

    keys = Keys(run_id)
    q: queue.Queue[tuple[str, bytes, int]] = queue.Queue()
    sub = session.declare_subscriber(keys.all, lambda s: q.put(
        (str(s.key_expr), s.payload.to_bytes(), time.time_ns())))
    token = session.liveliness().declare_token(keys.alive("viewer"))
    conv = Converter(omega_s)
    n = 0
    ended_at = None
    last = time.monotonic()
    next_flush = last + batch_s
    while not stop.is_set():
        now = time.monotonic()
        if ended_at is not None and (now - last >= grace or now - ended_at > max_drain):
            break
        try:
            topic, payload, ns = q.get(timeout=max(0.0, min(next_flush - now, grace)))
            conv.feed(topic, payload, ns)
            n += 1
            last = time.monotonic()
            if topic == keys.events and ended_at is None:
                try:
                    ev = decode(Event, payload)
                    if ev.source == "plant" and ev.kind == "end":
                        ended_at = last
                except MessageError:
                    pass
        except queue.Empty:
            pass
        if time.monotonic() >= next_flush:
            conv.flush(rec)
            next_flush = time.monotonic() + batch_s
    conv.flush(rec)
    del sub, token
    return {"messages": n, "by_type": dict(conv.counts), "skipped": conv.skipped}
