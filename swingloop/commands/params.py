"""`swingloop params`: every parameter group, the laws' own groups included, beside one
scenario's values (the demo's by default)."""

from __future__ import annotations

import argparse

from swingloop.bus.cli import EXIT_OK
from swingloop.commands.common import add_scenario, load
from swingloop.paramdoc import params_table
from swingloop.runs import DEMO_SCENARIO

NAME = "params"
HELP = ("every parameter: its declared default (what a scenario that omits it gets), its value "
        f"in a scenario (the demo's, {DEMO_SCENARIO}, unless one is named), unit, range, "
        "status and meaning (the laws' [law.NAME] tables too)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp, default=DEMO_SCENARIO)


def run(args: argparse.Namespace) -> int:
    scn = load(args)
    print(f"Parameters: the declared default, and the value in scenario {scn.name} (column "
          f"`in {scn.name}`, bold where it differs from the default; '-': a table of another "
          "plant model, which this scenario cannot set). Another scenario: `swingloop params "
          "SCENARIO`, with --set SECTION.KEY=VALUE as in every command.\n")
    print(params_table(scn))
    return EXIT_OK
