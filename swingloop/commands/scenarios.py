"""`swingloop scenarios`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse

from bus.cli import EXIT_OK

NAME = "scenarios"
HELP = "list the bundled scenarios"


def add_arguments(sp: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    from swingloop.scenario import SCENARIO_DIR, available, resolve

    for name in available():
        print(f"{name:20s} {resolve(name).description}")
    print(f"(in {SCENARIO_DIR})")
    return EXIT_OK
