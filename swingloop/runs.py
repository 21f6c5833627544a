"""Single runs with files: `simulate` (CSV, PNG) and the demo."""

from __future__ import annotations

import contextlib
import math
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from bus.scenario import Scenario
from plant_node.output import csv_header, format_row
from swingloop.inprocess import RunResult, run


@contextlib.contextmanager
def open_csv(path: str | None) -> Iterator[IO[str] | None]:
    if path is None:
        yield None
    elif path == "-":
        yield sys.stdout
    else:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", encoding="utf-8", newline="") as f:
            yield f


def peak_text(peak: float) -> str:
    return "none (never turned back)" if math.isnan(peak) else f"{math.degrees(peak):.2f} deg"


@dataclass
class SimulateResult:
    scenario: Scenario
    clear: float
    result: RunResult
    rows: np.ndarray
    csv: str | None
    plot: str | None

    def summary(self) -> str:
        r = self.result
        verdict = ("STABLE" if r.stable
                   else f"UNSTABLE (lost synchronism at t = {r.t_unstable:.3f} s)")
        lines = [f"{verdict}: scenario {self.scenario.name}, fault at "
                 f"{self.scenario.fault.t_fault} s cleared after {self.clear} s, "
                 f"{r.steps} steps of {self.scenario.sim.step * 1e3:g} ms",
                 f"  delta_0 = {math.degrees(r.delta0):.2f} deg, first-swing peak "
                 f"{peak_text(r.first_swing_peak)}, max excursion "
                 f"{math.degrees(r.max_excursion):.2f} deg"]
        if self.csv and self.csv != "-":
            lines.append(f"  CSV: {self.csv} ({len(self.rows)} rows)")
        if self.plot:
            lines.append(f"  plot: {self.plot}")
        return "\n".join(lines)


def simulate_to_csv(scn: Scenario, *, clear: float | None = None, duration: float | None = None,
                    csv: str | None = None, plot: str | None = None,
                    loops: Any = ()) -> SimulateResult:
    rows: list[tuple[float, ...]] = []
    with open_csv(csv) as f:
        if f is not None:
            f.write(csv_header())

            def on_row(row: tuple[float, ...]) -> None:
                rows.append(row)
                f.write(format_row(row))
        else:
            on_row = rows.append  # type: ignore[assignment]
        res = run(scn, clear=clear, duration=duration, loops=loops, on_row=on_row)
    arr = np.asarray(rows)
    clear = scn.fault.clear if clear is None else clear
    if plot:
        from swingloop.plots import swing_curves

        swing_curves(Path(plot), [(f"t_cl = {clear} s", arr[:, 0], np.degrees(arr[:, 1]))],
                     title=f"Swing curve, {scn.name}")
    return SimulateResult(scn, clear, res, arr, csv, plot)


def demo(out: Path) -> int:
    """Uncontrolled case in-process: CCT, and swing curves just inside and outside it."""
    from swingloop.plots import swing_curves
    from swingloop.scenario import resolve
    from swingloop.studies import CCT_DEFINITION, find_cct

    scn = resolve("uncontrolled")
    print(f"swingloop demo: scenario {scn.name}: {scn.description}")
    cct = find_cct(scn)
    print(f"  CCT = {cct.cct_s:.4f} s (paper: 0.294 s); {CCT_DEFINITION}")
    curves = []
    for dt in (-0.010, +0.010):
        clear = round(cct.cct_s + dt, 4)
        r = simulate_to_csv(scn, clear=clear, duration=3.0)
        tag = "stable" if r.result.stable else "unstable"
        curves.append((f"t_cl = {clear:.3f} s ({tag})", r.rows[:, 0], np.degrees(r.rows[:, 1])))
    png = swing_curves(out / "swing_uncontrolled.png", curves,
                       title=f"Uncontrolled swing curves around the CCT ({cct.cct_s:.4f} s)",
                       ylim=(-90, 400))
    print(f"  figure: {png}")
    return 0
