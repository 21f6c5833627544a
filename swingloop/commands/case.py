"""`swingloop case`: read a PSS/E case, solve its power flow and say what it holds; with
``--fault``, the machines' trajectory after a bus fault (every model of
:data:`swingloop.pssenet.dynamic.SIMULATED`; ``--cct``: its critical clearing time); with
``--modes``, the small-signal modes of every machine with its controls; ``--loads`` the
time-domain load model (:mod:`swingloop.pssenet.loads`) of both."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from swingloop.bus.cli import EXIT_FAIL, EXIT_OK, EXIT_USAGE
from swingloop.plots import swing_curves
from swingloop.pssenet.dynamic import CONVENTIONS, cct, dynamics, rotor_shares, trajectory
from swingloop.pssenet.dyr import read_dyr
from swingloop.pssenet.loads import Loads, load_model
from swingloop.pssenet.network import Network, build
from swingloop.pssenet.params import CaseParams
from swingloop.pssenet.powerflow import PowerFlow, solve
from swingloop.pssenet.raw import read_raw
from swingloop.pssenet.reduction import OSCILLATORY, SLIP, Event, peak_from_coi, relative_to_coi
from swingloop.pssenet.summary import inspect, render

NAME = "case"
HELP = ("read a PSS/E RAW file (revisions 32-34) and optionally its DYR file: buses, "
        "machines, the dynamic models found and which swingloop knows, and the "
        "Newton-Raphson power flow; with --fault, the machines' trajectory after a bus "
        "fault (GENCLS, GENROU and GENSAL machines with their exciters, governors and "
        "stabilisers; --loads zip: the loads' constant-power, constant-current and "
        "constant-admittance parts), with --cct its critical clearing "
        "time, with --modes the small-signal modes at the power flow "
        "(exit 2 naming file, line and field when the case cannot be read or solved; "
        "exit 1 when the machines lose synchronism, with --cct when they lose it even "
        "with the fault cleared at once)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.epilog = ("Exit codes: 0 ok; 1 synchronism lost (with --cct: lost even with the fault "
                 "cleared at once); 2 the case cannot be read or solved, or bad usage; 130 "
                 "interrupted.")
    sp.add_argument("raw", help="the RAW file (power-flow data)")
    sp.add_argument("dyr", nargs="?", help="the DYR file (dynamic data), optional")
    sp.add_argument("--json", action="store_true", help="print the figures as JSON")
    g = sp.add_argument_group("trajectory (GENCLS, GENROU and GENSAL machines; exciters "
                              "EXDC2, IEEEX1, ESDC2A, EXST1, ESST3A, SEXS; governors TGOV1, "
                              "IEEEG1; stabilisers IEEEST, ST2CUT; any other model is an "
                              "error naming it)")
    g.add_argument("--fault", type=int, metavar="BUS",
                   help="a bolted fault (1e-4 j pu) at this bus number, from --t-fault")
    g.add_argument("--trip", action="append", default=[], metavar="I-J:CKT",
                   help="open this branch when the fault clears (repeatable), e.g. 8-9:1 "
                        "or 9-8:1; a two-winding transformer as I-J:CKT too, one winding of "
                        "a three-winding one as 'I-J-K:CKT wN'")
    g.add_argument("--t-fault", type=float, default=1.0, help="fault instant, s (default 1)")
    g.add_argument("--clear", type=float, default=None,
                   help="fault duration, s (default 0.1; not with --cct, which searches it)")
    g.add_argument("--duration", type=float, default=5.0, help="simulated s (default 5)")
    g.add_argument("--plot", type=Path, help="write the angles against the inertia centre "
                                             "to this PNG")
    g.add_argument("--cct", action="store_true",
                   help="instead of one trajectory, the critical clearing time: the longest "
                        "fault (1 ms steps, up to --longest) after which no machine passes "
                        "180 deg from the inertia centre within --duration")
    g.add_argument("--longest", type=float, default=None,
                   help="the longest fault --cct tries, s (default 1)")
    g.add_argument("--convention", choices=CONVENTIONS, default="psse",
                   help="how the models are read: " + "; ".join(
                       f"{k}: {v}" for k, v in CONVENTIONS.items()) + " (default psse)")
    decl = {f.name: f for f in dataclasses.fields(CaseParams)}
    g.add_argument("--loads", choices=decl["loads"].metadata["choices"],
                   default=decl["loads"].default,
                   help=f"{decl['loads'].metadata['info']} (plant.case.loads; default "
                        f"{decl['loads'].default})")
    g.add_argument("--load-v-min", type=float, default=decl["load_v_min"].default,
                   metavar="PU", help=f"{decl['load_v_min'].metadata['info']} "
                                      f"(plant.case.load_v_min; default "
                                      f"{decl['load_v_min'].default} pu)")
    g.add_argument("--modes", action="store_true",
                   help="the small-signal modes at the power flow (every machine with its "
                        "exciter, governor and stabiliser, linearised with their limits "
                        "free): frequency and damping ratio of each oscillatory mode")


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


def _usage(text: str) -> int:
    print(f"swingloop: error: {text}", file=sys.stderr)
    return EXIT_USAGE


def _misuse(args: argparse.Namespace) -> str | None:
    """What is wrong with the flags together, or None."""
    if args.modes and (args.fault is not None or args.trip or args.plot or args.cct):
        return "--modes is the small-signal analysis at the power flow: it takes no event"
    if args.fault is None and not args.modes and (args.loads, args.load_v_min) != (
            CaseParams.loads, CaseParams.load_v_min):
        return "--loads and --load-v-min belong to the trajectory and the modes"
    if args.fault is None and (args.trip or args.plot or args.cct):
        return "--trip, --plot and --cct belong to the trajectory: give --fault BUS"
    if args.cct and (args.plot or args.clear is not None):
        return "--cct searches the fault's length over many runs: not with --clear or --plot"
    if args.longest is not None and not args.cct:
        return "--longest belongs to --cct"
    if (args.fault is not None or args.modes) and args.dyr is None:
        return "--fault and --modes need the DYR file (the machines' dynamic models)"
    if args.cct and args.t_fault + (args.longest or 1.0) > args.duration:
        return (f"--t-fault {args.t_fault:g} + --longest {args.longest or 1.0:g} s ends past "
                f"--duration {args.duration:g} s")
    return None


def _loads(args: argparse.Namespace, net: Network, pf: PowerFlow) -> Loads | None:
    """The load model of --loads and --load-v-min, checked against their declarations
    (:class:`swingloop.pssenet.params.CaseParams`); None for constant admittances."""
    c = CaseParams(loads=args.loads, load_v_min=args.load_v_min)
    return None if c.loads == "z" else load_model(net, pf, c.loads, c.load_v_min)


def run(args: argparse.Namespace) -> int:
    wrong = _misuse(args)
    if wrong:
        return _usage(wrong)
    args.clear = 0.1 if args.clear is None else args.clear
    args.longest = 1.0 if args.longest is None else args.longest
    if args.fault is None and not args.modes:
        report = inspect(args.raw, args.dyr)
        print(json.dumps(report, indent=1) if args.json else render(report))
        return EXIT_OK
    net = build(read_raw(args.raw))
    pf = solve(net)
    recs = read_dyr(args.dyr)
    mach = dynamics(net, pf, recs, args.dyr, convention=args.convention)
    loads = _loads(args, net, pf)
    if args.modes:
        return _modes(args, rotor_shares(net, pf, mach, loads=loads), mach)
    ev = Event(bus=args.fault, t_fault=args.t_fault, t_clear=args.t_fault + args.clear,
               trip=tuple(_branch(net, b) for b in args.trip))
    what = mach.kinds()
    if args.cct:
        return _cct(args, cct(net, pf, mach, ev, duration=args.duration,
                              longest=args.longest, loads=loads), ev, what, len(mach.name))
    t, delta = trajectory(net, pf, mach, ev, duration=args.duration, loads=loads)
    peak_rad, worst = peak_from_coi(delta, mach.M)
    peak = float(np.degrees(peak_rad))
    lost = peak_rad > SLIP
    out = {"machines": len(mach.name), "models": what, "convention": args.convention,
           "loads": args.loads, "load_v_min": args.load_v_min, "fault_bus": args.fault,
           "t_fault": args.t_fault,
           "clear": args.clear, "trip": list(ev.trip), "duration": args.duration,
           "largest_angle_from_coi_deg": peak, "machine": mach.name[worst],
           "synchronism": "lost" if lost else "kept"}
    if args.plot:
        rel = np.degrees(relative_to_coi(delta, mach.M))
        swing_curves(args.plot, [(n, t, rel[:, j]) for j, n in enumerate(mach.name)][:12],
                     title=f"{Path(args.raw).name}: fault at bus {args.fault}, cleared after "
                           f"{args.clear:g} s", ylabel="rotor angle from the inertia centre "
                                                   "(deg)")
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"{what} ({args.convention} reading, loads {args.loads}), fault at bus "
              f"{args.fault} from "
              f"{args.t_fault:g} s cleared after {args.clear:g} s"
              + (f" opening {', '.join(ev.trip)}" if ev.trip else "")
              + f"; {args.duration:g} s simulated")
        print(f"largest angle from the inertia centre: {peak:.1f} deg (machine "
              f"{mach.name[worst]}): synchronism {'LOST' if lost else 'kept'} "
              f"(lost = beyond {np.degrees(SLIP):g} deg)"
              + (f"; plot: {args.plot}" if args.plot else ""))
    return EXIT_FAIL if lost else EXIT_OK


def _cct(args: argparse.Namespace, res, ev: Event, what: str, n: int) -> int:
    out = {"machines": n, "models": what, "convention": args.convention,
           "fault_bus": args.fault, "t_fault": ev.t_fault,
           "trip": list(ev.trip), "duration": args.duration, "longest": args.longest,
           "cct": res.cct, "lost_at_once": res.lost_at_once, "step": res.h, "runs": res.runs}
    code = EXIT_FAIL if res.lost_at_once else EXIT_OK
    if args.json:
        print(json.dumps(out, indent=1))
        return code
    opened = f", {', '.join(ev.trip)} opened at clearing" if ev.trip else ""
    head = (f"{what} ({args.convention} reading), fault at bus {args.fault} from "
            f"{args.t_fault:g} s{opened}")
    if res.lost_at_once:
        print(f"{head}: synchronism is LOST even with the fault cleared at once (a machine "
              f"passes {np.degrees(SLIP):g} deg from the inertia centre): no CCT")
    elif res.cct is None:
        print(f"{head}: synchronism holds for every fault up to {args.longest:g} s "
              f"({res.runs} runs of {args.duration:g} s): CCT > {args.longest:g} s")
    else:
        print(f"{head}: CCT = {res.cct:.3f} s (the longest fault, in {res.h * 1e3:g} ms "
              f"steps, after which no machine passes {np.degrees(SLIP):g} deg from the "
              f"inertia centre within {args.duration:g} s; {res.runs} runs)")
    return code


UNSTABLE = 1e-4  # 1/s: a real part above this grows (below: the angle reference's 0)


def _modes(args: argparse.Namespace, shares: tuple[np.ndarray, ...], mach) -> int:
    mu, share, top = shares
    osc = mu.imag > OSCILLATORY
    rows = [{"re": float(m.real), "im": float(m.imag), "hz": float(m.imag / (2 * np.pi)),
             "damping_ratio": round(float(-m.real / abs(m)), 12) + 0.0,
             "rotor_share": round(float(s), 6), "machine": mach.name[t]}
            for m, s, t in zip(mu[osc], share[osc], top[osc], strict=True)]
    worst = mu[np.argmax(mu.real)]
    grows = bool(worst.real > UNSTABLE)
    what = mach.kinds()
    if args.json:
        print(json.dumps({"models": what, "convention": args.convention,
                          "eigenvalues_per_s": [[float(m.real), float(m.imag)] for m in mu],
                          "largest_real_part_per_s": float(worst.real),
                          "small_signal_stable": not grows, "modes": rows}, indent=1))
        return EXIT_OK
    print(f"{what} at the power flow ({args.convention} reading): {len(mu)} eigenvalues "
          f"(one per state), {len(rows)} oscillatory modes")
    print(f"largest real part {worst.real:+.5f} 1/s"
          + (f" ({'a swing mode' if worst.imag > OSCILLATORY else 'a real mode'}, "
             f"{mach.name[top[np.argmax(mu.real)]]} most in it): NOT small-signal stable"
             if grows else ": small-signal stable (one eigenvalue is 0, the angle "
             "reference)"))
    print("  frequency (Hz)  damping ratio  eigenvalue (1/s)      rotor share  most in")
    for r in rows:
        print(f"  {r['hz']:14.4f}  {r['damping_ratio']:13.5f}  {r['re']:+.5f} "
              f"{r['im']:+.5f}j  {r['rotor_share']:11.2f}  {r['machine']}")
    print("  (rotor share: the rotor angles' and speeds' part of the mode's participation; "
          "near 1 a swing mode, the inter-area one the slowest of those)")
    return EXIT_OK
