"""`swingloop case`: read a PSS/E case, solve its power flow and say what it holds."""

from __future__ import annotations

import argparse
import json

from bus.cli import EXIT_OK
from pssenet.summary import inspect, render

NAME = "case"
HELP = ("read a PSS/E RAW file (revisions 32-34) and optionally its DYR file: buses, "
        "machines, the dynamic models found and which swingloop knows, and the "
        "Newton-Raphson power flow (exit 2 naming file, line and field when the case "
        "cannot be read or solved)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("raw", help="the RAW file (power-flow data)")
    sp.add_argument("dyr", nargs="?", help="the DYR file (dynamic data), optional")
    sp.add_argument("--json", action="store_true", help="print the figures as JSON")


def run(args: argparse.Namespace) -> int:
    report = inspect(args.raw, args.dyr)
    print(json.dumps(report, indent=1) if args.json else render(report))
    return EXIT_OK
