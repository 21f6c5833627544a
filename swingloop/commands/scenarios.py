"""`swingloop scenarios`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse

from swingloop.bus.cli import EXIT_OK

NAME = "scenarios"
HELP = "list the bundled scenarios"


def add_arguments(sp: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    from swingloop.scenario import BUNDLED, available, resolve

    for name in available():
        print(f"{name:20s} {resolve(name).description}")
    print(f"(bundled with the package, in {BUNDLED}; `swingloop validate NAME` prints one "
          "resolved)")
    return EXIT_OK
