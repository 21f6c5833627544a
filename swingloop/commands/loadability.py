"""`swingloop loadability`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swingloop.bus.cli import EXIT_OK
from swingloop.commands.common import (
    add_control,
    add_scenario,
    add_study,
    controllers_arg,
    load,
    progress,
)

NAME = "loadability"
HELP = ("CCT versus pre-fault transfer P0 and the largest P0 whose CCT reaches the target "
        "(0.2 s)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--plot", help="write CCT versus P0 to this PNG")
    sp.add_argument("--controllers", default="none,smes,sssc",
                    help="comma-separated controllers to compare (default none,smes,sssc)")
    add_study(sp)
    add_control(sp)


def run(args: argparse.Namespace) -> int:
    from swingloop.studies import loadability

    scn = load(args)
    ctrls = controllers_arg(args.controllers)
    with progress(0, "CCT vs P0", not args.no_progress) as bar:
        res = loadability(scn, controllers=ctrls, jobs=args.jobs, progress=bar)
    if args.plot:
        from swingloop.plots import xy_curves

        xy_curves(Path(args.plot), [(c, v.p0, v.cct_s) for c, v in res.curves.items()],
                  title="CCT versus pre-fault transfer", xlabel="P0 (pu)",
                  ylabel="CCT (s)", hline=res.cct_target_s)
    if args.json:
        print(json.dumps(res.to_dict()))
        return EXIT_OK
    for c, v in res.curves.items():
        print(f"{c}:  " + "  ".join(f"{p:.3f}:{t:.4f}" for p, t in zip(v.p0, v.cct_s,
                                                                      strict=True)))
    print(f"largest P0 with CCT >= {res.cct_target_s} s:")
    imp = res.improvement_pct
    for c, v in res.curves.items():
        extra = f"  ({imp[c]:+.1f} % vs none)" if c in imp else ""
        print(f"  {c:5s} {v.max_p0:.4f} pu{extra}")
    return EXIT_OK
