"""`swingloop modes`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse

from swingloop.bus.cli import EXIT_OK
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
    print(f"{scn.name}: {len(modes)} oscillatory modes at the pre-fault equilibrium, no "
          "device acting")
    print("  frequency (Hz)  damping ratio  eigenvalue (1/s)")
    for m in modes:
        tag = f"  <- {name}" if m.eigenvalue == em.eigenvalue else ""
        re = round(m.eigenvalue.real, 5) + 0.0  # no "-0.00000" from a zero's last bits
        print(f"  {m.freq_hz:14.4f}  {round(m.damping_ratio, 5) + 0.0:13.5f}  {re:+.5f} "
              f"{m.eigenvalue.imag:+.5f}j{tag}")
    return EXIT_OK
