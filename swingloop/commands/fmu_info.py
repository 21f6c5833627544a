"""`swingloop fmu-info PATH.fmu`: an FMU's variables and the `[law.fmu]` table that puts it in
the loop (controller_node.fmu)."""

from __future__ import annotations

import argparse
import json

from controller_node.law import from_factory
from swingloop.bus.cli import EXIT_OK
from swingloop.bus.devices import DEVICES

NAME = "fmu-info"
HELP = ("an FMU's variables (name, causality, type, start, unit) and the [law.fmu] table and "
        "[control] line a scenario needs to run it as a controller")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("fmu", metavar="PATH.fmu", help="an FMI 2.0 or 3.0 co-simulation FMU")
    sp.add_argument("--device", choices=tuple(DEVICES), default="smes",
                    help="the device it would drive (default smes)")
    sp.add_argument("--json", action="store_true", help="print JSON instead")


def run(args: argparse.Namespace) -> int:
    law = from_factory(f"fmu:{args.fmu}", "fmu-info")  # FMPy is imported only now
    version, ident, variables = law.VERSION, law.IDENTIFIER, law.VARIABLES
    frame_values = law.FRAME_VALUES
    fields = DEVICES[args.device].field_names
    inputs = [v for v in variables if v.causality == "input"]
    outputs = [v for v in variables if v.causality == "output"]
    params = [v for v in variables if v.causality == "parameter"]
    guess_in = ", ".join(f"{v.name} = {v.name if v.name in frame_values else 'P_A'}"
                         for v in inputs)
    guess_out = ", ".join(f"{f} = {o.name}" for f, o in zip(fields, outputs, strict=False))
    short = (f"  # too few outputs: the {args.device} needs {', '.join(fields)}"
             if len(outputs) < len(fields) else "")
    starts = ", ".join(f"{v.name} = {v.start}" for v in params if v.start is not None)
    table = (f'[control]\n{args.device} = "fmu:{args.fmu}"\n\n[law.fmu]\n'
             f'inputs = "{guess_in}"\noutputs = "{guess_out}"{short}\n'
             f'parameters = "{starts}"')
    if args.json:
        print(json.dumps({"fmi_version": version, "model_identifier": ident,
                          "variables": [v.__dict__ for v in variables],
                          "frame_values": list(frame_values), "scenario": table}, indent=2))
        return EXIT_OK
    print(f"{args.fmu}: FMI {version} co-simulation, model identifier {ident}")
    print(f"{'name':16s} {'causality':12s} {'variability':12s} {'type':8s} {'start':>10s} unit")
    for v in variables:
        print(f"{v.name:16s} {v.causality:12s} {v.variability or '':12s} {v.type:8s} "
              f"{v.start or '':>10s} {v.unit or ''}")
    print(f"\nframe values an input may be fed: {', '.join(frame_values)}")
    print(f"the {args.device}'s fields an output must give: {', '.join(fields)}")
    print("\na scenario that runs it (check the inputs' sources; parameters are the start "
          f"values):\n\n{table}")
    return EXIT_OK

