"""`swingloop case`: read a PSS/E case, solve its power flow and say what it holds; with
``--fault``, the classical-machine trajectory after a bus fault."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from bus.cli import EXIT_FAIL, EXIT_OK, EXIT_USAGE
from pssenet.classical import Event, machines, relative_to_coi, trajectory
from pssenet.dyr import read_dyr
from pssenet.network import build
from pssenet.powerflow import solve
from pssenet.raw import read_raw
from pssenet.summary import inspect, render
from swingloop.plots import swing_curves

NAME = "case"
HELP = ("read a PSS/E RAW file (revisions 32-34) and optionally its DYR file: buses, "
        "machines, the dynamic models found and which swingloop knows, and the "
        "Newton-Raphson power flow; with --fault, the classical (GENCLS) trajectory after a "
        "bus fault (exit 2 naming file, line and field when the case cannot be read or "
        "solved; exit 1 when the machines lose synchronism)")
SLIP = 180.0  # deg: a machine this far from the inertia centre has lost synchronism


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("raw", help="the RAW file (power-flow data)")
    sp.add_argument("dyr", nargs="?", help="the DYR file (dynamic data), optional")
    sp.add_argument("--json", action="store_true", help="print the figures as JSON")
    g = sp.add_argument_group("classical trajectory (every machine GENCLS in the DYR file)")
    g.add_argument("--fault", type=int, metavar="BUS",
                   help="a bolted fault (1e-4 j pu) at this bus number, from --t-fault")
    g.add_argument("--trip", action="append", default=[], metavar="I-J:CKT",
                   help="open this branch when the fault clears (repeatable), e.g. 8-9:1 "
                        "or 9-8:1; a two-winding transformer as I-J:CKT too, one winding of "
                        "a three-winding one as 'I-J-K:CKT wN'")
    g.add_argument("--t-fault", type=float, default=1.0, help="fault instant, s (default 1)")
    g.add_argument("--clear", type=float, default=0.1,
                   help="fault duration, s (default 0.1)")
    g.add_argument("--duration", type=float, default=5.0, help="simulated s (default 5)")
    g.add_argument("--plot", type=Path, help="write the angles against the inertia centre "
                                             "to this PNG")


def _branch(net, spec: str) -> str:
    """The network's name of the branch ``spec`` (either orientation)."""
    names = {br.name for br in net.branches}
    ends, _, ckt = spec.partition(":")
    buses = ends.split("-")
    for kind in ("line", "xfmr", "switch"):
        for order in (buses, buses[::-1]) if len(buses) == 2 else (buses,):
            name = f"{kind} {'-'.join(order)}:{ckt}"
            if name in names:
                return name
    return f"line {spec}"  # not found: trajectory() names it with the near ones


def run(args: argparse.Namespace) -> int:
    if args.fault is None and (args.trip or args.plot):
        print("swingloop: error: --trip and --plot belong to the classical trajectory: give "
              "--fault BUS", file=sys.stderr)
        return EXIT_USAGE
    if args.fault is None:
        report = inspect(args.raw, args.dyr)
        print(json.dumps(report, indent=1) if args.json else render(report))
        return EXIT_OK
    if args.dyr is None:
        print("swingloop: error: --fault needs the DYR file (the machines' H and D)",
              file=sys.stderr)
        return EXIT_USAGE
    net = build(read_raw(args.raw))
    pf = solve(net)
    mach = machines(net, pf, read_dyr(args.dyr))
    ev = Event(bus=args.fault, t_fault=args.t_fault, t_clear=args.t_fault + args.clear,
               trip=tuple(_branch(net, b) for b in args.trip))
    t, delta = trajectory(net, pf, mach, ev, duration=args.duration)
    rel = np.degrees(relative_to_coi(delta, mach.M))
    worst = int(np.argmax(np.max(np.abs(rel), axis=0)))
    peak = float(np.max(np.abs(rel[:, worst])))
    lost = peak > SLIP
    out = {"machines": len(mach.name), "fault_bus": args.fault, "t_fault": args.t_fault,
           "clear": args.clear, "trip": list(ev.trip), "duration": args.duration,
           "largest_angle_from_coi_deg": peak, "machine": mach.name[worst],
           "synchronism": "lost" if lost else "kept"}
    if args.plot:
        swing_curves(args.plot, [(n, t, rel[:, j]) for j, n in enumerate(mach.name)][:12],
                     title=f"{Path(args.raw).name}: fault at bus {args.fault}, cleared after "
                           f"{args.clear:g} s", ylabel="rotor angle from the inertia centre "
                                                   "(deg)")
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"{len(mach.name)} classical machines, fault at bus {args.fault} from "
              f"{args.t_fault:g} s cleared after {args.clear:g} s"
              + (f" opening {', '.join(ev.trip)}" if ev.trip else "")
              + f"; {args.duration:g} s simulated")
        print(f"largest angle from the inertia centre: {peak:.1f} deg (machine "
              f"{mach.name[worst]}): synchronism {'LOST' if lost else 'kept'} "
              f"(lost = beyond {SLIP:g} deg)" + (f"; plot: {args.plot}" if args.plot else ""))
    return EXIT_FAIL if lost else EXIT_OK
