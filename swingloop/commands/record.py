"""`swingloop record`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse

NAME = "record"
HELP = ("record every key of a run namespace into one MCAP file (stops when the plant ends "
        "the run, or on Ctrl-C)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    from recordings.__main__ import add_record_args
    add_record_args(sp)


def run(args: argparse.Namespace) -> int:
    from recordings.__main__ import run_record

    return run_record(args)
