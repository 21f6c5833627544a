"""`swingloop doctor`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import json

from swingloop.bus.cli import EXIT_FAIL, EXIT_OK
from swingloop.commands.common import add_rt, load

NAME = "doctor"
HELP = ("what this machine grants a realtime run (scheduling, CPUs, locked memory) and how "
        "late a 1 kHz loop wakes here, with and without the plant's settings")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("scenario", nargs="?", help="scenario whose [bus] realtime settings to "
                                                "try (default: the built-in defaults)")
    sp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                    help="override one parameter (repeatable), e.g. bus.cpus_plant=1")
    add_rt(sp)
    sp.add_argument("--no-probe", action="store_true", help="skip the 2 x 2 s pacing probes")
    sp.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    from swingloop.doctor import diagnose, format_report

    scn = load(args)
    d = diagnose(scn.bus, probe=not args.no_probe)
    b = scn.bus
    asked = (f"asked: sched {b.sched}, mlock {'on' if b.mlock else 'off'}, gc {b.gc}"
             + ("" if args.rt else "; add --rt to try the realtime settings"))
    print(json.dumps(d, indent=1) if args.json else format_report(d, asked))
    return EXIT_OK if d["all_granted"] else EXIT_FAIL
