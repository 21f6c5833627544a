"""`swingloop equivalent`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
from pathlib import Path

from swingloop.blocks import replace_block
from swingloop.bus.cli import EXIT_OK, EXIT_USAGE, err
from swingloop.commands.common import add_scenario, load

NAME = "equivalent"
HELP = ("a PSS/E case's two-machine equivalent seen from the device bus, fitted along the "
        "scenario's uncontrolled fault (swingloop/equivalent.py): the [machine] and [network] "
        "tables the controllers read, and how well they rebuild the angle")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp, default="twoarea_smes")
    sp.add_argument("--bundled", action="store_true",
                    help="instead: fit every bundled scenario with a device bus and print "
                         "the table of how well the fitted and the scenario's own tables "
                         "rebuild the angle")
    sp.add_argument("--write", action="store_true",
                    help="with --bundled: write the table into docs/NETWORKS.md (its "
                         "'equivalents' block)")


def _line(name: str, f) -> str:
    return f"  {name}: {f.summary()}"


def run(args: argparse.Namespace) -> int:
    from swingloop.equivalent import bundled, error, fit, fits_table, tables

    if args.bundled:
        text = fits_table(bundled())
        print(text)
        if args.write:
            replace_block(Path(__file__).resolve().parents[2] / "docs" / "NETWORKS.md",
                          "equivalents", text)
        return EXIT_OK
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
