"""`swingloop params`: every parameter group, the laws' own groups included."""

from __future__ import annotations

import argparse

from bus.cli import EXIT_OK
from swingloop.paramdoc import params_table

NAME = "params"
HELP = ("every parameter with unit, range, status and meaning (the laws' [law.NAME] tables "
        "too)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    print(params_table())
    return EXIT_OK
