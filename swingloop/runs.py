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

from plant_node.model import csv_columns
from plant_node.output import csv_header, format_row
from swingloop.bus.rt import RT_SETTINGS
from swingloop.bus.scenario import Scenario
from swingloop.engine.dispatch import simulate
from swingloop.engine.inprocess import RunResult, run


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
        lines = [f"{r.verdict}: scenario {self.scenario.name}, fault at "
                 f"{self.scenario.fault.t_fault} s cleared after {self.clear} s, "
                 f"{r.steps} steps of {self.scenario.sim.step * 1e3:g} ms",
                 f"  delta_0 = {math.degrees(r.delta0):.2f} deg, first-swing peak "
                 f"{peak_text(r.first_swing_peak)}, max excursion "
                 + ("not meaningful (the state blew up)" if r.status == "non_finite"
                    else f"{math.degrees(r.max_excursion):.2f} deg")]
        if self.csv and self.csv != "-":
            lines.append(f"  CSV: {self.csv} ({len(self.rows)} rows)")
        if self.plot:
            lines.append(f"  plot: {self.plot}")
        return "\n".join(lines)


def simulate_to_csv(scn: Scenario, *, clear: float | None = None, duration: float | None = None,
                    csv: str | None = None, plot: str | None = None,
                    runners: Any = None) -> SimulateResult:
    """One trajectory, a row per step, into ``csv`` (a path, "-" for stdout, None: kept in
    memory only) under a header of the plant model's columns (:func:`csv_columns`; their
    units at ``plant_node.plant.CSV_COLUMNS``: t in s, delta in rad, omega the rotor speed
    in pu, the frame and the commands in pu); ``clear`` the fault duration in s."""
    rows: list[tuple[float, ...]] = []
    with open_csv(csv) as f:
        if f is not None:
            f.write(csv_header(csv_columns(scn)))

            def on_row(row: tuple[float, ...]) -> None:
                rows.append(row)
                f.write(format_row(row))
        else:
            on_row = rows.append  # type: ignore[assignment]
        res = (simulate(scn, clear=clear, duration=duration, on_row=on_row) if runners is None
               else run(scn, clear=clear, duration=duration, runners=runners, on_row=on_row))
    arr = np.asarray(rows)
    clear = scn.fault.clear if clear is None else clear
    if plot:
        from swingloop.plots import swing_curves

        swing_curves(Path(plot), [(f"t_cl = {clear} s", arr[:, 0], np.degrees(arr[:, 1]))],
                     title=f"Swing curve, {scn.name}")
    return SimulateResult(scn, clear, res, arr, csv, plot)


MARGIN_NOTE_S = 0.01  # a clearing time closer than this to the CCT gets the warning
DEMO_SCENARIO = "paper_smes"  # the demo's case (and the one `swingloop params` shows)


def margin_line(scn: Scenario) -> str:
    """The case's margin to instability in clearing time, from the in-process engine (the
    lockstep result, bit for bit): CCT minus the scenario's clearing time."""
    from swingloop.studies import find_cct

    r = find_cct(scn, guess=scn.fault.clear, step=0.002)  # the grid `swingloop cct` uses
    m = r.cct_s - scn.fault.clear
    text = (f"  margin: in-process (= lockstep) CCT {r.cct_s:.4f} s (unstable from "
            f"{r.unstable_s:.4f} s), so the fault is cleared {m * 1e3:.1f} ms inside it")
    if m < MARGIN_NOTE_S:
        text += ("; that close, a few ms of extra loop delay at the wrong moment can decide "
                 "the realtime verdict")
    return text


def verdict_legend(scn: Scenario) -> str:
    """How to read a realtime run's summary: its three verdicts are about different things
    (the swing monitor, the processes, the wall clock), with the scenario's thresholds."""
    b = scn.bus
    return (
        "  how to read it: STABLE (or UNSTABLE) is the physics: the rotor angle never swung "
        "more than 180 deg past its pre-fault angle, so the machine kept synchronism (or lost "
        "it);\n  'the run completed' (or 'the run FAILED', a non-zero exit code) says only "
        "whether every process ran to the end and exited cleanly, whatever that verdict;\n"
        "  timing trustworthy (or NOT TRUSTWORTHY) says whether the realtime plant kept its "
        f"deadlines (at most {100 * b.trust_overrun_rate:g} % of its steps late by more than "
        f"{b.overrun_threshold * 1e3:g} ms, none by more than {b.trust_max_late * 1e3:g} ms): "
        "when it did not, the timing figures show this machine's scheduling more than the "
        "loop, and that scheduling may have decided the verdict")


def demo(out: Path, *, rt: bool = True) -> int:
    """The paper's SMES case (28 ms loop delay, t_cl = 0.373 s) through the bus in realtime,
    with the realtime settings (swingloop/bus/rt.py) unless ``rt`` is False; what the kernel refuses
    is reported and the demo runs on without it."""
    from swingloop.launch import format_summary, launch
    from swingloop.plots import swing_curves
    from swingloop.scenario import resolve

    scn = resolve(DEMO_SCENARIO)
    if rt:
        scn = scn.replace(**RT_SETTINGS)
    print(f"swingloop demo: {scn.description}")
    print("  plant, SMES controller and recorder as separate processes over Zenoh on 127.0.0.1, "
          f"realtime{' with realtime scheduling' if rt else ''}, {scn.sim.duration} s")
    out.mkdir(parents=True, exist_ok=True)
    csv = out / "paper_smes_realtime.csv"
    res = launch(scn, clock="realtime", csv=str(csv), runs_dir=out)  # out/<run id>/
    print(format_summary(res))
    print(margin_line(scn))
    timing = (res.summaries.get("plant") or {}).get("timing") or {}
    if timing and not timing.get("trustworthy", True):
        print("  hint: this machine's timing may have decided this run: "
              + ("run it without --no-rt (realtime scheduling)" if not rt else
                 "`swingloop doctor` says what the realtime settings were granted")
              + f"; `swingloop fidelity {DEMO_SCENARIO}` compares it with the lockstep run")
    print(verdict_legend(scn))
    if not res.ok:
        return res.exit_code
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    ref = simulate_to_csv(scn.replace(control__devices="none"), duration=scn.sim.duration)
    png = swing_curves(out / "swing_paper_smes.png",
                       [("SMES fuzzy over the bus, realtime", rows[:, 0], np.degrees(rows[:, 1])),
                        ("no control, in-process", ref.rows[:, 0], np.degrees(ref.rows[:, 1]))],
                       title=f"Fault cleared after {scn.fault.clear} s, 28 ms loop delay",
                       ylim=(-90, 400))
    print(f"  figure: {png} (the swing over the bus against the uncontrolled case)")
    return 0
