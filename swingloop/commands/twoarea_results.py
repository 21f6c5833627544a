"""`swingloop twoarea-results`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
from pathlib import Path

from bus.cli import EXIT_OK
from swingloop.commands.common import progress

NAME = "twoarea-results"
HELP = ("regenerate the two-area results (reconstruction at bus 8, CCT and inter-area damping "
        "for every law, loop delay) into docs/TWOAREA_RESULTS.md with PNG figures")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--out", default="docs", help="output folder (default docs)")
    sp.add_argument("--jobs", type=int, help="worker processes (default: one per core)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from swingloop.twoarea_study import EVENTS, run_study

    with progress(0, "twoarea-results", not args.no_progress) as bar:
        path, res = run_study(Path(args.out), jobs=args.jobs, progress=bar)
    t = res.tasks
    print(f"wrote {path} and its figures")
    print("  CCT (s): " + ", ".join(f"{k[1]} {v:.3f}" for k, v in t.items() if k[0] == "cct"))
    print("  damping: " + ", ".join(f"{k[1]} {v['zeta']:.1%}" for k, v in t.items()
                                    if k[0] == "ring"))
    worst = max(t[("rec", lb)][0].angle_rms_deg for lb, _ in EVENTS)
    print(f"  reconstruction: worst angle RMS after offset {worst:.2f} deg")
    return EXIT_OK
