"""PSS/E cases on the compiled core against ANDES: a whole trajectory (a bus fault at 1 s
cleared after 0.1 s by opening a branch) of each case at a fixed 1 ms step, swingloop's
trajectory engine (:func:`swingloop.pssenet.dynamic.trajectory`: RK4 on the Kron-reduced network)
and ANDES's (its implicit trapezoidal method, tests/oracle/andes_time.py, run in a
subprocess of this one, the same case, event, duration and step).

    python -m bench.networks [--duration 10] [--repeat 5] [--lanes 256] [--no-andes] [--write]

Then the bundled IEEE 39 scenarios launched in real time at 1 kHz (the plant, the
controllers and the recorder as processes, ``launch --clock realtime``): the plant's work
per tick and its overruns, from its timing summary; and a CCT sweep of ``--lanes``
clearing times on IEEE 39 in the compiled lanes, against the bisection.

swingloop's figure is the median of ``--repeat`` runs after one that compiles (its compile
and set-up times are given apart: the power flow, the machines' equilibrium and the three
reductions); ANDES's is its trajectory (TDS) alone, one run, its set-up and power flow
given apart. Per step: the trajectory's time over its steps, the cost a real-time plant of
that case pays per 1 ms tick for its machines (the devices, the frame and publishing come
on top).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench.common import ROOT, write_section
from bench.twoarea import realtime, realtime_row, sweep_row, sweep_scenario
from swingloop.bus.scenario import Scenario
from swingloop.pssenet.dynamic import dynamics, trajectory
from swingloop.pssenet.dyr import read_dyr
from swingloop.pssenet.network import build
from swingloop.pssenet.powerflow import solve
from swingloop.pssenet.raw import read_raw
from swingloop.pssenet.reduction import Event
from swingloop.scenario import resolve

# name -> (RAW, DYR under ANDES's bundled cases, faulted bus, branch opened)
CASES = {"kundur_full": ("kundur/kundur.raw", "kundur/kundur_full.dyr", 8, (8, 9, "1")),
         "ieee14": ("ieee14/ieee14.raw", "ieee14/ieee14.dyr", 2, (2, 4, "1")),
         "wecc_gencls": ("wecc/wecc.raw", "wecc/wecc_gencls.dyr", 79, (77, 79, "2")),
         "wecc_full": ("wecc/wecc.raw", "wecc/wecc_full.dyr", 79, (77, 79, "2")),
         "npcc_full": ("npcc/npcc.raw", "npcc/npcc_full.dyr", 45, (45, 46, "1"))}
ORACLE = ROOT / "tests" / "oracle" / "andes_time.py"
# ANDES's detailed cases as plants, the SMES (damping law) at a bus with machines behind
# both sides of its frame: case -> (bus M, side A)
PLANTS = {"npcc_full": (51, "50-51:1"), "wecc_full": (30, "30-31:1")}


def as_plant(base: Path, name: str) -> Scenario:
    """ieee39_smes moved onto ANDES's case ``name``: its event, the SMES at PLANTS' bus."""
    raw, dyr, bus, (f, t, c) = CASES[name]
    m, side_a = PLANTS[name]
    return resolve("ieee39_smes").replace(
        plant__case__raw=str(base / raw), plant__case__dyr=str(base / dyr),
        plant__event__bus=bus, plant__event__trip=f"{f}-{t}:{c}", plant__facts__bus=m,
        plant__facts__sssc="none", plant__facts__side_a=side_a)


def _andes_cases() -> Path:
    spec = importlib.util.find_spec("andes")
    if spec is None:
        raise SystemExit("ANDES is not installed (pip install 'swingloop[oracle]'): its "
                         "bundled cases are what this times (--no-andes still reads them)")
    return Path(spec.submodule_search_locations[0]) / "cases"


def ours(raw: Path, dyr: Path, bus: int, trip: tuple[int, int, str], duration: float,
         repeat: int) -> dict[str, float]:
    t0 = time.perf_counter()
    net = build(read_raw(raw))
    pf = solve(net)
    dyn = dynamics(net, pf, read_dyr(dyr), str(dyr))
    setup = time.perf_counter() - t0
    f, t, c = trip
    ev = Event(bus=bus, t_fault=1.0, t_clear=1.1, trip=(f"line {f}-{t}:{c}",))
    t0 = time.perf_counter()
    trajectory(net, pf, dyn, ev, duration=duration)
    first = time.perf_counter() - t0
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        trajectory(net, pf, dyn, ev, duration=duration)
        runs.append(time.perf_counter() - t0)
    return {"setup_s": setup, "first_s": first, "median_s": statistics.median(runs),
            "machines": len(dyn.bus), "buses": net.n, "models": dyn.kinds()}


def andes(raw: str, dyr: str, bus: int, trip: tuple[int, int, str], duration: float
          ) -> dict[str, float]:
    p = subprocess.run([sys.executable, str(ORACLE), raw, dyr, str(bus), str(trip[0]),
                        str(trip[1]), trip[2], "--duration", f"{duration:g}"],
                       capture_output=True, text=True, timeout=3600, cwd=ORACLE.parent)
    if p.returncode != 0:
        raise SystemExit(f"ANDES failed on {raw}: {p.stderr[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--lanes", type=int, default=256)
    ap.add_argument("--no-andes", action="store_true",
                    help="time swingloop alone (on ANDES's bundled cases, still)")
    ap.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    a = ap.parse_args(argv)
    base = _andes_cases()
    steps = round(a.duration / 1e-3)
    rows = [f"| case | buses | machines and models | swingloop, {a.duration:g} s (median) | "
            "per 1 ms step | its set-up; first run (compiling) | ANDES trajectory | "
            "ANDES set-up + power flow | ANDES / swingloop |",
            "|---|---|---|---|---|---|---|---|---|"]
    for name, (raw, dyr, bus, trip) in CASES.items():
        o = ours(base / raw, base / dyr, bus, trip, a.duration, a.repeat)
        an = None if a.no_andes else andes(raw, dyr, bus, trip, a.duration)
        rows.append(f"| `{name}` | {o['buses']} | {o['models']} | {o['median_s'] * 1e3:.0f} ms | "
                    f"{o['median_s'] / steps * 1e6:.1f} us | {o['setup_s']:.2f} s; "
                    f"{o['first_s']:.1f} s | "
                    + ("- | - | - |" if an is None else
                       f"{an['tds_s']:.1f} s | {an['setup_s'] + an['pflow_s']:.1f} s | "
                       f"{an['tds_s'] / o['median_s']:.0f}x |"))
        print(rows[-1], flush=True)
    rrows = ["| `launch ... --clock realtime` | plant work per tick: mean | p50 | p99 | "
             "lateness p99 | max | overruns |", "|---|---|---|---|---|---|---|"]
    for name, scn in (("ieee39", "ieee39"), ("ieee39_smes", "ieee39_smes"),
                      ("ieee39_both", "ieee39_both"),
                      *((k, as_plant(base, k)) for k in PLANTS)):
        rrows.append(realtime_row(f"`{name} --rt`", realtime(scn, a.duration, rt=True)))
        print(rrows[-1], flush=True)
    srows = [f"| scenario | {a.lanes}-lane sweep (5 s window) | its CCT | bisection "
             "(trajectory engine) | its CCT |", "|---|---|---|---|---|"]
    for name in ("ieee39", "ieee39_smes"):
        srows.append(sweep_row(f"`{name}`", sweep_scenario(resolve(name), a.lanes)))
        print(srows[-1], flush=True)
    body = ("## PSS/E cases: a whole trajectory against ANDES (issue 23)\n\n"
            f"A bus fault at 1 s cleared after 0.1 s by opening a branch, {a.duration:g} s at a "
            "fixed 1 ms step, on ANDES's bundled cases; swingloop's compiled RK4 "
            "(`swingloop.pssenet.dynamic.trajectory`) and ANDES's implicit trapezoidal method (its "
            "TDS routine, run by `tests/oracle/andes_time.py` in the same session):\n\n"
            + "\n".join(rows) + "\n\nIn real time at 1 kHz with `--rt`, "
            f"{a.duration:g} s each with the recorder, the controllers at 100 frames/s: the "
            "bundled IEEE 39 scenarios (ten GENCLS machines) and ANDES's NPCC and WECC "
            "cases with their every control, the SMES's damping law at bus 51 (NPCC) and "
            "30 (WECC):\n\n"
            + "\n".join(rrows) + f"\n\nCCT sweeps on IEEE 39 (`swingloop.api.lanes`, "
            f"{a.lanes} clearing times in [0, 0.4] s, the bus-21 event):\n\n"
            + "\n".join(srows))
    print(body)
    if a.write:
        write_section("networks", body, f"python -m bench.networks --duration {a.duration:g} "
                      f"--repeat {a.repeat} --lanes {a.lanes} --write")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
