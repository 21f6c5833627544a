"""`swingloop launch`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
from pathlib import Path

from swingloop.bus.devices import NAMES as DEVICE_NAMES
from swingloop.bus.errors import ParameterError
from swingloop.c37118 import DEFAULT_PORT, parse_listen
from swingloop.commands.common import (
    add_control,
    add_rt,
    load,
)

NAME = "launch"
HELP = ("run plant and controllers as separate processes over Zenoh on loopback, supervise "
        "them, print a summary")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    p_scn = sp.add_argument("scenario", help="scenario TOML path or bundled name")
    del p_scn
    sp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                    help="override one parameter (repeatable)")
    sp.add_argument("--clock", choices=("lockstep", "realtime"), default="realtime",
                    help="lockstep: deterministic, equals `simulate` bit for bit; realtime: "
                         "wall-clock deadlines (default)")
    sp.add_argument("--speed", type=float, default=1.0,
                    help="realtime: simulated seconds per wall second (default 1)")
    sp.add_argument("--clear", type=float, metavar="S",
                    help="fault duration in s: the fault is cleared S after it starts (the "
                         "same as --set fault.clear=S, and as `simulate --clear`; default: "
                         "scenario)")
    sp.add_argument("--duration", type=float, help="simulated seconds (default: scenario)")
    sp.add_argument("--csv", help="the plant's trajectory in the `simulate` CSV format")
    sp.add_argument("--runs-dir", default="runs", help="parent of the run folder (default runs)")
    sp.add_argument("--run-id", help="run namespace (default: a new id)")
    sp.add_argument("--port", type=int, help="router port on 127.0.0.1 (default: a free one)")
    sp.add_argument("--zenoh-router-config", metavar="FILE",
                    help="full Zenoh config for the plant (the router), e.g. TLS")
    sp.add_argument("--zenoh-client-config", metavar="FILE",
                    help="full Zenoh config for the controllers (clients)")
    sp.add_argument("--view", choices=("spawn", "web", "save"),
                    help="also show the run live in Rerun: the native viewer, the web viewer "
                         "(127.0.0.1), or save RUN_FOLDER/run.rrd")
    sp.add_argument("--no-record", action="store_true",
                    help="do not start the recorder (default: RUN_FOLDER/run.mcap)")
    sp.add_argument("--keep-going", action="store_true",
                    help="a dead controller does not stop the run: the plant's watchdog "
                         "holds its device at zero")
    sp.add_argument("--external", action="append", type=external_arg, metavar="DEVICE[=CMD]",
                    help="DEVICE=CMD: start the shell command CMD as DEVICE's controller "
                         "(SWINGLOOP_ENDPOINT, SWINGLOOP_RUN_ID, SWINGLOOP_DEVICE, "
                         "SWINGLOOP_CLOCK, SWINGLOOP_SPEED, SWINGLOOP_SCENARIO, "
                         "SWINGLOOP_FRAMES and, with a Zenoh config file, "
                         "SWINGLOOP_ZENOH_CONFIG in its environment; see docs/WIRE.md); "
                         "DEVICE alone: start everything else, print those variables, and "
                         "wait for your controller to connect (repeatable). It only "
                         "answers: the plant applies the scenario's channel to it")
    sp.add_argument("--netns", action="store_true",
                    help="two hosts on this machine: the plant and the recorder in one network "
                         "namespace, the controllers in another, joined by a veth pair (root)")
    sp.add_argument("--netem", metavar="ARGS",
                    help="with --netns implied: `tc netem ARGS` on both ends of the pair, e.g. "
                         "\"delay 10ms 2ms distribution normal loss 1%%\" (each direction "
                         "crosses it once; `swingloop channel` prints the line matching a "
                         "scenario's channel model)")
    sp.add_argument("--c37118", type=c37118_arg, nargs="?", const=("127.0.0.1", DEFAULT_PORT),
                    metavar="[HOST:]PORT",
                    help="also serve the bus-M phasors (V_M, I_A, I_B, frequency, ROCOF) as "
                         "an IEEE C37.118.2 stream over TCP for PDCs (default "
                         f"127.0.0.1:{DEFAULT_PORT}; docs/C37118.md)")
    sp.add_argument("--c37118-rate", type=int, metavar="FPS",
                    help="its frames per second: a C37.118 rate for the nominal frequency "
                         "(10, 25, 50 or 100 at 50 Hz; 10, 12, 15, 20, 30, 60 or 120 at 60 Hz) "
                         "that divides the control rate (default: the control rate if it is "
                         "one, else the nominal frequency, else the largest that divides it)")
    sp.add_argument("--c37118-pdcs", type=int, default=0, metavar="N",
                    help="hold the run until N PDCs have connected and turned data on, so "
                         "they see it from t = 0, for at most bus.startup_timeout (default 0: "
                         "start at once)")
    add_rt(sp)
    add_control(sp)


def c37118_arg(text: str) -> tuple[str, int]:
    try:
        return parse_listen(text)
    except ParameterError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def external_arg(text: str) -> tuple[str, str | None]:
    dev, sep, cmd = text.partition("=")
    if dev not in DEVICE_NAMES or (sep and not cmd.strip()):
        raise argparse.ArgumentTypeError(f"{text!r}: expected DEVICE or DEVICE=COMMAND with "
                                         f"DEVICE one of {', '.join(DEVICE_NAMES)}")
    return dev, (cmd if sep else None)


def run(args: argparse.Namespace) -> int:
    from swingloop.launch import format_summary, launch
    from swingloop.netns import two_hosts

    external = dict(args.external or [])
    if args.clear is not None:  # after every --set: the flag wins, as in `simulate`
        args.set = [*(args.set or []), f"fault.clear={args.clear!r}"]
    scn = load(args, skip_laws=tuple(external))
    if any(cmd is None for cmd in external.values()) and "bus.startup_timeout" not in " ".join(
            args.set or []):
        scn = scn.replace(bus__startup_timeout=max(scn.bus.startup_timeout, 600.0))
    if not (args.speed > 0):
        raise ParameterError(f"--speed {args.speed!r} must be > 0")
    kw = dict(clock=args.clock, speed=args.speed, csv=args.csv,
              runs_dir=Path(args.runs_dir), run_id=args.run_id, port=args.port,
              router_config=args.zenoh_router_config,
              client_config=args.zenoh_client_config, duration=args.duration,
              keep_going=args.keep_going, record=not args.no_record, view=args.view,
              external=external, c37118=args.c37118, c37118_rate=args.c37118_rate,
              c37118_pdcs=args.c37118_pdcs)
    if args.netns or args.netem:
        if args.zenoh_router_config or args.zenoh_client_config:
            raise ParameterError("--netns writes its own Zenoh configs: drop "
                                 "--zenoh-router-config / --zenoh-client-config")
        with two_hosts(args.netem) as hosts:
            res = launch(scn, hosts=hosts, **kw)
    else:
        res = launch(scn, **kw)
    print(format_summary(res))
    return res.exit_code
