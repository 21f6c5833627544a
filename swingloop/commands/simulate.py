"""`swingloop simulate`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse

from swingloop.bus.cli import EXIT_FAIL, EXIT_OK
from swingloop.commands.common import (
    add_control,
    add_scenario,
    load,
)

NAME = "simulate"
HELP = ("one trajectory from the pre-fault equilibrium; writes a CSV of states, bus-M "
        "measurements and device commands")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)
    sp.add_argument("--clear", type=float, help="fault duration in s (default: scenario)")
    sp.add_argument("--duration", type=float, help="simulated seconds (default: scenario)")
    sp.add_argument("--csv", help="CSV output file ('-' for stdout)")
    sp.add_argument("--plot", help="write the swing curve to this PNG")
    add_control(sp)


def run(args: argparse.Namespace) -> int:
    from swingloop.runs import simulate_to_csv

    scn = load(args)
    res = simulate_to_csv(scn, clear=args.clear, duration=args.duration, csv=args.csv,
                          plot=args.plot)
    if args.csv != "-":
        print(res.summary())
    return EXIT_OK if res.result.status != "non_finite" else EXIT_FAIL
