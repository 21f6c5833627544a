"""What a controller at bus M of a PSS/E case knows: a two-machine equivalent, fitted.

The controllers rebuild the swing angle from the local frame as

    delta_hat = angle(V_M + j X_A I_A) - angle(V_M - j X_B I_B),

with ``X_A = x'd + X_t + x_A`` and ``X_B = x_B`` from the scenario's ``[machine]`` and
``[network]`` tables (the single-machine model's line, docs/MODEL.md). On a network read
from files those tables hold this equivalent:

- ``X_A``, ``X_B``: the reactances for which ``delta_hat`` follows the angle between the
  sides' inertia centres (``delta_AB``, the plant's truth) and its rate best along the
  scenario's own uncontrolled fault trajectory, after the fault has cleared: the smallest
  of max(angle RMS after its constant offset / 2 deg, rate RMS / 5 % of the swing's rate
  RMS) on a grid of 0.005 pu (the criterion of the two-area fit). One trajectory is run;
  each candidate only re-reads its frame (the frame does not depend on the equivalent);
- ``x_A``: the SSSC's line with its parallels when it is on side A (when it is one of two
  equal circuits the laws model it so, ``sssc = "parallel_A"``), else side A's branches in
  parallel (the laws model the SSSC in series with the whole line, ``sssc = "series"``),
  ``X_t = 0``, ``x'd = X_A - x_A``; ``V_t0 = |V_M + j x_A I_A|``, ``V_inf = |V_M - j X_B
  I_B|``, ``P0 = P_A`` at the pre-fault point, so the laws' operating angle sits where the
  rebuilt angle does before the fault;
- ``H = H_A H_B / (H_A + H_B)``, each side's inertia on the system base (the relative
  motion's), ``f_nominal`` the case's frequency.

``swingloop equivalent SCENARIO`` prints the tables and the reconstruction error. A scenario
with ``[plant.facts] equivalent = "fit"`` gets them when it is loaded (:func:`settle`: the
commands and ``swingloop.api.scenario`` call it once, after every override), so the
controllers of every mode read the fitted tables, and the run folder's scenario carries
them written out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from plant_node.model import csv_columns, model_class, plant_group
from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import run
from swingloop.pssenet.plant import PssePlant

GRID = 0.005  # pu
ANGLE_SCALE = math.radians(2.0)  # rad: the angle error that counts as 1
RATE_SHARE = 0.05  # of the swing's rate RMS: the rate error that counts as 1
V_BLANK = 0.6  # pu: samples with |V_M| below this are the estimators' blanked ones


@dataclass(frozen=True)
class Fit:
    """The fitted reactances and how well the rebuilt angle follows the truth."""

    X_A: float
    X_B: float
    angle_rms_deg: float  # after the constant offset
    rate_rms_share: float  # of the swing's rate RMS
    offset_deg: float  # the constant offset (never reaches a law: see the module)
    samples: int

    def summary(self) -> str:
        """One line: the reactances and how well they rebuild the angle and its rate."""
        return (f"X_A = {self.X_A:.3f} pu, X_B = {self.X_B:.3f} pu: angle error "
                f"{self.angle_rms_deg:.2f} deg RMS after an offset of {self.offset_deg:.1f} "
                f"deg, rate error {100 * self.rate_rms_share:.1f} % of the swing's "
                f"({self.samples} samples)")


def _trajectory(scn: Scenario) -> tuple[np.ndarray, list[str]]:
    rows: list[tuple[float, ...]] = []
    base = scn.replace(control__devices="none")
    run(base, duration=base.fault.t_fault + scn.study.window, stop_unstable=False,
        on_row=rows.append)
    return np.array(rows), list(csv_columns(base))


def _rebuilt(a: np.ndarray, cols: list[str], xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """delta_hat for every sample (rows) and candidate (columns)."""
    c = {k: a[:, cols.index(k)] for k in ("P_A", "P_B", "Q_A", "Q_B", "V_M", "theta_M")}
    v = c["V_M"] * np.exp(1j * c["theta_M"])
    ia = np.conj((c["P_A"] + 1j * c["Q_A"]) / v)
    ib = -np.conj((c["P_B"] + 1j * c["Q_B"]) / v)
    return (np.angle(v[:, None] + 1j * xa[None, :] * ia[:, None])
            - np.angle(v[:, None] - 1j * xb[None, :] * ib[:, None]))


class _Samples:
    """The uncontrolled trajectory after the fault clears: the frame's rows, the truth and
    which rows count (|V_M| at or above the estimators' blanking level)."""

    def __init__(self, scn: Scenario) -> None:
        a, self.cols = _trajectory(scn)
        t_clear = scn.fault.t_fault + scn.fault.clear if scn.fault.enabled else 0.0
        self.a = a[a[:, 0] >= t_clear]  # contiguous: the rate is taken over these rows
        self.h = scn.sim.step
        self.keep = self.a[:, self.cols.index("V_M")] >= V_BLANK
        self.truth = self.a[self.keep, self.cols.index("delta_AB")]
        self.rate = self.a[self.keep, self.cols.index("omega_AB")]
        self.rate_rms = float(np.sqrt(np.mean((self.rate - self.rate.mean()) ** 2))) or 1.0

    def score(self, xa: np.ndarray, xb: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(score, angle RMS rad, rate RMS share, offset rad) per candidate (xa[i], xb[i])."""
        d = np.unwrap(_rebuilt(self.a, self.cols, xa, xb), axis=0)
        rate = np.gradient(d, self.h, axis=0)[self.keep]
        err = np.unwrap(d[self.keep] - self.truth[:, None], axis=0)
        off = err.mean(axis=0)
        angle_rms = np.sqrt(np.mean((err - off) ** 2, axis=0))
        rate_rms = np.sqrt(np.mean((rate - self.rate[:, None]) ** 2, axis=0)) / self.rate_rms
        return (np.maximum(angle_rms / ANGLE_SCALE, rate_rms / RATE_SHARE), angle_rms,
                rate_rms, off)


def fit(scn: Scenario) -> Fit:
    """The equivalent's (X_A, X_B) for the scenario's device bus and event (see the
    module docstring)."""
    s = _Samples(scn)
    xs = np.arange(1, 101) * GRID  # 0.005 .. 0.5 pu
    best: Fit | None = None
    best_score = math.inf
    for xa in xs:
        score, angle, rate, off = s.score(np.full(len(xs), xa), xs)
        j = int(np.argmin(score))
        if score[j] < best_score:
            best_score = float(score[j])
            best = Fit(round(float(xa), 6), round(float(xs[j]), 6),
                       math.degrees(float(angle[j])), float(rate[j]),
                       math.degrees(float(off[j])), int(s.keep.sum()))
    assert best is not None
    return best


def tables(scn: Scenario, x_a: float, x_b: float) -> dict[str, dict[str, Any]]:
    """The [machine] and [network] values of the equivalent with reactances ``x_a`` (bus M
    to side A's inertia centre, X_A) and ``x_b`` (to side B's, X_B), pu."""
    p = PssePlant(scn.replace(fault__enabled=False, control__devices="none"))
    fr = p.frame(p.output())
    v = fr.V_M
    i_a = complex(fr.P_A, -fr.Q_A) / v
    i_b = -complex(fr.P_B, -fr.Q_B) / v
    lay = p.lay
    side_a = [b for b, _, s in lay.at_m if s > 0]
    pair = side_a
    if lay.sssc is not None and lay.sssc in side_a:
        ends = {lay.sssc.f, lay.sssc.t}
        pair = [b for b in side_a if {b.f, b.t} == ends]
    # the laws' "parallel_A": the SSSC in one of two equal circuits making up x_A
    two_equal = len(pair) == 2 and abs(pair[0].y - pair[1].y) <= 1e-9 * abs(pair[0].y)
    x_pair = 1.0 / sum(1.0 / (1.0 / b.y).imag for b in pair)
    x_pair = min(x_pair, 0.5 * x_a)  # x'd = X_A - x_A stays positive
    mach = p.case.mach
    wa, _ = p.weights
    sides = wa > 0
    h_a, h_b = float(mach.M[sides].sum()) / 2, float(mach.M[~sides].sum()) / 2
    return {
        "machine": {"xd_prime": round(x_a - x_pair, 6),
                    "H": round(h_a * h_b / (h_a + h_b), 4), "D": 0.0,
                    "f_nominal": p.case.net.case.frequency},
        "network": {"X_t": 0.0, "x_A": round(x_pair, 6), "x_B": x_b,
                    "V_t0": round(abs(v + 1j * x_pair * i_a), 6),
                    "V_inf": round(abs(v - 1j * x_b * i_b), 6), "P0": round(fr.P_A, 6),
                    "sssc": "parallel_A" if lay.sssc in pair and two_equal else "series"},
    }


def error(scn: Scenario, x_a: float, x_b: float) -> Fit:
    """How well given reactances rebuild the angle along the scenario's uncontrolled
    trajectory (the fit's criterion, for one candidate)."""
    s = _Samples(scn)
    _, angle, rate, off = s.score(np.array([x_a]), np.array([x_b]))
    return Fit(x_a, x_b, math.degrees(float(angle[0])), float(rate[0]),
               math.degrees(float(off[0])), int(s.keep.sum()))


def settle(scn: Scenario) -> tuple[Scenario, Fit | None]:
    """The scenario with its controllers' tables fitted when its plant asks for it
    (``[plant.facts] equivalent = "fit"``), marked ``"tables"`` from then on, and the fit;
    any other scenario as it is, and None."""
    if "facts" not in getattr(model_class(scn.plant.model), "SECTIONS", {}):
        return scn, None
    if plant_group(scn, "facts").equivalent != "fit":
        return scn, None
    base = scn.replace(plant__facts__equivalent="tables")
    f = fit(base)
    eq = tables(base, f.X_A, f.X_B)
    return base.replace(**{f"{sec}__{k}": v for sec, kv in eq.items() for k, v in kv.items()}), f


def fits_table(names: tuple[str, ...]) -> str:
    """Markdown: for each group of scenarios that share a plant, an event and tables (they
    differ only in their devices and laws), the fitted reactances and how well they and the
    scenarios' own tables rebuild the angle and its rate (``swingloop equivalent
    --bundled``)."""
    from swingloop.scenario import resolve

    groups: dict[str, list[str]] = {}
    for name in names:
        s = resolve(name)
        key = repr((s.plant_tables, s.fault, s.sim.step, s.study.window, s.machine, s.network))
        groups.setdefault(key, []).append(name)
    rows = ["| scenarios (bus M) | fitted X_A, X_B | angle error (RMS) | rate error | "
            "the scenarios' tables: X_A, X_B | their angle error | their rate error |",
            "|---|---|---|---|---|---|---|"]
    for same in groups.values():
        scn = resolve(same[0])
        f = fit(scn)
        mine = error(scn, scn.machine.xd_prime + scn.network.X_t + scn.network.x_A,
                     scn.network.x_B)
        rows.append(f"| {', '.join(f'`{n}`' for n in same)} "
                    f"({plant_group(scn, 'facts').bus}) | {f.X_A:.3f}, "
                    f"{f.X_B:.3f} pu | {f.angle_rms_deg:.2f} deg | "
                    f"{100 * f.rate_rms_share:.1f} % | {mine.X_A:.3f}, {mine.X_B:.3f} pu | "
                    f"{mine.angle_rms_deg:.2f} deg | {100 * mine.rate_rms_share:.1f} % |")
    return "\n".join(rows)


def bundled() -> tuple[str, ...]:
    """The bundled scenarios whose plant has a device bus (a ``[plant.facts]`` table) and a
    device in the loop."""
    from swingloop.scenario import available, resolve

    out = []
    for name in available():
        scn = resolve(name)
        if ("facts" in getattr(model_class(scn.plant.model), "SECTIONS", {})
                and scn.control.device_list):
            out.append(name)
    return tuple(out)
