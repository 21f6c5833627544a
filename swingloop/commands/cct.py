"""`swingloop cct`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import json
import time

from swingloop.bus.cli import EXIT_OK
from swingloop.commands.common import (
    add_control,
    add_scenario,
    load,
)

NAME = "cct"
HELP = "critical clearing time by bisection on the fault duration"


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--window", type=float, help="seconds after the fault (default 5)")
    sp.add_argument("--tol", type=float, help="resolution in s (default 1e-4)")
    add_control(sp)


def run(args: argparse.Namespace) -> int:
    from plant_node.model import describe
    from swingloop.studies import find_cct

    scn = load(args)
    t0 = time.perf_counter()
    r = find_cct(scn, window=args.window, tol=args.tol)
    wall = time.perf_counter() - t0
    c, lk = scn.control, scn.link
    if args.json:
        print(json.dumps({**r.to_dict(), "scenario": scn.name, "controller": c.devices,
                          "estimator": c.estimator, "delay_s": lk.delay, "jitter_s": lk.jitter,
                          "drop": lk.drop, "seed": lk.seed, "wall_s": wall}))
    else:
        bound = "" if r.bounded else f" (stable even at t_max = {r.cct_s} s: CCT is larger)"
        ctl = "no control" if not c.device_list else (
            f"controller {c.devices}, estimator {c.estimator}, delay {lk.delay * 1e3:g} ms")
        print(f"CCT = {r.cct_s:.4f} s{bound}  [scenario {scn.name}, {ctl}, "
              f"{describe(scn).operating_point}, "
              f"window {r.window_s} s, step {r.step_s * 1e3:g} ms, resolution "
              f"{r.tol_s * 1e3:g} ms, {r.evaluations} runs, {wall:.2f} s]")
        print(f"definition: {r.definition}")
    return EXIT_OK
