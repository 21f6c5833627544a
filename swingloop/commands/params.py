"""`swingloop params`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse

from bus.cli import EXIT_OK

NAME = "params"
HELP = "every parameter with unit, range, status and meaning"


def add_arguments(sp: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    from bus.params import markdown_table
    from bus.scenario import group_types

    print(markdown_table(list(group_types().values())))
    return EXIT_OK
