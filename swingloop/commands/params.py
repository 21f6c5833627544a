"""`swingloop params`: every parameter group, the laws' own groups included."""

from __future__ import annotations

import argparse

from bus.cli import EXIT_OK
from bus.params import markdown_table
from bus.scenario import Scenario, group_types
from controller_node.law import law_sections

NAME = "params"
HELP = ("every parameter with unit, range, status and meaning (the laws' [law.NAME] tables "
        "too)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    laws = law_sections(Scenario())
    print(markdown_table([*group_types().values(), *laws.values()]))
    return EXIT_OK
