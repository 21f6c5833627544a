"""Compile every built-in kernel once, ahead of the runs that need it (``swingloop
prepare``), and tell when a run will have to.

What is compiled: the step engine's pieces (a short step-engine run of each built-in law
on each plant model, first, in this process) and then the trajectory engine for each plant
and pair of laws (``swingloop.engine.lanes``: one module per plant and pair, so they compile in
parallel without racing on a cache entry): on the single-machine plant every pair of laws
the registry lists whose ``kernel()`` exists with default settings, each device also
empty; on the PSS/E plant the pairs of the four ``twoarea`` scenarios (another case or
pair compiles on first use, once). Everything lands in the compile cache
(``swingloop.bus.jit.CACHE_DIR``); a later process loads it.
"""

from __future__ import annotations

import itertools
import time
from typing import Any, NamedTuple

from controller_node.law import load, registered
from swingloop.bus.jit import CACHE_DIR
from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import run
from swingloop.engine.trajectory import kernels, run_lanes
from swingloop.tasks import run_tasks

BASE = "paper_smes"  # the bundled scenario every built-in pair is compiled on
TWOAREA = ("twoarea", "twoarea_smes", "twoarea_sssc", "twoarea_both")  # compiled as they are (psse)


class Job(NamedTuple):
    label: str
    scenario: Scenario


def is_warm() -> bool:
    """Whether the compile cache of this source already holds compiled kernels."""
    return CACHE_DIR.is_dir() and any(CACHE_DIR.rglob("*.nbi"))


def _laws_for(device: str) -> list[str]:
    out = []
    for name in sorted(registered()):
        cls = load(name)
        if device in (getattr(cls, "DEVICES", None) or (device,)):
            out.append(name)
    return out


def jobs(base: Scenario, others: tuple[Scenario, ...] = ()) -> list[Job]:
    """One job per pair of built-in laws with a compiled form (and each device empty) on
    ``base``, and one per scenario of ``others`` (another plant's)."""
    out = [Job(f"{s.name} ({s.plant.model})", s) for s in others if kernels(s)[1] is None]
    for smes, sssc in itertools.product([None, *_laws_for("smes")],
                                        [None, *_laws_for("sssc")]):
        devices = ",".join(d for d, law in (("smes", smes), ("sssc", sssc)) if law) or "none"
        scn = base.replace(control__devices=devices, control__smes=smes or "fuzzy",
                           control__sssc=sssc or "fuzzy")
        if kernels(scn)[1] is None:
            out.append(Job(f"smes={smes or '-'} sssc={sssc or '-'}", scn))
    return out


def compile_pieces(scns: list[Scenario]) -> None:
    """The step engine's pieces of every job (each law's kernel and what it inlines)."""
    for scn in scns:
        run(scn, clear=0.001, duration=0.02)


def compile_lanes(scn: Scenario) -> None:
    """One pair's trajectory engine, on a 20 ms run."""
    run_lanes([scn], clears=[0.001], duration=0.02)


def prepare(base: Scenario, others: tuple[Scenario, ...] = (), *, jobs_n: int | None = None,
            progress: Any = None) -> dict[str, Any]:
    """Compile every job; returns what was done and how long it took (s)."""
    t0 = time.perf_counter()
    todo = jobs(base, others)
    tasks = [(("pieces",), compile_pieces, ([j.scenario for j in todo],))]
    tasks += [((j.label,), compile_lanes, (j.scenario,)) for j in todo]
    run_tasks(tasks, jobs=jobs_n, progress=progress)
    return {"cache": str(CACHE_DIR), "jobs": len(todo),
            "total_s": round(time.perf_counter() - t0, 2)}
