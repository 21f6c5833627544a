"""Studies on the in-process core: CCT, loadability (CCT versus P0).

CCT definition (printed with every result): the largest fault duration t_cl for which the
rotor angle relative to the infinite bus stays below delta_0 + pi over the whole window
after the fault instant, found by bisection to ``study.tol``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bus.scenario import Scenario
from swingloop.inprocess import run

CCT_DEFINITION = ("largest fault duration t_cl for which delta - delta_0 < pi over the whole "
                  "window after the fault instant (bolted 3-phase fault at bus S, self-clearing)")


@dataclass
class CctResult:
    cct_s: float  # largest stable clearing time found
    unstable_s: float  # smallest unstable clearing time found (cct_s + resolution)
    window_s: float
    step_s: float
    p0: float
    tol_s: float
    evaluations: int
    bounded: bool  # False when t_max itself was stable (the CCT is at least t_max)
    definition: str = CCT_DEFINITION

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


LoopFactory = Callable[[Scenario], list[Any]]


def is_stable(scn: Scenario, clear: float, *, window: float | None = None,
              loops: LoopFactory | None = None) -> bool:
    window = scn.study.window if window is None else window
    res = run(scn, clear=clear, duration=scn.fault.t_fault + window,
              loops=loops(scn) if loops else (), stop_unstable=True)
    return res.stable


def find_cct(scn: Scenario, *, window: float | None = None, tol: float | None = None,
             loops: LoopFactory | None = None) -> CctResult:
    """Bisection on the clearing time between 0 (stable) and ``study.t_max``."""
    window = scn.study.window if window is None else window
    tol = scn.study.tol if tol is None else tol
    lo, hi = 0.0, scn.study.t_max
    evals = 1
    if not is_stable(scn, lo, window=window, loops=loops):
        return CctResult(0.0, 0.0, window, scn.sim.step, scn.network.P0, tol, evals, True)
    evals += 1
    bounded = not is_stable(scn, hi, window=window, loops=loops)
    if not bounded:
        return CctResult(hi, hi, window, scn.sim.step, scn.network.P0, tol, evals, False)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        evals += 1
        if is_stable(scn, mid, window=window, loops=loops):
            lo = mid
        else:
            hi = mid
    return CctResult(lo, hi, window, scn.sim.step, scn.network.P0, tol, evals, True)


def _cct_task(args: tuple[Scenario, float, LoopFactory | None]) -> CctResult:
    scn, p0, loops = args
    return find_cct(scn.replace(network__P0=p0), loops=loops)


def cct_map(scn: Scenario, p0s: Any, *, loops: LoopFactory | None = None,
            jobs: int | None = None, progress: Callable[[int], None] | None = None
            ) -> list[CctResult]:
    """CCT at each P0 in ``p0s``, in parallel processes (one per core by default)."""
    tasks = [(scn, float(p), loops) for p in p0s]
    jobs = jobs or min(len(tasks), os.cpu_count() or 1)
    if jobs <= 1:
        out = []
        for t in tasks:
            out.append(_cct_task(t))
            if progress:
                progress(1)
        return out
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        futs = [ex.submit(_cct_task, t) for t in tasks]
        for f in futs:
            f.add_done_callback(lambda _f: progress(1) if progress else None)
        return [f.result() for f in futs]


@dataclass
class Loadability:
    p0: list[float]
    cct_s: list[float]
    cct_target_s: float
    max_p0: float  # largest P0 whose CCT is at least the target (linear interpolation)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def max_p0_at(p0s: Any, ccts: Any, target: float) -> float:
    """Largest P0 with CCT >= target, interpolating linearly where the curve crosses it."""
    p0s, ccts = np.asarray(p0s, float), np.asarray(ccts, float)
    ok = ccts >= target
    if not ok.any():
        return float("nan")
    i = int(np.nonzero(ok)[0].max())
    if i == len(p0s) - 1:
        return float(p0s[-1])
    c0, c1 = ccts[i], ccts[i + 1]
    return float(p0s[i] + (p0s[i + 1] - p0s[i]) * (c0 - target) / (c0 - c1))


def loadability(scn: Scenario, *, loops: LoopFactory | None = None, jobs: int | None = None,
                progress: Callable[[int], None] | None = None) -> Loadability:
    st = scn.study
    p0s = np.linspace(st.p0_min, st.p0_max, st.p0_points)
    res = cct_map(scn, p0s, loops=loops, jobs=jobs, progress=progress)
    ccts = [r.cct_s for r in res]
    return Loadability([float(p) for p in p0s], ccts, st.cct_target,
                       max_p0_at(p0s, ccts, st.cct_target))


@dataclass
class EstimatorError:
    """Estimate minus plant truth along one trajectory (samples with the fault off)."""

    estimator: str
    controller: str
    clear_s: float
    delta_max_deg: float  # max |delta_hat - delta_line|
    delta_rms_deg: float
    omega_max: float  # max |omega_hat - d(delta_line)/dt|, rad/s, 20 ms after each switching
    omega_rms: float
    samples: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def estimator_errors(scn: Scenario, kind: str, *, clear: float, duration: float = 3.0
                     ) -> EstimatorError:
    """Run the scenario's loop (or none) and shadow it with an estimator of ``kind``."""
    from controller_node.base import estimation_step, estimator_setup, initial_tracker
    from swingloop.loops import make_loops

    es = estimator_setup(scn.replace(control__estimator=kind))
    state = initial_tracker(es)
    dt = scn.sim.control_period
    t_on, t_off = scn.fault.t_fault, scn.fault.t_fault + clear
    rec: list[tuple[float, float, float, float]] = []

    class Shadow:
        device = "shadow"

        def on_measurement(self, k: int, out: Any, u: tuple[float, float, float]) -> None:
            nonlocal state
            truth = (out.delta_line, scn.machine.omega_s * (out.x[1] - 1.0))
            state, est = estimation_step(es, state, out.frame, dt, u[2], truth)
            rec.append((out.t, est.delta, est.omega, out.delta_line))

        def due(self, k: int, t: float) -> None:
            return None

        def counters(self) -> dict[str, int]:
            return {}

    run(scn, clear=clear, duration=duration, loops=[*make_loops(scn), Shadow()])
    a = np.array(rec)
    t, d_hat, w_hat, d_true = a.T
    w_true = np.gradient(d_true, t)
    off = (t < t_on) | (t >= t_off)
    settled = off & (np.abs(t - t_off) > 0.02) & (np.abs(t - t_on) > 0.02)
    settled[:2] = False
    de = np.degrees(np.abs(d_hat - d_true))[off]
    we = np.abs(w_hat - w_true)[settled]
    return EstimatorError(kind, scn.control.devices, clear, float(de.max()),
                          float(np.sqrt(np.mean(de**2))), float(we.max()),
                          float(np.sqrt(np.mean(we**2))), int(off.sum()))
