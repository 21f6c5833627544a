"""`swingloop view`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from swingloop.bus.cli import EXIT_OK
from swingloop.bus.errors import ParameterError
from swingloop.commands.common import recording
from swingloop.commands.replay import convert_to_rerun

NAME = "view"
HELP = "show a recording or a live run in Rerun (viewer bound to 127.0.0.1, analytics off)"


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("file", nargs="?", help="a run's MCAP file")
    sp.add_argument("--live", metavar="RUN_ID", help="subscribe to a live run instead")
    sp.add_argument("--save", metavar="FILE.rrd", help="write a Rerun file")
    sp.add_argument("--spawn", action="store_true", help="start the native viewer")
    sp.add_argument("--serve-web", action="store_true", help="serve the web viewer")
    sp.add_argument("--port", type=int, default=7447, help="--live: the plant's port")
    sp.add_argument("--zenoh-config", metavar="FILE", help="--live: full Zenoh config")
    sp.add_argument("--connect-timeout", type=float, default=10.0, help="--live: seconds")
    sp.add_argument("--scenario", help="--live: the run's scenario TOML (nominal frequency)")
    sp.add_argument("--detach", action="store_true",
                    help="with --spawn/--serve-web: leave the viewer running at the end")
    sp.add_argument("--summary", help="write a summary JSON here")


def run(args: argparse.Namespace) -> int:
    from recordings.viewer import convert, live, open_recording, start_viewer
    from swingloop.bus.cli import install_signal_handlers

    install_signal_handlers()  # SIGTERM runs the finally below: the viewer is stopped too
    modes = sum(bool(x) for x in (args.save, args.spawn, args.serve_web))
    if modes != 1:
        raise ParameterError("choose one of --save FILE.rrd, --spawn, --serve-web")
    if bool(args.file) == bool(args.live):
        raise ParameterError("give a recording (RUN.mcap) or --live RUN-ID, not both")
    if args.file:
        args.file = str(recording(args.file))
    if args.save and not args.live:
        return convert_to_rerun(Path(args.file), args.save)
    proc = url = None
    if not args.save:
        proc, url, page = start_viewer(web=args.serve_web)
        print(f"viewer: logging to {url}" + (f"; open {page}" if page else ""), flush=True)
    try:
        rec = open_recording(args.live, save=args.save, connect=url)
        omega_s = 2 * math.pi * 50.0
        if args.scenario:
            from swingloop.bus.cli import say
            from swingloop.bus.rt import configure, report
            from swingloop.bus.scenario import load_scenario

            scn = load_scenario(args.scenario)
            omega_s = scn.machine.omega_s
            if args.live:  # the run's realtime settings, for the viewer's role
                report(say, "viewer",
                       configure("viewer", scn.bus))
        elif args.file:
            from recordings.replay import recorded_scenario

            omega_s = recorded_scenario(args.file)[0].machine.omega_s
        if args.live:
            import threading

            from swingloop.bus.session import config, open_session

            with open_session(config("client", port=args.port, file=args.zenoh_config),
                              retry_for=args.connect_timeout) as s:
                r = live(s, args.live, rec, stop=threading.Event(), omega_s=omega_s)
        else:
            from recordings.mcapio import iter_raw

            r = convert(iter_raw(args.file), rec, omega_s=omega_s)
        rec.flush()
        print(f"viewer: {r['messages']} messages logged")
        if args.summary:
            from swingloop.bus.cli import write_summary

            write_summary(args.summary, {"node": "viewer", **r})
        if proc is not None and args.detach:
            print(f"viewer left running (pid {proc.pid}); close its window to end it",
                  flush=True)
            proc = None
        elif proc is not None:
            print("viewer running; Ctrl-C to close it", flush=True)
            proc.wait()
    finally:
        if proc is not None and proc.poll() is None:
            import os
            import signal

            os.killpg(proc.pid, signal.SIGTERM)
    return EXIT_OK
