"""`swingloop fidelity`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swingloop.bus.cli import EXIT_FAIL, EXIT_OK
from swingloop.commands.common import add_control, add_rt, load

NAME = "fidelity"
HELP = ("run a scenario under the lockstep and the realtime clock and report how far the "
        "realtime trajectory is from the lockstep one, and why (transport latency, timing); "
        "exit 0 when the realtime result can be trusted, 1 when not")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("scenario", help="scenario TOML path or bundled name")
    sp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                    help="override one parameter (repeatable)")
    sp.add_argument("--duration", type=float, help="simulated seconds (default: scenario)")
    sp.add_argument("--runs-dir", default="runs", help="parent of the two run folders")
    sp.add_argument("--no-record", action="store_true",
                    help="realtime run without the recorder (default: as launch runs it)")
    sp.add_argument("--plot", metavar="PNG", help="delta under both clocks and their "
                                                 "difference")
    sp.add_argument("--json", metavar="FILE", help="write the report as JSON ('-': stdout)")
    add_rt(sp)
    add_control(sp)


def run(args: argparse.Namespace) -> int:
    from swingloop.fidelity import compare, format_report, plot
    from swingloop.launch import format_summary, launch

    scn = load(args)
    if args.duration is not None:
        scn = scn.replace(sim__duration=args.duration)
    runs = Path(args.runs_dir)
    csv = {}
    summaries = {}
    for clock in ("lockstep", "realtime"):
        csv[clock] = runs / f"fidelity-{clock}.csv"
        res = launch(scn, clock=clock, csv=str(csv[clock]), runs_dir=runs,
                     record=clock == "realtime" and not args.no_record)
        if not res.ok:
            print(format_summary(res))
            return res.exit_code
        summaries[clock] = res.summaries["plant"] or {}
    f = compare(scn, lockstep_csv=csv["lockstep"], realtime_csv=csv["realtime"],
                realtime_summary=summaries["realtime"])
    print(format_report(f))
    if args.plot:
        print(f"  figure: {plot(Path(args.plot), scn, csv['lockstep'], csv['realtime'])}")
    if args.json:
        text = json.dumps(f.as_dict(), indent=1)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n", encoding="utf-8")
    # 0: the realtime result can be trusted; 1: it cannot (or lockstep left in-process)
    return EXIT_OK if f.trustworthy and f.lockstep_equals_inprocess else EXIT_FAIL
