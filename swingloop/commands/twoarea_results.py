"""`swingloop twoarea-results`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
from pathlib import Path

from swingloop.bus.cli import EXIT_OK
from swingloop.commands.common import progress
from swingloop.commands.reproduce import readme_of

NAME = "twoarea-results"
HELP = ("regenerate the two-area results (reconstruction at bus 8, CCT and inter-area damping "
        "for every law, loop delay) into docs/TWOAREA_RESULTS.md with PNG figures")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--out", default="docs", help="output folder (default docs)")
    sp.add_argument("--jobs", type=int, help="worker processes (default: one per core)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp.add_argument("--fit", action="store_true",
                    help="instead: search the controllers' bus-8 equivalent (X_A, X_B) on a "
                         "0.005 pu grid along three uncontrolled faults and print the best ten "
                         "(swingloop/twoarea_study.py)")


def run(args: argparse.Namespace) -> int:
    from swingloop.twoarea_study import EVENTS, fit_equivalent, run_study

    if args.fit:
        with progress(0, "fit", not args.no_progress) as bar:
            rows = fit_equivalent(jobs=args.jobs, progress=bar)
        print("X_A (pu)  X_B (pu)  worst angle RMS (deg)  worst speed RMS / swing")
        for a, b, ang, spd in rows[:10]:
            print(f"{a:8.3f}  {b:8.3f}  {ang:21.3f}  {spd:23.1%}")
        return EXIT_OK
    with progress(0, "twoarea-results", not args.no_progress) as bar:
        path, res = run_study(Path(args.out), jobs=args.jobs, progress=bar,
                              readme=readme_of(Path(args.out), "twoarea"))
    t = res.tasks
    print(f"wrote {path} and its figures")
    print("  CCT (s): " + ", ".join(f"{k[1]} {v:.3f}" for k, v in t.items() if k[0] == "cct"))
    print("  damping: " + ", ".join(f"{k[1]} {v['zeta']:.1%}" for k, v in t.items()
                                    if k[0] == "ring"))
    worst = max(t[("rec", lb)][0].angle_rms_deg for lb, _ in EVENTS)
    print(f"  reconstruction: worst angle RMS after offset {worst:.2f} deg")
    return EXIT_OK
