"""In-process mode: plant and controller loops in one process, simulated time, no bus.

This is the reference every other mode must equal: lockstep over the bus reproduces it bit
for bit, realtime differs only by what the clock and the transport really did.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from bus.scenario import Scenario
from plant_node.output import CSV_COLUMNS, SwingMonitor, csv_row
from plant_node.plant import Plant

__all__ = ["CSV_COLUMNS", "RunResult", "run"]


@dataclass
class RunResult:
    """Summary of one trajectory (simulated time)."""

    stable: bool
    max_excursion: float  # max of delta - delta_0 after the fault, rad
    first_swing_peak: float  # first local maximum of delta after the fault (NaN if none), rad
    t_unstable: float  # first instant delta - delta_0 > pi (inf when stable)
    steps: int
    delta0: float
    counters: dict[str, int] = field(default_factory=dict)


def run(scn: Scenario, *, clear: float | None = None, duration: float | None = None,
        loops: Iterable[Any] = (), on_row: Callable[[tuple[float, ...]], None] | None = None,
        stop_unstable: bool = False) -> RunResult:
    """Simulate one trajectory from the pre-fault equilibrium.

    ``loops`` are controller loops (see ``swingloop.loops``) stepped every control period;
    ``on_row`` receives each CSV row; ``stop_unstable`` ends the run at loss of synchronism.
    """
    plant = Plant(scn, clear=clear)
    loops = list(loops)
    duration = scn.sim.duration if duration is None else duration
    n = int(round(duration / scn.sim.step))
    spc = scn.sim.steps_per_control
    mon = SwingMonitor(plant.x[0], plant.t_on)
    for k in range(n + 1):
        out = plant.output() if (loops or on_row) else None
        if loops:
            u_frame = plant.u  # the commands in force when measurement k was taken
            if k % spc == 0:
                for lp in loops:
                    lp.on_measurement(k, out, u_frame)
            for lp in loops:
                cmd = lp.due(out.t)
                if cmd is not None:
                    plant.apply(*_merge(plant.u, lp.device, cmd))
        if on_row is not None:
            on_row(csv_row(out, plant.u))
        if k == n:
            break
        plant.step()
        if mon.update(plant.t, plant.x[0]) and stop_unstable:
            break
    counters = dict(vars(plant.counters))
    for lp in loops:
        counters.update(lp.counters())
    return RunResult(mon.stable, mon.max_excursion, mon.first_swing_peak, mon.t_unstable,
                     plant.k, mon.delta0, counters)


def _merge(u: tuple[float, float, float], device: str, cmd: Sequence[float]
           ) -> tuple[float, float, float]:
    if device == "smes":
        return (cmd[0], cmd[1], u[2])
    return (u[0], u[1], cmd[0])
