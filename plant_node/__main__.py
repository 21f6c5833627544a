"""`python -m plant_node`: the plant process (Zenoh router) of a bus run."""

from __future__ import annotations

import argparse
import contextlib
import sys

from plant_node.node import PlantNode
from swingloop.bus.cli import (
    EXIT_FAIL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    check_speed,
    err,
    guarded,
    say,
    write_summary,
)
from swingloop.bus.errors import ParameterError
from swingloop.bus.keys import new_run_id
from swingloop.bus.rt import configure, report
from swingloop.bus.scenario import apply_sets, load_scenario
from swingloop.bus.session import add_zenoh_args, session_from_args


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m plant_node",
        description="The plant of a swingloop bus run: simulates the machine and line, "
                    "publishes the bus-M measurements, applies the controllers' commands. "
                    "It is the Zenoh router the other nodes connect to.",
        epilog="Exit codes: 0 run completed; 1 aborted (silent controller, overruns, bus "
               "error); 2 bad arguments or scenario; 130 interrupted.")
    p.add_argument("--scenario", required=True, help="scenario TOML file")
    p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override one parameter (repeatable), e.g. control.devices=\"smes\"")
    p.add_argument("--run-id", default=None, help="run namespace (default: a new id)")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="realtime",
                   help="lockstep: step k waits for every controller's answer to "
                        "measurement k; realtime: wall-clock deadlines (default)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="realtime: simulated seconds per wall second (default 1)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: scenario)")
    p.add_argument("--csv", help="write the trajectory (the `simulate` CSV format)")
    p.add_argument("--summary", help="write the end-of-run summary JSON here")
    p.add_argument("--wait-for", action="append", default=[], metavar="NODE",
                   help="also wait for this node's liveliness token before step 0 "
                        "(e.g. recorder, viewer); repeatable")
    p.add_argument("--phasors-every", type=int, default=0, metavar="N",
                   help="also publish the bus-M phasors of every N-th measurement frame on "
                        "plant/phasors (for the synchrophasor server; default 0: none)")
    add_zenoh_args(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return guarded("plant_node", lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    check_speed(args.speed)
    if args.phasors_every < 0:
        raise ParameterError(f"--phasors-every {args.phasors_every!r} must be >= 0")
    scn = apply_sets(load_scenario(args.scenario), args.set)
    run_id = args.run_id or new_run_id()
    with contextlib.ExitStack() as stack:
        csv = stack.enter_context(open(args.csv, "w", encoding="utf-8")) if args.csv else None
        session = stack.enter_context(session_from_args(args, "router"))
        node = PlantNode(session, scn, run_id, clock=args.clock, speed=args.speed, csv=csv,
                         wait_for=tuple(args.wait_for), phasors_every=args.phasors_every,
                         log=lambda m: print(m, file=sys.stderr, flush=True))
        node.granted = configure("plant", scn.bus)  # after set-up: every thread is there
        report(say, "plant", node.granted)
        print(f"plant: run {run_id}, {args.clock}, waiting for "
              f"{', '.join(node.wait_for) or 'no other node'}", file=sys.stderr, flush=True)
        try:
            summary = node.run(args.duration)
        except KeyboardInterrupt:
            summary = {**node.summary(node.elapsed(), "interrupted"), "interrupted": True}
            write_summary(args.summary, summary)
            node.event("end", "interrupted")
            return EXIT_INTERRUPTED
        write_summary(args.summary, summary)
    rtt = "; ".join(f"{d} round trip p50 {v['p50']:.3f} ms" for d, v in
                    summary["rtt_ms"].items() if v.get("n"))
    say(f"plant: {summary['verdict']}; {summary['steps']} steps, "
        + ("completed" if summary["completed"] else "FAILED") + (f"; {rtt}" if rtt else ""))
    if summary["error"]:
        err("plant_node", summary["error"])
        return EXIT_FAIL
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
