"""`swingloop fidelity`: can a realtime result be trusted? The same scenario and seeds under
both clocks, and where the difference comes from.

Four trajectories of the rotor angle delta(t):

- **L**, lockstep over the bus: the reference (the loop delay is exactly the link model's);
- **I**, in-process: must equal L bit for bit (the same engine, the same replies);
- **R**, realtime over the bus, as the user would run it (recorder on unless told);
- **T**, in-process with the link delay raised by R's measured median transport round trip
  (wall s x speed): what transport latency alone would do.

Reported: max |delta_R - delta_L| and the first-swing peak difference (deg), the verdicts,
and the split of the difference: *transport latency* = max |delta_T - delta_L| (a steady
extra delay), *timing* = max |delta_R - delta_T| (what the realtime run did beyond a steady
delay: deadline misses, jitter of the round trip, commands that missed their step). With the
realtime run's own timing verdict (``timing.trustworthy``), this says whether to believe it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from plant_node.model import csv_columns, model_class
from plant_node.output import SwingMonitor
from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import run

# same verdict, the first-swing peak within this of lockstep's, timing within its thresholds:
# trustworthy. (The whole-run maximum is reported, not judged: a lightly damped tail, such
# as the SMES loop's limit cycle, shifts in phase with a fraction of a ms of extra delay.)
TRUST_DEG = 1.0


@dataclass
class Fidelity:
    scenario: str
    lockstep_equals_inprocess: bool
    max_diff_deg: float  # |R - L|
    peak_diff_deg: float  # first-swing peak, R - L
    transport_deg: float  # |T - L|
    timing_deg: float  # |R - T|
    transport_ms: float  # the median transport round trip added for T (simulated ms)
    verdicts: dict[str, str]
    realtime_timing: dict[str, Any]
    trustworthy: bool
    why: str

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _delta(path: Path | None, rows: list[tuple[float, ...]] | None, col: int) -> np.ndarray:
    if path is not None:
        return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)[:, col]
    return np.asarray(rows)[:, col]


def _peak(delta: np.ndarray, t: np.ndarray, t_fault: float) -> float:
    """The first-swing peak (deg) as every mode's swing monitor defines it; NaN when the
    angle never turned back."""
    mon = SwingMonitor(float(delta[0]), t_fault)
    for ti, di in zip(t.tolist(), delta.tolist(), strict=True):
        mon.update(ti, di)
    return math.degrees(mon.first_swing_peak)


def _max_abs_deg(a: np.ndarray, b: np.ndarray) -> float:
    n = min(len(a), len(b))
    return float(np.degrees(np.max(np.abs(a[:n] - b[:n])))) if n else math.nan


def compare(scn: Scenario, *, lockstep_csv: Path, realtime_csv: Path,
            realtime_summary: dict[str, Any], speed: float = 1.0) -> Fidelity:
    model = model_class(scn.plant.model)
    cols = csv_columns(scn)
    col = cols.index(model.angle_column)
    rows_i: list[tuple[float, ...]] = []
    res_i = run(scn, on_row=rows_i.append)
    d_l, d_r, d_i = (_delta(lockstep_csv, None, col), _delta(realtime_csv, None, col),
                     _delta(None, rows_i, col))
    t = np.asarray(rows_i)[:, cols.index("t")]
    rtt = [v["p50"] for v in (realtime_summary.get("rtt_ms") or {}).values() if v.get("n")]
    transport_s = float(np.median(rtt)) * 1e-3 * speed if rtt else 0.0
    rows_t: list[tuple[float, ...]] = []
    res_t = run(scn.replace(link__delay=scn.link.delay + transport_s), on_row=rows_t.append)
    d_t = _delta(None, rows_t, col)
    peak_l, peak_r = _peak(d_l, t[: len(d_l)], scn.fault.t_fault), _peak(
        d_r, t[: len(d_r)], scn.fault.t_fault)
    timing = realtime_summary.get("timing") or {}
    v_l = res_i.verdict
    v_r = realtime_summary.get("verdict") or "?"
    fid = Fidelity(
        scenario=scn.name, lockstep_equals_inprocess=bool(np.array_equal(d_l, d_i)),
        max_diff_deg=_max_abs_deg(d_r, d_l), peak_diff_deg=peak_r - peak_l,
        transport_deg=_max_abs_deg(d_t, d_l), timing_deg=_max_abs_deg(d_r, d_t),
        transport_ms=transport_s * 1e3,
        verdicts={"lockstep": v_l, "realtime": v_r,
                  "in-process, + transport": res_t.verdict},
        realtime_timing={k: timing.get(k) for k in ("trustworthy", "why", "windows",
                                                    "overruns_by_cause")},
        trustworthy=False, why="")
    same = v_r.split(" ")[0] == v_l.split(" ")[0]
    reasons = []
    if not same:
        reasons.append(f"the verdicts differ ({v_r} realtime, {v_l} lockstep)")
    if math.isnan(fid.peak_diff_deg):
        reasons.append("one of the runs never turned back on its first swing")
    elif abs(fid.peak_diff_deg) > TRUST_DEG:
        reasons.append(f"the first-swing peaks differ by {fid.peak_diff_deg:+.2f} deg "
                       f"(more than {TRUST_DEG:g} deg)")
    if timing and not timing.get("trustworthy", True):
        win = (timing.get("windows") or {}).get("text")
        reasons.append(f"the realtime run's timing was not trustworthy ({timing.get('why')}"
                       + (f"; {win}" if win else "") + "); a trajectory is judged whole, "
                       "not window by window: the state after a late stretch carries its "
                       "error")
    fid.trustworthy = not reasons
    fid.why = "; ".join(reasons) or (f"same verdict, first-swing peak within "
                                     f"{abs(fid.peak_diff_deg):.3f} deg of lockstep's, timing "
                                     "within its thresholds")
    return fid


def format_report(f: Fidelity) -> str:
    v = f.verdicts
    return "\n".join([
        f"fidelity of {f.scenario}: realtime " + ("TRUSTWORTHY" if f.trustworthy else
                                                  "NOT TRUSTWORTHY") + f" ({f.why})",
        f"  verdicts: lockstep {v['lockstep']}; realtime {v['realtime']}; in-process with "
        f"the transport delay {v['in-process, + transport']}",
        f"  lockstep == in-process bit for bit: {'yes' if f.lockstep_equals_inprocess else 'NO'}",
        f"  max |delta realtime - delta lockstep| = {f.max_diff_deg:.3f} deg; first-swing peak "
        f"{f.peak_diff_deg:+.3f} deg",
        f"  of which transport latency ({f.transport_ms:.3f} ms median round trip added to "
        f"the link delay): {f.transport_deg:.3f} deg; timing beyond a steady delay "
        f"(deadline misses, round-trip jitter): {f.timing_deg:.3f} deg",
        f"  realtime timing: {f.realtime_timing.get('why')}; overruns by cause "
        f"{f.realtime_timing.get('overruns_by_cause')}",
    ])


def plot(path: Path, scn: Scenario, lockstep_csv: Path, realtime_csv: Path) -> Path:
    from swingloop.plots import stacked_time

    model = model_class(scn.plant.model)
    cols = csv_columns(scn)
    a = np.loadtxt(lockstep_csv, delimiter=",", skiprows=1, ndmin=2)
    b = np.loadtxt(realtime_csv, delimiter=",", skiprows=1, ndmin=2)
    n = min(len(a), len(b))
    t, i = a[:n, cols.index("t")], cols.index(model.angle_column)
    return stacked_time(path, f"{scn.name}: realtime against lockstep", [
        (f"{model.angle_column} (deg)", [("lockstep", t, np.degrees(a[:n, i])),
                         ("realtime", t, np.degrees(b[:n, i]))]),
        ("realtime - lockstep (deg)", [("difference", t, np.degrees(b[:n, i] - a[:n, i]))]),
    ])
