"""`swingloop prepare`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import json

from swingloop.bus.cli import EXIT_OK
from swingloop.commands.common import progress

NAME = "prepare"
HELP = ("compile every built-in numerical kernel now (the plant, the estimators, the fuzzy "
        "engine, each law and the trajectory engine for each plant and pair of laws) into the "
        "compile "
        "cache, with a progress bar; later commands load them (a fraction of a second) "
        "instead of compiling on first use")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--json", action="store_true", help="print what was compiled, as JSON")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from swingloop.prepare import BASE, TWOAREA, is_warm, prepare
    from swingloop.scenario import resolve

    base = resolve(BASE)
    warm = is_warm()
    with progress(0, "compiling", not args.no_progress) as bar:
        out = prepare(base, tuple(resolve(n) for n in TWOAREA), progress=bar)
    out["was_warm"] = warm
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"compiled the pieces and the trajectory engine of {out['jobs']} plant and law "
              "pairs in "
              f"{out['total_s']:.1f} s ({'most were cached already' if warm else 'cold cache'})"
              f"; cache: {out['cache']}")
    return EXIT_OK
