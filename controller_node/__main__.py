"""`python -m controller_node DEVICE`: one controller process of a bus run."""

from __future__ import annotations

import argparse
import sys

from bus.cli import EXIT_INTERRUPTED, EXIT_OK, check_speed, guarded, say, write_summary
from bus.devices import NAMES
from bus.rt import configure, report
from bus.scenario import apply_sets, load_scenario
from bus.session import add_zenoh_args, session_from_args


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m controller_node",
        description="A controller of a swingloop bus run: subscribes to the bus-M "
                    "measurements, runs the device's law (the scenario's control.DEVICE, or "
                    "--law), passes each command through the link model (delay, jitter, "
                    "loss) and publishes it.",
        epilog="Exit codes: 0 the plant ended the run; 1 bus error; 2 bad arguments, "
               "scenario or law; 130 interrupted.")
    p.add_argument("device", choices=NAMES)
    p.add_argument("--scenario", required=True, help="scenario TOML file")
    p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override one parameter (repeatable)")
    p.add_argument("--run-id", required=True, help="run namespace (the plant's)")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="realtime")
    p.add_argument("--speed", type=float, default=1.0, help="realtime speed factor")
    p.add_argument("--law", help="the law: a registered name or package.module:Class "
                                 "(default: the scenario's control.DEVICE)")
    p.add_argument("--estimator", choices=("paper", "phasor"), help="override the scenario")
    p.add_argument("--latency", type=float, metavar="S", help="link delay (simulated s)")
    p.add_argument("--jitter", type=float, metavar="S", help="jitter scale (simulated s)")
    p.add_argument("--jitter-dist", choices=("uniform", "normal", "exponential"))
    p.add_argument("--drop", type=float, metavar="P", help="loss probability")
    p.add_argument("--seed", type=int, help="link seed")
    p.add_argument("--summary", help="write the end-of-run summary JSON here")
    add_zenoh_args(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return guarded(f"controller_node {args.device}", lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    check_speed(args.speed)
    scn = apply_sets(load_scenario(args.scenario), args.set)
    over = {k: v for k, v in (("control__estimator", args.estimator),
                              ("link__delay", args.latency), ("link__jitter", args.jitter),
                              ("link__jitter_dist", args.jitter_dist),
                              ("link__drop", args.drop), ("link__seed", args.seed))
            if v is not None}
    scn = scn.replace(**over) if over else scn
    from controller_node.node import ControllerNode

    with session_from_args(args, "client") as session:
        node = ControllerNode(session, scn, args.device, args.run_id, clock=args.clock,
                              speed=args.speed, law=args.law,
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
