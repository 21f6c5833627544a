"""`swingloop recover`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
from pathlib import Path

from swingloop.bus.cli import EXIT_OK
from swingloop.commands.common import recording

NAME = "recover"
HELP = ("rewrite every complete record of a cut MCAP file (a killed recorder) into a valid "
        "file")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("file", help="the MCAP file to recover")
    sp.add_argument("-o", "--output", help="output file (default FILE.recovered.mcap)")


def run(args: argparse.Namespace) -> int:
    from recordings.mcapio import recover

    src = recording(args.file, finished=False)
    dst = Path(args.output) if args.output else src.with_name(src.stem + ".recovered.mcap")
    r = recover(src, dst)
    span = (r.last_log_ns - r.first_log_ns) / 1e9 if r.first_log_ns is not None else 0.0
    print(f"recovered {r.messages} messages on {r.channels} channels ({span:.3f} s of log "
          f"time, {r.metadata} metadata records) into {dst}"
          + ("; the input was cut inside a record (killed writer): everything before the cut "
             "is kept" if r.truncated else "; the input was complete"))
    return EXIT_OK
