"""`python -m recordings record ...`: the recorder process (also `swingloop record`)."""

from __future__ import annotations

import argparse
import sys
import threading

from recordings.recorder import record
from swingloop.bus.cli import EXIT_FAIL, EXIT_INTERRUPTED, EXIT_OK, err, guarded, say, write_summary
from swingloop.bus.errors import ParameterError
from swingloop.bus.rt import configure, report
from swingloop.bus.scenario import load_scenario
from swingloop.bus.session import add_zenoh_args, session_from_args


def add_record_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, metavar="RUN_ID", help="run namespace to record")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="MCAP file to write")
    p.add_argument("--scenario", help="scenario TOML to store in the file's metadata")
    p.add_argument("--summary", help="write the end-of-run summary JSON here")
    p.add_argument("--flush-every", type=float, default=0.2, metavar="S",
                   help="close the open chunk at least this often (default 0.2 s)")
    add_zenoh_args(p)


def run_record(args: argparse.Namespace) -> int:
    return guarded("recorder", lambda: _record(args))


def _record(args: argparse.Namespace) -> int:
    meta: dict = {}
    scn = None
    if args.scenario:
        scn = load_scenario(args.scenario)
        meta["scenario"] = scn.to_dict()
        with open(args.scenario, encoding="utf-8") as f:
            meta["scenario_toml"] = f.read()
    if not (0.01 <= args.flush_every <= 60):
        raise ParameterError(f"--flush-every {args.flush_every!r} must be in [0.01, 60] s")
    with session_from_args(args, "client") as session:
        granted = configure("recorder", scn.bus) if scn is not None else None
        if granted is not None:
            report(say, "recorder", granted)
        summary = record(session, args.output, args.run, metadata=meta,
                         flush_every=args.flush_every, stop=threading.Event())
        summary["realtime"] = granted.as_dict() if granted else None
    write_summary(args.summary, summary)
    if summary.get("error"):
        err("recorder", summary["error"])
        return EXIT_FAIL
    say(f"recorder: {summary['messages']} messages on {len(summary['channels'])} "
        f"channels, {summary['gaps']} sequence gaps, {summary['rejected']} rejected "
        f"-> {args.output}")
    return EXIT_INTERRUPTED if summary.get("end") == "interrupted" else EXIT_OK


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m recordings")
    sub = p.add_subparsers(dest="cmd", required=True)
    add_record_args(sub.add_parser("record", help="record a run namespace to MCAP"))
    args = p.parse_args(argv)
    return run_record(args)


if __name__ == "__main__":
    sys.exit(main())
