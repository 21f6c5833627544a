"""`swingloop demo`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
from pathlib import Path

from swingloop.commands.common import add_rt

NAME = "demo"
HELP = "the README's main job: run the paper's case, print the results, write the figures"


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")
    add_rt(sp)


def run(args: argparse.Namespace) -> int:
    from swingloop.runs import demo

    return demo(Path(args.out), rt=args.rt)
