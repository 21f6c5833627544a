"""Which engine runs a trajectory, and why: the trajectory engine (one compiled call) when
the plant and every law in the loop have a compiled form, else the step engine (Python
orchestration of the same compiled pieces, and Python laws). ``SWINGLOOP_ENGINE=step``
runs everything on the step engine (to compare, or to rule the trajectory engine out).

Every study and ``swingloop.api`` call goes through :func:`simulate`; its result says which
engine ran (``RunResult.engine``) and why (``RunResult.why``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import RunResult, run
from swingloop.engine.trajectory import LaneResult, kernels, run_lanes

ENGINE_ENV = "SWINGLOOP_ENGINE"  # "step": every trajectory on the step engine
TRAJECTORY, STEP = "trajectory", "step"


class Choice(NamedTuple):
    engine: str  # trajectory or step
    why: str


def choose(scn: Scenario) -> Choice:
    """The engine for the scenario's loop, and the reason in words."""
    if os.environ.get(ENGINE_ENV, "auto") == STEP:
        return Choice(STEP, f"{ENGINE_ENV}=step")
    why = kernels(scn)[1]
    if why is not None:
        return Choice(STEP, why)
    return Choice(TRAJECTORY, "the plant and every law in the loop are compiled")


def simulate(scn: Scenario, *, clear: float | None = None, duration: float | None = None,
             stop_unstable: bool = False,
             on_row: Callable[[tuple[float, ...]], None] | None = None) -> RunResult:
    """One trajectory from the pre-fault equilibrium with the scenario's loop, on the
    engine :func:`choose` picks (the step engine's :func:`~swingloop.engine.inprocess.run`
    otherwise:
    the same arguments, the same result to the bit)."""
    c = choose(scn)
    duration = scn.sim.duration if duration is None else duration
    if c.engine == STEP:
        res = run(scn, clear=clear, duration=duration, stop_unstable=stop_unstable,
                  on_row=on_row)
        res.why = c.why
        return res
    clear = scn.fault.clear if clear is None else clear
    r = run_lanes([scn], clears=[clear], duration=duration, stop_unstable=stop_unstable,
                  rows=on_row is not None)
    if on_row is not None:
        for row in r.rows[0].tolist():
            on_row(tuple(row))
    return lane_result(scn, r, 0, c.why)


def trajectory(scn: Scenario, *, clear: float | None = None, duration: float | None = None
               ) -> tuple[RunResult, np.ndarray]:
    """:func:`simulate` with its CSV rows as one float64 array (n rows, the model's
    ``csv_columns``): the trajectory engine's own array, without a Python tuple per row."""
    c = choose(scn)
    if c.engine == STEP:
        rows: list[tuple[float, ...]] = []
        res = simulate(scn, clear=clear, duration=duration, on_row=rows.append)
        return res, np.asarray(rows, dtype=float)
    duration = scn.sim.duration if duration is None else duration
    clear = scn.fault.clear if clear is None else clear
    r = run_lanes([scn], clears=[clear], duration=duration, rows=True)
    return lane_result(scn, r, 0, c.why), r.rows[0]


def lane_result(scn: Scenario, r: LaneResult, i: int, why: str) -> RunResult:
    """Lane i of a :class:`~swingloop.engine.trajectory.LaneResult` as a RunResult."""
    steps = int(r.steps[i])
    mon = r.monitor(i)
    counters: dict[str, Any] = {"steps": steps}
    for d, c in r.counters.items():
        for name, v in c.items():
            counters.setdefault(name, {})[d] = int(np.asarray(v)[i])
    return RunResult(mon.status, mon.max_excursion, mon.peak, mon.t_unstable, steps,
                     r.delta0, mon.verdict(steps * scn.sim.step, scn.study.window), counters,
                     TRAJECTORY, why)
