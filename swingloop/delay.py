"""Delay sweep: CCT versus loop delay, and the largest delay that still survives the
paper's controlled clearing time."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bus.scenario import Scenario
from swingloop.studies import cct_task, survives_task
from swingloop.tasks import run_tasks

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
    """CCT at each delay (jitter and loss as in the scenario) and the survival limit.

    ``compensate`` sets the controllers' lead to the delay (they know their loop delay).
    """

    def changes(d: float) -> dict[str, Any]:
        return {"link__delay": d, "control__lead": d} if compensate else {"link__delay": d}

    delays = [round(float(d), 6) for d in
              (np.arange(0.0, 0.2001, 0.02) if delays is None else delays)]
    ref = {**PAPER_CCT, **(clear_ref or {})}
    tasks: list[Any] = []
    for c in controllers:
        for d in delays:
            ch = changes(d)
            tasks.append((("cct", c, d), cct_task, (scn, c, ch, tol, ref[c])))
            tasks.append((("ok", c, d), survives_task, (scn, c, ch, ref[c])))
    res = run_tasks(tasks, jobs=jobs, progress=progress)
    # refine the first failure on the grid to `resolution` by bisection, per controller
    brackets = {}
    for c in controllers:
        ok = [res[("ok", c, d)] for d in delays]
        first_bad = next((i for i, v in enumerate(ok) if not v), None)
        brackets[c] = (None if first_bad is None or first_bad == 0
                       else (delays[first_bad - 1], delays[first_bad]))
    while any(b is not None and b[1] - b[0] > resolution + 1e-12 for b in brackets.values()):
        mids = {c: round(0.5 * (b[0] + b[1]), 6) for c, b in brackets.items()
                if b is not None and b[1] - b[0] > resolution + 1e-12}
        r = run_tasks([(c, survives_task, (scn, c, changes(m), ref[c]))
                       for c, m in mids.items()], jobs=jobs, progress=progress)
        for c, m in mids.items():
            lo, hi = brackets[c]
            brackets[c] = (m, hi) if r[c] else (lo, m)
    curves = {}
    for c in controllers:
        ok = [res[("ok", c, d)] for d in delays]
        b = brackets[c]
        if b is not None:
            max_d = b[0]
        else:
            max_d = delays[-1] if ok[0] else float("nan")
        curves[c] = DelayCurve(c, delays, [res[("cct", c, d)].cct_s for d in delays], ref[c],
                               ok, max_d, all(ok))
    return DelaySweep(scn.name, curves)
