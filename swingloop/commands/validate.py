"""`swingloop validate`: check a scenario (and its laws) and print it resolved."""

from __future__ import annotations

import argparse

from swingloop.bus.cli import EXIT_OK
from swingloop.bus.scenario import to_toml
from swingloop.commands.common import add_scenario, load

NAME = "validate"
HELP = ("check a scenario file or bundled name with its --set overrides and its laws, warn "
        "about numerics, and print every resolved value as TOML (exit 2 naming the key "
        "when something is wrong)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)


def run(args: argparse.Namespace) -> int:
    scn = load(args)
    print(to_toml(scn), end="")
    return EXIT_OK
