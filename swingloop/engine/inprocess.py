"""In-process mode on the step engine: the loop engine with runners called directly, in
simulated time.

Lockstep over the bus drives the same :class:`~plant_node.loop.PlantLoop` with the same
replies (bit for bit), realtime differs only by what the clock and the transport really
did; the trajectory engine (``swingloop.engine.trajectory``) runs the same compiled pieces in one
call and equals it bit for bit. ``swingloop.engine.dispatch`` picks between them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from controller_node.runner import Runner
from plant_node.loop import Answer, PlantLoop, Tick, drive
from swingloop.bus.devices import DEVICES
from swingloop.bus.scenario import Scenario

__all__ = ["RunResult", "make_runners", "run"]


@dataclass
class RunResult:
    """Summary of one trajectory (simulated time)."""

    status: str  # stable, lost_synchronism, non_finite
    max_excursion: float  # max of delta - delta_0 after the fault, rad
    first_swing_peak: float  # first local maximum above delta_0 after the fault (NaN: none), rad
    t_unstable: float  # first instant delta - delta_0 > pi (inf when stable)
    steps: int
    delta0: float
    verdict: str
    counters: dict[str, Any] = field(default_factory=dict)
    engine: str = "step"  # which engine ran it: step or trajectory
    why: str = ""  # why that engine (engine.dispatch)

    @property
    def stable(self) -> bool:
        return self.status == "stable"


def make_runners(scn: Scenario, *, record: bool = False) -> list[Runner]:
    """One runner per device in the loop, with the scenario's law for it."""
    return [Runner(scn, d, record=record) for d in scn.control.device_list]


class InProcessClock:
    """Simulated time, no transport: each frame goes to its runner when its uplink delivers
    it (at once for an ideal uplink)."""

    def __init__(self, loop: PlantLoop, runners: Sequence[Any],
                 on_row: Callable[[tuple[float, ...]], None] | None, truth: bool) -> None:
        self.loop, self.runners, self.on_row = loop, runners, on_row
        self.by_device = {r.device: r for r in runners}
        # a runner for no device of the loop is an observer: it sees each frame at its source
        self.observers = [r for r in runners if r.device not in loop.devices]
        self.truth = truth or loop.scn.control.estimator == "ideal"

    def before(self, k: int) -> None:
        pass

    def exchange(self, tick: Tick) -> Iterator[Answer]:
        if tick.frame is not None:
            for o in self.observers:
                o.answer(tick.frame)
        for dev, frame in tick.inbox:
            rep = self.by_device[dev].answer(frame)
            if rep is not None:  # it leaves when the frame arrived: computing takes no time
                yield Answer(rep.device, rep.answers, frame.received, rep.values)

    def after(self, tick: Tick, clamped: tuple[str, ...]) -> None:
        if self.on_row is not None:
            self.on_row(self.loop.model.csv_row(tick.out, self.loop.model.u))


def run(scn: Scenario, *, clear: float | None = None, duration: float | None = None,
        runners: Iterable[Any] | None = None,
        on_row: Callable[[tuple[float, ...]], None] | None = None,
        stop_unstable: bool = False, truth: bool = False) -> RunResult:
    """Simulate one trajectory from the pre-fault equilibrium.

    ``runners`` answer the measurements (default: the scenario's laws, see
    :func:`make_runners`; any object with ``device`` and ``answer(frame) -> Reply | None``
    will do; one whose ``device`` is not a device of the table observes every frame at its
    source); ``on_row`` receives each CSV row; ``stop_unstable`` ends the run at loss of
    synchronism. A non-finite state always ends it (status ``non_finite``). ``truth`` puts
    the plant's truth into every frame (it is there anyway for the ``ideal`` estimator).
    """
    runners = make_runners(scn) if runners is None else list(runners)
    devices = tuple(d for d in DEVICES if any(r.device == d for r in runners))
    loop = PlantLoop(scn, clear=clear, devices=devices,
                     outputs=bool(runners) or on_row is not None)
    duration = scn.sim.duration if duration is None else duration
    n = int(round(duration / scn.sim.step))
    drive(loop, n, InProcessClock(loop, runners, on_row, truth), stop_on_failure=stop_unstable)
    counters = loop.counters()
    m = loop.mon
    return RunResult(m.status, m.max_excursion, m.first_swing_peak, m.t_unstable,
                     loop.model.k, m.delta0, m.verdict(loop.t, scn.study.window), counters)
