"""`swingloop laws`: the registered control laws, the devices they drive, their parameters."""

from __future__ import annotations

import argparse

from controller_node.law import ENTRY_POINT_GROUP, load, params_group, registered
from swingloop.bus.cli import EXIT_OK
from swingloop.bus.devices import NAMES

NAME = "laws"
HELP = ("the registered control laws (entry point group swingloop.controllers): which "
        "devices each drives, its parameter table, where it lives")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    for name, spec in sorted(registered().items()):
        cls = load(name)
        doc = (cls.__doc__ or "").strip().splitlines()
        devices = ", ".join(getattr(cls, "DEVICES", None) or NAMES)
        group = params_group(cls)
        table = f"[{group.SECTION}]" if group is not None else "no parameters"
        print(f"{name:10s} drives {devices:12s} {table:16s} {spec}")
        if doc:
            print(f"{'':10s} {doc[0]}")
    print(f"(entry point group {ENTRY_POINT_GROUP}; or name a class as package.module:Class)")
    return EXIT_OK
