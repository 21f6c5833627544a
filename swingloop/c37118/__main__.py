"""`python -m swingloop.c37118`: the PMU server node of a bus run (``launch --c37118``
starts it; see docs/C37118.md)."""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
import time
from typing import Any

from plant_node.model import nominal_frequency
from swingloop.bus.cli import EXIT_OK, guarded, say, write_summary
from swingloop.bus.errors import ParameterError, SwingloopError
from swingloop.bus.keys import Keys
from swingloop.bus.messages import Event, MessageError, Phasors, decode
from swingloop.bus.rt import configure, report, safe_point
from swingloop.bus.scenario import load_scenario
from swingloop.bus.session import add_zenoh_args, session_from_args
from swingloop.c37118 import DEFAULT_PORT, latency_text, parse_listen
from swingloop.c37118.frames import Stream
from swingloop.c37118.server import PmuServer

GRACE = 0.5  # s of quiet after the plant's end: its last phasors have arrived
MAX_DRAIN = 5.0  # s: the longest wait for them, and for the PDCs' backlogs


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m swingloop.c37118",
        description="Serve the plant's bus-M phasors of a bus run as an IEEE C37.118.2 "
                    "stream over TCP (one PMU: V_M, I_A, I_B, frequency, ROCOF) to any "
                    "number of PDCs. `swingloop launch --c37118` starts it for you.",
        epilog="Exit codes: 0 the run ended; 1 bus failure; 2 bad arguments; 130 "
               "interrupted.")
    p.add_argument("--scenario", required=True, help="the run's scenario TOML")
    p.add_argument("--run-id", required=True, help="the run's namespace")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="realtime",
                   help="realtime: timestamps from the plant's wall clock; lockstep: "
                        "simulated time after --epoch")
    p.add_argument("--listen", default=f"127.0.0.1:{DEFAULT_PORT}", metavar="[HOST:]PORT",
                   help=f"where PDCs connect (default 127.0.0.1:{DEFAULT_PORT})")
    p.add_argument("--rate", type=int, required=True,
                   help="frames per second (the plant publishes its phasors at this rate)")
    p.add_argument("--idcode", type=int, default=1, help="the stream's IDCODE (default 1)")
    p.add_argument("--epoch", type=float, default=None, metavar="UNIX_S",
                   help="lockstep: the UTC instant (s since 1970) of simulated t = 0 "
                        "(default: the server's start, to the whole second)")
    p.add_argument("--pdcs", type=int, default=0, metavar="N",
                   help="hold the run (the plant waits for this node) until N PDCs have "
                        "turned data on, so they miss no frame, for at most "
                        "bus.startup_timeout (default 0: start at once)")
    p.add_argument("--summary", help="write the end-of-run summary JSON here")
    add_zenoh_args(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return guarded("c37118", lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    scn = load_scenario(args.scenario)
    host, port = parse_listen(args.listen)
    if args.pdcs < 0:
        raise ParameterError(f"--pdcs {args.pdcs!r} must be >= 0")
    if not 1 <= args.idcode <= 65534:
        raise ParameterError(f"--idcode {args.idcode!r} must be in 1-65534")
    epoch_ns = int((args.epoch if args.epoch is not None else int(time.time())) * 1e9)
    f0 = nominal_frequency(scn)
    stream = Stream(args.idcode, f"swingloop {scn.name}"[:16], f0, args.rate)
    keys = Keys(args.run_id)
    header = (f"swingloop run {args.run_id}, scenario {scn.name}: the plant's bus M. "
              "Phasors V_M (bus voltage), I_A (into M from side A), I_B (out of M towards "
              "side B), positive sequence, per unit, angles against a reference turning at "
              f"{f0:g} Hz. "
              + ("Timestamps: the plant's wall clock." if args.clock == "realtime" else
                 f"Timestamps: simulated time after {epoch_ns // 10**9} s since 1970 "
                 "(STAT bit 13 set)."))
    ended = threading.Event()
    bad = {"n": 0}
    last = {"at": time.monotonic()}

    def on_phasors(sample: Any) -> None:
        last["at"] = time.monotonic()
        try:
            server.on_phasors(decode(Phasors, sample.payload.to_bytes()))
        except MessageError:
            bad["n"] += 1

    def on_event(sample: Any) -> None:
        try:
            ev = decode(Event, sample.payload.to_bytes())
        except MessageError:
            return
        if ev.source == "plant" and ev.kind == "end":
            ended.set()

    with contextlib.ExitStack() as stack:
        server = stack.enter_context(PmuServer(stream, host, port, clock=args.clock,
                                               epoch_ns=epoch_ns, header=header))
        session = stack.enter_context(session_from_args(args, "client"))
        subs = [session.declare_subscriber(keys.phasors, on_phasors),
                session.declare_subscriber(keys.events, on_event)]
        granted = configure("pmu", scn.bus)  # every thread is there now (swingloop/bus/rt.py)
        report(say, "c37118", granted)
        say(f"c37118: serving run {args.run_id} at {server.address[0]}:{server.address[1]}, "
            f"IDCODE {args.idcode}, {args.rate} frames/s"
            + (f"; waiting for {args.pdcs} PDC(s) to turn data on" if args.pdcs else ""))
        token = None
        interrupted = False
        try:
            if not server.wait_for_pdcs(args.pdcs, scn.bus.startup_timeout):
                raise SwingloopError(f"{args.pdcs} PDC(s) did not turn data on within "
                                     f"bus.startup_timeout = {scn.bus.startup_timeout:g} s")
            token = session.liveliness().declare_token(keys.alive("c37118"))
            while not ended.wait(0.2):
                safe_point()  # under --rt automatic collection is off (swingloop/bus/rt.py)
            # the plant's last frames may still be on their way: until the bus has been
            # quiet for GRACE s (at most MAX_DRAIN s), then every PDC's backlog is sent
            hard = time.monotonic() + MAX_DRAIN
            while time.monotonic() - last["at"] < GRACE and time.monotonic() < hard:
                time.sleep(0.05)
            if not server.drain(MAX_DRAIN):
                say("c37118: some PDC still had frames waiting at the end")
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if token is not None:
                token.undeclare()
            for s in subs:
                s.undeclare()
            server.close()
        summary = {"node": "c37118", **server.summary(), "rejected_messages": bad["n"],
                   "interrupted": interrupted, "realtime": granted.as_dict()}
        write_summary(args.summary, summary)
    pdcs = summary["pdcs"]
    say(f"c37118: {summary['phasors_received']} frames from the plant; {len(pdcs)} PDC"
        f"{'' if len(pdcs) == 1 else 's'} served "
        f"({', '.join(str(p['data_frames']) for p in pdcs) or 'none'} data frames), "
        f"{sum(summary['refused'].values())} frames refused, {summary['dropped']} dropped "
        "for not reading" + latency_text(summary))
    if interrupted:
        raise KeyboardInterrupt
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
