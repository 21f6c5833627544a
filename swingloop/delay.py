"""Delay sweep: CCT versus loop delay, and the largest delay that still survives the
paper's controlled clearing time."""

from __future__ import annotations

from collections.abc import Callable, Hashable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from swingloop.bus.scenario import Scenario
from swingloop.studies import cct_task, with_controller
from swingloop.tasks import run_tasks
from swingloop.verdicts import stable_map

PAPER_CCT = {"none": 0.294, "smes": 0.373, "sssc": 0.330}


@dataclass
class DelayCurve:
    controller: str
    delays_s: list[float]
    cct_s: list[float]
    clear_ref_s: float  # the paper's controlled CCT, the fault every delay must survive
    survives: list[bool]  # at each delay, for a fault cleared at clear_ref_s
    max_delay_s: float  # largest delay (1 ms resolution) surviving, all smaller ones too
    all_survive: bool  # True when even the largest delay swept survives


@dataclass
class DelaySweep:
    scenario: str
    curves: dict[str, DelayCurve]

    def to_dict(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "curves": {c: asdict(v) for c, v in
                                                      self.curves.items()}}


def delay_sweep(scn: Scenario, *, controllers: tuple[str, ...] = ("smes", "sssc"),
                delays: Any = None, clear_ref: dict[str, float] | None = None,
                jobs: int | None = None, progress: Any = None, tol: float = 5e-4,
                resolution: float = 0.001, compensate: bool = False) -> DelaySweep:
    """CCT at each delay (jitter and loss as in the scenario) and the survival limit: the
    largest delay that survives the paper's controlled CCT (another plant model: the
    scenario's own fault.clear), or ``clear_ref``.

    ``compensate`` sets the controllers' lead to the delay (they know their loop delay).
    """

    def changes(d: float) -> dict[str, Any]:
        return {"link__delay": d, "control__lead": d} if compensate else {"link__delay": d}

    delays = [round(float(d), 6) for d in
              (np.arange(0.0, 0.2001, 0.02) if delays is None else delays)]
    own = {} if scn.plant.model == "smib" else {c: scn.fault.clear for c in controllers}
    ref = {**PAPER_CCT, **own, **(clear_ref or {})}
    tasks = [(("cct", c, d), cct_task, (scn, c, changes(d), tol, ref[c]))
             for c in controllers for d in delays]
    res = run_tasks(tasks, jobs=jobs, progress=progress)
    res.update(stable_map([(("ok", c, d), with_controller(scn, c, **changes(d)), ref[c])
                           for c in controllers for d in delays], jobs=jobs,
                          progress=progress))
    limits = refine_limits(
        scn, {c: (c, changes, ref[c], [res[("ok", c, d)] for d in delays]) for c in controllers},
        delays, jobs=jobs, progress=progress, resolution=resolution)
    curves = {}
    for c in controllers:
        ok = [res[("ok", c, d)] for d in delays]
        curves[c] = DelayCurve(c, delays, [res[("cct", c, d)].cct_s for d in delays], ref[c],
                               ok, limits[c], all(ok))
    return DelaySweep(scn.name, curves)


Changes = Callable[[float], dict[str, Any]]


def refine_limits(scn: Scenario, cases: dict[Hashable, tuple[str, Changes, float, list[bool]]],
                  delays: list[float], *, jobs: int | None = None, progress: Any = None,
                  resolution: float = 0.001) -> dict[Hashable, float]:
    """Per case ``(controller, changes(delay), clear, survives at each grid delay)``: the
    largest delay surviving ``clear`` with every smaller grid delay surviving too, refined
    by bisection between the last good and the first bad grid point (all cases at once).
    The largest delay swept when all survive; NaN when even the first fails."""
    brackets: dict[Hashable, tuple[float, float] | None] = {}
    out: dict[Hashable, float] = {}
    for k, (_, _, _, ok) in cases.items():
        first_bad = next((i for i, v in enumerate(ok) if not v), None)
        if first_bad is None:
            out[k] = delays[-1]
        elif first_bad == 0:
            out[k] = float("nan")
        else:
            brackets[k] = (delays[first_bad - 1], delays[first_bad])
    while brackets:
        mids = {k: round(0.5 * (lo + hi), 6) for k, (lo, hi) in brackets.items()}
        r = stable_map([(k, with_controller(scn, cases[k][0], **cases[k][1](m)), cases[k][2])
                        for k, m in mids.items()], jobs=jobs, progress=progress)
        for k, m in mids.items():
            lo, hi = brackets[k]
            lo, hi = (m, hi) if r[k] else (lo, m)
            if hi - lo > resolution + 1e-12:
                brackets[k] = (lo, hi)
            else:
                del brackets[k]
                out[k] = lo
    return out


def max_delays(scn: Scenario, cases: dict[Hashable, tuple[str, Changes, float]], *,
               delays: Any = None, jobs: int | None = None, progress: Any = None,
               resolution: float = 0.001) -> dict[Hashable, float]:
    """The largest delay surviving each case's clearing time (``changes(delay)`` gives the
    scenario changes at a delay): a grid, then bisection (:func:`refine_limits`)."""
    delays = [round(float(d), 6) for d in
              (np.arange(0.0, 0.2001, 0.025) if delays is None else delays)]
    res = stable_map([((k, d), with_controller(scn, c, **ch(d)), clear)
                      for k, (c, ch, clear) in cases.items() for d in delays],
                     jobs=jobs, progress=progress)
    full = {k: (c, ch, clear, [res[(k, d)] for d in delays])
            for k, (c, ch, clear) in cases.items()}
    return refine_limits(scn, full, delays, jobs=jobs, progress=progress,
                         resolution=resolution)
