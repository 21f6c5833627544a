"""`swingloop delay-sweep`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from swingloop.bus.cli import EXIT_OK
from swingloop.bus.errors import ParameterError
from swingloop.commands.common import (
    add_control,
    add_scenario,
    add_study,
    controllers_arg,
    load,
    progress,
)

NAME = "delay-sweep"
HELP = ("CCT versus loop delay for each controller, and the largest delay that survives the "
        "paper's controlled CCT (0.373 s SMES, 0.330 s SSSC)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)
    sp.add_argument("--controllers", default="smes,sssc", help="default smes,sssc")
    sp.add_argument("--delays", default="0:0.2:0.02", help="START:STOP:STEP in s, or a,b,c "
                    "(default 0:0.2:0.02)")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--plot", help="write CCT versus delay to this PNG")
    add_study(sp)
    add_control(sp)


def run(args: argparse.Namespace) -> int:
    from swingloop.delay import delay_sweep

    scn = load(args)
    ctrls = tuple(c for c in controllers_arg(args.controllers) if c != "none")
    delays = floats_arg(args.delays)
    if any(not math.isfinite(d) or d < 0 for d in delays):
        raise ParameterError(f"--delays {args.delays!r}: delays must be finite and >= 0")
    with progress(0, "delay sweep", not args.no_progress) as bar:
        res = delay_sweep(scn, controllers=ctrls, delays=delays, jobs=args.jobs, progress=bar)
    if args.plot:
        from swingloop.plots import xy_curves

        xy_curves(Path(args.plot), [(c, np.array(v.delays_s) * 1e3, v.cct_s)
                                    for c, v in res.curves.items()],
                  title="CCT versus loop delay", xlabel="loop delay (ms)", ylabel="CCT (s)")
    if args.json:
        print(json.dumps(res.to_dict()))
        return EXIT_OK
    for c, v in res.curves.items():
        print(f"{c}: CCT (s) at delay (ms): " + "  ".join(
            f"{d * 1e3:g}:{t:.4f}" for d, t in zip(v.delays_s, v.cct_s, strict=True)))
        lim = (f">= {v.max_delay_s * 1e3:g} ms (every delay swept survives)" if v.all_survive
               else f"{v.max_delay_s * 1e3:g} ms")
        print(f"  largest delay surviving a fault cleared at {v.clear_ref_s} s: {lim}")
    return EXIT_OK

def floats_arg(text: str) -> list[float]:
    """'0:0.2:0.02' (start:stop:step, stop included) or '0,0.01,0.028'."""
    try:
        if ":" in text:
            a, b, c = (float(x) for x in text.split(":"))
            return [float(v) for v in np.arange(a, b + 0.5 * c, c)]
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise ParameterError(f"--delays {text!r}: expected START:STOP:STEP or a,b,c") from None
