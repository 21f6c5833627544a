"""`swingloop equivalent`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse

from bus.cli import EXIT_OK, EXIT_USAGE, err
from swingloop.commands.common import add_scenario, load

NAME = "equivalent"
HELP = ("a PSS/E case's two-machine equivalent seen from the device bus, fitted along the "
        "scenario's uncontrolled fault (swingloop/equivalent.py): the [machine] and [network] "
        "tables the controllers read, and how well they rebuild the angle")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)


def _line(name: str, f) -> str:
    return (f"  {name}: X_A = {f.X_A:.3f} pu, X_B = {f.X_B:.3f} pu: angle error "
            f"{f.angle_rms_deg:.2f} deg RMS after an offset of {f.offset_deg:.1f} deg, rate "
            f"error {100 * f.rate_rms_share:.1f} % of the swing's ({f.samples} samples)")


def run(args: argparse.Namespace) -> int:
    from swingloop.equivalent import error, fit, tables

    scn = load(args)
    if scn.plant.model != "psse":
        err("swingloop equivalent", f"plant.model = {scn.plant.model!r}: the fit is for "
            "PSS/E cases (plant.model = \"psse\")")
        return EXIT_USAGE
    f = fit(scn)
    mine = error(scn, scn.machine.xd_prime + scn.network.X_t + scn.network.x_A,
                 scn.network.x_B)
    print(f"{scn.name}: the two-machine equivalent at bus {scn.plant_table('facts')['bus']}, "
          f"fitted after the fault clears (angle between the sides' inertia centres)")
    print(_line("fitted", f))
    print(_line("the scenario's tables", mine))
    print("\n# the fitted tables, for the scenario file")
    for sec, kv in tables(scn, f.X_A, f.X_B).items():
        print(f"[{sec}]")
        for k, v in kv.items():
            print(f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"')
        print()
    return EXIT_OK
