"""`swingloop modes`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse

from bus.cli import EXIT_OK
from swingloop.commands.common import (
    add_scenario,
    load,
)

NAME = "modes"
HELP = "eigenvalues of the linearised pre-fault system"


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)


def run(args: argparse.Namespace) -> int:
    from plant_node.model import small_signal

    scn = load(args)
    modes, em, name = small_signal(scn)
    for m in modes:
        tag = f"  <- {name}" if m.eigenvalue == em.eigenvalue else ""
        re = round(m.eigenvalue.real, 4) + 0.0  # no "-0.0000" from a zero's last bits
        print(f"lambda = {re:+.4f} {m.eigenvalue.imag:+.4f}j  "
              f"f = {m.freq_hz:.4f} Hz  zeta = {round(m.damping_ratio, 4) + 0.0:.4f}{tag}")
    return EXIT_OK
