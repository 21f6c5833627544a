"""Studies on the in-process core: CCT, loadability (CCT versus P0). Every trajectory goes
through ``swingloop.engine.dispatch.simulate`` (the compiled trajectory engine where the loop has a
compiled form, the step engine otherwise).

CCT definition (printed with every result): the largest fault duration t_cl for which the
rotor angle relative to the infinite bus stays below delta_0 + pi over the whole window
after the fault instant: the last stable clearing time on the grid k * ``study.tol``, found by
bisection (so every bracket, and every command, finds the same one).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from controller_node.estimation import estimation_step, estimator_setup, initial_tracker
from plant_node.model import csv_columns, describe, model_class
from swingloop.bus.errors import ParameterError
from swingloop.bus.scenario import Scenario
from swingloop.engine.dispatch import simulate
from swingloop.engine.inprocess import make_runners, run

CCT_DEFINITION = ("largest fault duration t_cl for which delta - delta_0 < pi over the whole "
                  "window after the fault instant (bolted 3-phase fault at bus S, self-clearing)")


def cct_definition(scn: Scenario) -> str:
    """The CCT definition in the words of the scenario's plant model."""
    d = describe(scn)
    return (f"largest fault duration t_cl for which {d.angle} - {d.angle}_0 < pi over the whole "
            f"window after the fault instant ({d.event})")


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


def is_stable(scn: Scenario, clear: float, *, window: float | None = None) -> bool:
    """One trajectory with the scenario's loop; a non-finite state counts as unstable."""
    window = scn.study.window if window is None else window
    res = simulate(scn, clear=clear, duration=scn.fault.t_fault + window, stop_unstable=True)
    return res.stable


def grid_bisect(ok: Callable[[int], bool], n_max: int, *, guess: int | None = None,
                step: int = 1) -> tuple[int, int, int]:
    """(largest good index, smallest bad index, evaluations) on the grid 0 .. ``n_max``.

    ``ok(k)`` says whether grid point k is good; index 0 is taken as good without a call.
    Without ``guess`` the bracket is [0, n_max]; with one, it walks from the guess in ``step``
    points until it straddles the boundary. The answer is the last good point of the grid,
    so every bracket finds the same one where good and bad are separated by a single
    boundary: ``swingloop cct``, the studies, the report and the kit agree to the last digit.
    When n_max itself is good the second index is n_max too.
    """
    evals = 0

    def good(k: int) -> bool:
        nonlocal evals
        evals += 1
        return ok(k)

    step = max(1, step)
    lo, hi = 0, None
    if guess is not None and 0 < guess <= n_max:
        if good(guess):
            lo = guess
            while hi is None and lo < n_max:
                k = min(lo + step, n_max)
                if good(k):
                    lo = k
                else:
                    hi = k
        else:
            hi = guess
            while hi - step > 0:
                if good(hi - step):
                    lo = hi - step
                    break
                hi -= step
    if hi is None:
        if lo >= n_max or good(n_max):
            return n_max, n_max, evals
        hi = n_max
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if good(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi, evals


def on_grid(k: int, tol: float) -> float:
    """Grid point k of spacing ``tol`` (s), rounded so that it prints as it reads."""
    return round(k * tol, 12)


def find_cct(scn: Scenario, *, window: float | None = None, tol: float | None = None,
             guess: float | None = None,
             step: float = 0.016) -> CctResult:
    """The CCT on the grid of clearing times k * tol (k = 0, 1, ...; tol = ``study.tol``):
    the last grid time that stays in step, bracketed from ``guess`` (in ``step`` s) when
    given, else over [0, study.t_max], then bisected (:func:`grid_bisect`). A zero-length
    fault is taken as stable. The grid makes the answer independent of the bracket."""
    window = scn.study.window if window is None else window
    tol = scn.study.tol if tol is None else tol
    n_max = int(math.floor(scn.study.t_max / tol + 1e-9))
    g = None if guess is None else min(max(int(round(guess / tol)), 0), n_max)
    lo, hi, evals = grid_bisect(lambda k: is_stable(scn, on_grid(k, tol), window=window),
                                n_max, guess=g, step=int(round(step / tol)))
    return CctResult(on_grid(lo, tol), on_grid(hi, tol), window, scn.sim.step,
                     describe(scn).p0, tol, evals, lo < n_max,
                     cct_definition(scn))


CONTROLLERS = ("none", "smes", "sssc")
P0_LIMIT = 1.0  # pu: sweeps stop here (beyond, delta_s + gamma passes the 80 deg set of Table I)


def with_controller(scn: Scenario, controller: str, **changes: Any) -> Scenario:
    """The scenario with ``controller`` (control.devices) in the loop, and ``section__key``
    changes."""
    return scn.replace(control__devices=controller, **changes)


# Module-level task functions (picklable for the process pool).

def cct_task(scn: Scenario, controller: str, changes: dict[str, Any], tol: float | None = None,
             guess: float | None = None) -> CctResult:
    return find_cct(with_controller(scn, controller, **changes), tol=tol, guess=guess)


def survives_task(scn: Scenario, controller: str, changes: dict[str, Any], clear: float) -> bool:
    return is_stable(with_controller(scn, controller, **changes), clear)


def max_transfer_task(scn: Scenario, controller: str, changes: dict[str, Any], clear: float,
                      lo: float) -> float:
    return max_transfer(with_controller(scn, controller, **changes), clear, lo=lo)


def max_transfer(scn: Scenario, clear: float, *, lo: float = 0.3, hi: float = P0_LIMIT,
                 tol: float = 1e-4) -> float:
    """Largest P0 that survives a fault of duration ``clear``: the P0 at which CCT = clear.

    Bisection on P0 (stability is monotone in P0 here); exact to ``tol`` pu, no
    interpolation on the CCT curve.
    """
    def ok(p0: float) -> bool:
        return is_stable(scn.replace(network__P0=p0), clear)

    if not ok(lo):
        return float("nan")
    if ok(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


@dataclass
class LoadabilityCurve:
    controller: str
    p0: list[float]
    cct_s: list[float]
    max_p0: float  # largest P0 whose CCT is at least the target (bisection on P0)
    max_p0_interp: float  # the same, read off the curve by linear interpolation


@dataclass
class Loadability:
    scenario: str
    cct_target_s: float
    curves: dict[str, LoadabilityCurve]

    @property
    def improvement_pct(self) -> dict[str, float]:
        base = self.curves["none"].max_p0 if "none" in self.curves else float("nan")
        return {c: 100.0 * (v.max_p0 - base) / base for c, v in self.curves.items()
                if c != "none"}

    def to_dict(self) -> dict[str, Any]:
        cs = self.curves
        return {"scenario": self.scenario, "cct_target_s": self.cct_target_s,
                "controllers": list(cs), "p0": {c: v.p0 for c, v in cs.items()},
                "cct_s": {c: v.cct_s for c, v in cs.items()},
                "max_p0": {c: v.max_p0 for c, v in cs.items()},
                "max_p0_interp": {c: v.max_p0_interp for c, v in cs.items()},
                "improvement_pct": self.improvement_pct}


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


def loadability(scn: Scenario, *, controllers: tuple[str, ...] = CONTROLLERS,
                changes: dict[str, Any] | None = None, jobs: int | None = None,
                progress: Any = None, curve_tol: float = 5e-4) -> Loadability:
    """CCT versus P0 for each controller on the study grid, extended upwards (same spacing)
    until the CCT falls below the target; and the exact largest P0 at the target.

    Curve points are resolved to ``curve_tol`` (they are for plotting and interpolation);
    ``max_p0`` comes from a bisection on P0 at t_cl = target, to 1e-4 pu.
    """
    from swingloop.tasks import run_tasks

    if scn.plant.model != "smib":
        raise ParameterError(f"loadability varies network.P0, the single-machine system's "
                             f"transfer; plant.model = {scn.plant.model!r} sets its loading in "
                             f"its own tables (`swingloop params`): vary those with --set, "
                             f"montecarlo --vary or margin")
    st, ch = scn.study, dict(changes or {})
    grid = [round(float(p), 10) for p in np.linspace(st.p0_min, st.p0_max, st.p0_points)]
    dp = grid[1] - grid[0]
    tasks: list[Any] = [(("max", c), max_transfer_task, (scn, c, ch, st.cct_target, st.p0_min))
                        for c in controllers]
    pts: dict[str, dict[float, float]] = {c: {} for c in controllers}
    todo = [(c, p) for c in controllers for p in grid]
    exact: dict[str, float] = {}
    while todo:
        tasks += [(("cct", c, p), cct_task, (scn, c, {**ch, "network__P0": p}, curve_tol))
                  for c, p in todo]
        for key, r in run_tasks(tasks, jobs=jobs, progress=progress).items():
            if key[0] == "max":
                exact[key[1]] = r
            else:
                pts[key[1]][key[2]] = r.cct_s
        tasks, todo = [], []
        for c in controllers:  # extend curves still above the target, two points a round
            top = max(pts[c])
            if pts[c][top] >= st.cct_target:
                nxt = (round(top + dp, 10), round(top + 2 * dp, 10))
                todo += [(c, p) for p in nxt if p <= P0_LIMIT + 1e-9]
    curves = {}
    for c in controllers:
        p0s = sorted(pts[c])
        ccts = [pts[c][p] for p in p0s]
        curves[c] = LoadabilityCurve(c, p0s, ccts, exact[c], max_p0_at(p0s, ccts, st.cct_target))
    return Loadability(scn.name, st.cct_target, curves)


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

    es = estimator_setup(scn.replace(control__estimator=kind))
    state = initial_tracker(es)
    dt = scn.sim.control_period
    t_on, t_off = scn.fault.t_fault, scn.fault.t_fault + clear
    rec: list[tuple[float, float, float, float]] = []

    class Shadow:
        """Answers nothing: it only estimates, on the frames the controllers see."""

        device = "shadow"

        def answer(self, frame: Any) -> None:
            nonlocal state
            state, est = estimation_step(es, state, frame, dt, frame.status("u_sssc"),
                                         frame.truth)
            rec.append((frame.t, est.delta, est.omega, frame.truth[0]))

    run(scn, clear=clear, duration=duration, runners=[*make_runners(scn), Shadow()],
        truth=True)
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


@dataclass
class Settling:
    """How a trajectory ends: stable or not, and the last second's peak-to-peak swings."""

    stable: bool
    u_pp: dict[str, float]  # each status field (u_P, u_Q, u_sssc): max - min over the last s
    delta_pp_deg: float  # rotor angle, max - min over the last second


def settling(scn: Scenario, clear: float, duration: float = 5.0) -> Settling:
    """One run of ``duration`` simulated s; the last second's peak-to-peak values."""
    rows: list[tuple[float, ...]] = []
    res = simulate(scn, clear=clear, duration=duration, on_row=rows.append)
    model = model_class(scn.plant.model)
    cols = csv_columns(scn)
    a = np.asarray(rows)
    tail = a[a[:, 0] >= duration - 1.0 - 1e-9]
    u_pp = {c: float(np.ptp(tail[:, cols.index(c)])) for c in ("u_P", "u_Q", "u_sssc")}
    return Settling(res.stable, u_pp,
                    float(np.degrees(np.ptp(tail[:, cols.index(model.angle_column)]))))


def settling_task(scn: Scenario, controller: str, changes: dict[str, Any], clear: float
                  ) -> Settling:
    return settling(with_controller(scn, controller, **changes), clear)
