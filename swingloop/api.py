"""The Python API, for notebooks and scripts: the same calls the command line makes.

    >>> import swingloop.api as sl
    >>> scn = sl.scenario("paper_smes", sim__duration=2.0)      # bundled name or file
    >>> tr = sl.simulate(scn, clear=0.3)                       # in-process, simulated time
    >>> tr.status, float(tr["delta"].max())                    # named numpy columns
    >>> sl.cct(scn).cct_s                                      # critical clearing time, s
    >>> sl.launch(scn, clock="lockstep").summaries["plant"]   # over the bus

Overrides are ``section__key=value`` (``control__smes="damping"``,
``law__damping__K_Q=0.8``) or a mapping of ``"section.key"`` strings, as with ``--set``.
Errors are ``swingloop.bus.errors.ParameterError`` (naming the key and value) and
``swingloop.bus.errors.SwingloopError``.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controller_node.law import check_scenario
from plant_node.model import csv_columns
from swingloop.bus.scenario import Scenario, apply_sets
from swingloop.delay import DelaySweep
from swingloop.delay import delay_sweep as _delay_sweep
from swingloop.engine.dispatch import trajectory as _trajectory
from swingloop.engine.inprocess import RunResult
from swingloop.engine.trajectory import LaneResult, run_lanes
from swingloop.equivalent import settle
from swingloop.launch import LaunchResult
from swingloop.launch import launch as _launch
from swingloop.scenario import available, resolve
from swingloop.studies import CctResult, Loadability, find_cct
from swingloop.studies import loadability as _loadability

__all__ = ["LaneResult", "Scenario", "Trajectory", "available", "cct", "delay_sweep", "lanes",
           "launch", "loadability", "scenario", "simulate"]


def scenario(name_or_path: str = "uncontrolled", sets: Mapping[str, Any] | None = None,
             **overrides: Any) -> Scenario:
    """A validated scenario: a bundled name (see ``available``) or a TOML file, with
    overrides; its laws are loaded and checked, and its controllers' equivalent fitted if
    it asks for it (``[plant.facts] equivalent = "fit"``, ``swingloop.equivalent.settle``)."""
    scn = resolve(name_or_path)
    if sets:
        scn = apply_sets(scn, [f"{k}={_toml(v)}" for k, v in sets.items()])
    if overrides:
        scn = scn.replace(**overrides)
    scn, _ = settle(scn)
    check_scenario(scn)
    return scn


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace('"', '\\"') + '"'
    return repr(v)


@dataclass
class Trajectory:
    """One simulated trajectory: named columns over the grid instants (simulated time)."""

    scenario: Scenario
    clear: float
    columns: tuple[str, ...]
    data: np.ndarray  # shape (rows, len(columns)); t in s, angles in rad, the rest pu
    result: RunResult

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r} (columns: {', '.join(self.columns)})") from None

    @property
    def status(self) -> str:
        """stable, lost_synchronism or non_finite."""
        return self.result.status

    @property
    def stable(self) -> bool:
        return self.result.stable

    def to_csv(self, path: str | Path) -> Path:
        """The `simulate` CSV format (repr floats: files compare bit for bit)."""
        p = Path(path)
        with open(p, "w", encoding="utf-8", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(self.columns)
            w.writerows([repr(float(v)) for v in row] for row in self.data)
        return p

    def to_pandas(self) -> Any:
        """A pandas DataFrame indexed by t (needs pandas: ``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Trajectory.to_pandas needs pandas: pip install pandas") from None
        return pd.DataFrame(self.data, columns=list(self.columns)).set_index("t")


def simulate(scn: Scenario, *, clear: float | None = None,
             duration: float | None = None) -> Trajectory:
    """One trajectory in-process from the pre-fault equilibrium, with the scenario's loop
    (on the compiled trajectory engine where the loop has a compiled form: ``result.engine``
    and ``result.why`` say which ran)."""
    res, data = _trajectory(scn, clear=clear, duration=duration)
    cols = csv_columns(scn)
    data = data.reshape(len(data), len(cols))
    return Trajectory(scn, scn.fault.clear if clear is None else clear, cols, data, res)


def cct(scn: Scenario, *, window: float | None = None, tol: float | None = None) -> CctResult:
    """Critical clearing time (bracketing, then bisection to ``tol``) with the scenario's
    loop."""
    return find_cct(scn, window=window, tol=tol)


def lanes(scns: Sequence[Scenario], *, clears: Any, duration: float | None = None
          ) -> LaneResult:
    """Many trajectories on the compiled engine, lane i on ``scns[i]`` cleared at
    ``clears[i]`` (the scenarios may differ only in link, uplink, pmu and the clearing time);
    per-lane status, max excursion, instant of loss of synchronism and counters."""
    first = scns[0]
    d = first.fault.t_fault + first.study.window if duration is None else duration
    return run_lanes(scns, clears=clears, duration=d)


def loadability(scn: Scenario, *, controllers: Sequence[str] = ("none", "smes", "sssc"),
                jobs: int | None = None) -> Loadability:
    """CCT versus P0 per controller and the largest P0 whose CCT reaches study.cct_target."""
    return _loadability(scn, controllers=tuple(controllers), jobs=jobs)


def delay_sweep(scn: Scenario, *, delays: Sequence[float],
                controllers: Sequence[str] = ("smes", "sssc"),
                jobs: int | None = None) -> DelaySweep:
    """CCT versus loop delay, and the largest delay surviving the paper's controlled CCT."""
    return _delay_sweep(scn, controllers=tuple(controllers), delays=list(delays), jobs=jobs)


def launch(scn: Scenario, *, clock: str = "realtime", duration: float | None = None,
           runs_dir: str | Path = "runs", record: bool = True,
           external: Mapping[str, str | None] | None = None, **kw: Any) -> LaunchResult:
    """A bus run (plant, controllers, recorder as processes on 127.0.0.1) to its end; the
    result has ``ok``, ``exit_code``, ``summaries`` (per node) and ``run_dir``."""
    kw.setdefault("log", lambda m: None)  # quiet unless a log callable is given
    return _launch(scn, clock=clock, duration=duration, runs_dir=Path(runs_dir), record=record,
                   external=dict(external or {}), **kw)
