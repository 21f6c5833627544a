"""`swingloop replay`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

from swingloop.bus.cli import EXIT_FAIL, EXIT_OK
from swingloop.bus.devices import NAMES as DEVICE_NAMES
from swingloop.bus.errors import ParameterError
from swingloop.commands.common import recording
from swingloop.controllers import external_responder, law_responder

NAME = "replay"
HELP = ("republish a recording on a fresh run namespace at the recorded pace, convert it for "
        "Rerun, or re-run a controller on its frames")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("file", help="the run's MCAP file")
    sp.add_argument("--speed", type=float, default=1.0, help="pace factor (default 1)")
    sp.add_argument("--port", type=int, help="router port on 127.0.0.1 (default: a free one)")
    sp.add_argument("--run-id", help="the fresh run namespace (default: a new id)")
    sp.add_argument("--zenoh-config", metavar="FILE", help="full Zenoh config (router)")
    sp.add_argument("--to-rerun", metavar="FILE.rrd", help="convert to a Rerun file instead")
    sp.add_argument("--rerun-controller", choices=DEVICE_NAMES, metavar="DEVICE",
                    help="feed the recorded measurements to a fresh controller of DEVICE (the "
                         "recorded scenario's law, --law, or --external) and diff its "
                         "commands against the recorded ones")
    sp.add_argument("--law", help="with --rerun-controller: a law by name or "
                                  "package.module:Class instead of the recorded one")
    sp.add_argument("--external", metavar="CMD",
                    help="with --rerun-controller: a shell command that runs an external "
                         "controller (docs/WIRE.md), asked one measurement at a time")
    sp.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from recordings.replay import recorded_scenario, rerun_controller, to_bus

    path = recording(args.file)
    if args.law and args.external:
        raise ParameterError("--law and --external: choose one")
    if (args.law or args.external) and not args.rerun_controller:
        raise ParameterError("--law and --external go with --rerun-controller DEVICE")
    if args.rerun_controller:
        with contextlib.ExitStack() as stack:
            dev = args.rerun_controller
            responder = (external_responder(dev, args.external, stack) if args.external
                         else law_responder(dev, args.law))
            r = rerun_controller(path, dev, responder)
        if args.json:
            print(json.dumps(r))
        else:
            print(f"{r['device']} re-run on {r['measurements']} recorded measurements of run "
                  f"{r['run']}: {r['identical']} of {r['compared']} commands identical, "
                  f"{r['different']} different (max |difference| {r['max_abs_difference']:g}); "
                  f"{r['unanswered_in_recording']} measurements without a recorded answer")
        return EXIT_OK if r["compared"] > 0 else EXIT_FAIL
    if args.to_rerun:
        return convert_to_rerun(path, args.to_rerun)
    from swingloop.bus.keys import new_run_id
    from swingloop.bus.session import config, free_port, open_session

    if not args.speed > 0:
        raise ParameterError(f"--speed {args.speed!r} must be > 0")
    scn, old = recorded_scenario(path)
    port = args.port or free_port()
    run_id = args.run_id or new_run_id()
    print(f"replaying run {old} as run {run_id} on tcp/127.0.0.1:{port} at x{args.speed:g}",
          file=sys.stderr, flush=True)
    with open_session(config("router", port=port, file=args.zenoh_config)) as s:
        r = to_bus(path, s, run_id, speed=args.speed)
    if args.json:
        print(json.dumps(r))
    else:
        pe = r["pacing_error_ms"]
        print(f"replayed {r['messages']} messages ({r['skipped_rejected']} rejected payloads "
              f"not replayed); pacing error p50 {pe.get('p50', 0):.3f} ms, p90 "
              f"{pe.get('p90', 0):.3f} ms, max {pe.get('max', 0):.1f} ms")
    return EXIT_OK

def convert_to_rerun(path: Path, out: str) -> int:
    from recordings.mcapio import iter_raw
    from recordings.replay import recorded_scenario
    from recordings.viewer import convert, open_recording

    scn, run = recorded_scenario(path)
    t0 = time.perf_counter()
    rec = open_recording(run, save=out)
    r = convert(iter_raw(path), rec, omega_s=scn.machine.omega_s)
    rec.flush()
    wall = time.perf_counter() - t0
    print(f"{out}: {r['rows']} rows from {r['messages']} messages in {wall:.2f} s")
    return EXIT_OK
