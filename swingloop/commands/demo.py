"""`swingloop demo`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "demo"
HELP = "the README's main job: run the paper's case, print the results, write the figures"


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--out", default="runs/demo",
                    help="output folder: the figure, the trajectory CSV and the run's own "
                         "folder OUT/<run id> (default runs/demo)")
    sp.add_argument("--no-rt", action="store_true",
                    help="run without the realtime settings (by default the demo asks for "
                         "them, as `launch --rt`; what the kernel refuses is reported and the "
                         "demo runs on)")


def run(args: argparse.Namespace) -> int:
    from swingloop.runs import demo

    return demo(Path(args.out), rt=not args.no_rt)
