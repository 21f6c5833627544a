"""Stable or not, for many (scenario, clearing time) pairs, in tasks for the pool or a
cluster: lanes of the compiled trajectory engine where the pairs can share a task, one
trajectory each otherwise.

A pair is one trajectory of the study window (``fault.t_fault + study.window``, stopped at
loss of synchronism) and its verdict is the engine's status (``stable``,
``lost_synchronism``, ``non_finite``). Pairs whose scenarios are lanes of one another
(``swingloop.engine.trajectory.compatible``: they differ only in channels, PMU and clearing time)
and
whose loop is compiled run ``LANES`` at a time in one task
(``swingloop.engine.trajectory.run_lanes``);
the others run one by one (``swingloop.engine.dispatch.simulate``: the step engine for a loop with a
Python law). Either way the verdict of a pair depends on the pair alone, not on which
others share its task (a lane alone equals the same lane among others, bit for bit), so
results do not depend on how the work is split. ``SWINGLOOP_ENGINE=step`` runs everything
on the step engine (to compare, or to rule the trajectory engine out).
"""

from __future__ import annotations

import math
import os
from collections.abc import Hashable, Iterator, Sequence
from typing import Any

from plant_node.output import STABLE
from swingloop.bus.scenario import Scenario
from swingloop.engine.dispatch import ENGINE_ENV, STEP, simulate
from swingloop.engine.trajectory import compatible, run_lanes, unbatchable
from swingloop.tasks import Task, iter_tasks

LANES = 1024  # lanes per task

Item = tuple[Hashable, Scenario, float]  # (key, scenario, clearing time s)


def _duration(scn: Scenario) -> float:
    return scn.fault.t_fault + scn.study.window


def lanes_task(scns: list[Scenario], clears: list[float]) -> list[str]:
    """Statuses of one batched pass (a module-level task)."""
    return [str(s) for s in run_lanes(scns, clears=clears, duration=_duration(scns[0])).status]


def scalar_task(scn: Scenario, clear: float) -> list[str]:
    return [simulate(scn, clear=clear, duration=_duration(scn), stop_unstable=True).status]


def groups(items: Sequence[Item]) -> list[list[int]]:
    """Indices of ``items`` that can share batched passes (one list per group; a group of
    one is a pair for the scalar engine)."""
    if os.environ.get(ENGINE_ENV, "auto") == STEP:
        return [[i] for i in range(len(items))]
    bases: list[tuple[Scenario, bool, list[int]]] = []  # (base, batchable, members)
    for i, (_, scn, _) in enumerate(items):
        for base, _, idx in bases:
            if scn.study.window == base.study.window and compatible(base, scn) is None:
                idx.append(i)
                break
        else:
            bases.append((scn, unbatchable(scn) is None, [i]))
    out: list[list[int]] = []
    for _, ok, idx in bases:
        if ok and len(idx) > 1:
            out.append(idx)
        else:
            out.extend([i] for i in idx)
    return out


def tasks(items: Sequence[Item], *, jobs: int = 1, lanes: int = LANES,
          together: int = 1) -> list[tuple[Task, list[int]]]:
    """The tasks for ``items`` and the item indices each answers (in order). ``together``:
    consecutive items that must share a task (a Monte Carlo run's clearing times)."""
    out = []
    for idx in groups(items):
        if len(idx) == 1:
            i = idx[0]
            out.append(((("scalar", i), scalar_task, (items[i][1], items[i][2])), idx))
            continue
        per = max(together, min(lanes, math.ceil(len(idx) / max(jobs, 1))))
        per -= per % together
        for a in range(0, len(idx), per):
            part = idx[a:a + per]
            out.append(((("lanes", part[0]), lanes_task,
                         ([items[i][1] for i in part], [items[i][2] for i in part])), part))
    return out


def verdicts(items: Sequence[Item], *, jobs: int | None = None, progress: Any = None,
             scheduler: str | None = None, together: int = 1
             ) -> Iterator[list[tuple[Hashable, str]]]:
    """Batches of (key, status) as their tasks finish; ``progress`` counts pairs."""
    n_jobs = jobs or os.cpu_count() or 1
    plan = tasks(items, jobs=n_jobs, together=together)
    answers = {t[0]: idx for t, idx in plan}
    if progress is not None:
        progress.total = (progress.total or 0) + len(items)
        progress.refresh()
    for key, statuses in iter_tasks([t for t, _ in plan], jobs=jobs, scheduler=scheduler):
        idx = answers[key]
        if progress is not None:
            progress.update(len(idx))
        yield [(items[i][0], s) for i, s in zip(idx, statuses, strict=True)]


def stable_map(items: Sequence[Item], *, jobs: int | None = None, progress: Any = None,
               scheduler: str | None = None) -> dict[Hashable, bool]:
    """{key: stable} for every (key, scenario, clearing time)."""
    return {k: s == STABLE for batch in verdicts(items, jobs=jobs, progress=progress,
                                                 scheduler=scheduler) for k, s in batch}
