"""`python -m controller_node DEVICE`: one controller process of a bus run."""

from __future__ import annotations

import argparse
import sys

from swingloop.bus.cli import EXIT_INTERRUPTED, EXIT_OK, guarded, say, write_summary
from swingloop.bus.devices import NAMES
from swingloop.bus.rt import configure, report
from swingloop.bus.scenario import apply_sets, load_scenario
from swingloop.bus.session import add_zenoh_args, session_from_args


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m controller_node",
        description="A controller of a swingloop bus run: subscribes to the bus-M "
                    "measurements, runs the device's law (the scenario's control.DEVICE, or "
                    "--law) and publishes each command at once. The channel both ways "
                    "(the scenario's [uplink] and [link] tables) is the plant's: it draws "
                    "the delay, jitter and loss of every command it receives.",
        epilog="Exit codes: 0 the plant ended the run; 1 bus error; 2 bad arguments, "
               "scenario or law; 130 interrupted.")
    p.add_argument("device", choices=NAMES)
    p.add_argument("--scenario", required=True, help="scenario TOML file")
    p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override one parameter (repeatable)")
    p.add_argument("--run-id", required=True, help="run namespace (the plant's)")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="realtime")
    p.add_argument("--law", help="the law: a registered name or package.module:Class "
                                 "(default: the scenario's control.DEVICE)")
    p.add_argument("--estimator", choices=("paper", "phasor"), help="override the scenario")
    p.add_argument("--summary", help="write the end-of-run summary JSON here")
    add_zenoh_args(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return guarded(f"controller_node {args.device}", lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    scn = apply_sets(load_scenario(args.scenario), args.set)
    if args.estimator is not None:
        scn = scn.replace(control__estimator=args.estimator)
    from controller_node.node import ControllerNode

    with session_from_args(args, "client") as session:
        node = ControllerNode(session, scn, args.device, args.run_id, clock=args.clock,
                              law=args.law,
                              log=lambda m: print(m, file=sys.stderr, flush=True))
        granted = configure("controller", scn.bus)
        report(say, args.device, granted)
        node.ready()
        try:
            summary = {**node.run(), "realtime": granted.as_dict()}
        except KeyboardInterrupt:
            write_summary(args.summary, {**node.summary(), "end": "interrupted"})
            return EXIT_INTERRUPTED
        write_summary(args.summary, summary)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
