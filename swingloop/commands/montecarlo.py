"""`swingloop montecarlo`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swingloop.bus.cli import EXIT_OK
from swingloop.bus.errors import ParameterError
from swingloop.commands.common import add_control, add_scenario, add_study, load, progress

NAME = "montecarlo"
HELP = ("probability of stability over random seeds and parameters, with a Wilson 95 % "
        "interval per clearing time; results stored as they come (a killed campaign resumes)")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)
    sp.add_argument("--runs", type=int, required=True, help="runs in the campaign")
    sp.add_argument("--vary", action="append", metavar="KEY=LO:HI",
                    help="a parameter drawn uniformly per run, e.g. link.delay=0.01:0.05 "
                         "(repeatable); every run also draws its channel and PMU seeds")
    sp.add_argument("--clears", metavar="T[,T...]",
                    help="clearing times in s, one trajectory per run each (default: the "
                         "scenario's fault.clear)")
    sp.add_argument("--root-seed", type=int, default=0,
                    help="run i uses SeedSequence(ROOT_SEED).spawn(N)[i] (default 0)")
    sp.add_argument("--out", default="montecarlo", help="folder for campaign.sqlite, "
                    "montecarlo.png and montecarlo.json (default ./montecarlo)")
    sp.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_study(sp)
    add_control(sp)


def run(args: argparse.Namespace) -> int:
    from swingloop.montecarlo import campaign, parse_vary
    from swingloop.plots import probability_plot

    scn = load(args)
    varies = [parse_vary(v) for v in args.vary or []]
    try:
        clears = ([float(x) for x in args.clears.split(",")] if args.clears
                  else [scn.fault.clear])
    except ValueError:
        raise ParameterError(f"--clears {args.clears!r}: expected numbers a,b,c") from None
    out = Path(args.out)
    with progress(0, f"montecarlo ({args.runs} runs)", not args.no_progress) as bar:
        summary = campaign(scn, runs=args.runs, varies=varies, clears=clears, root=args.root_seed,
                           store_path=out / "campaign.sqlite", jobs=args.jobs, progress=bar,
                           scheduler=args.scheduler)
    text = json.dumps(summary, sort_keys=True, indent=1) + "\n"
    (out / "montecarlo.json").write_text(text, encoding="utf-8")
    probability_plot(out / "montecarlo.png", summary, title=f"{scn.name}: P(stable)")
    if args.json:
        print(text, end="")
        return EXIT_OK
    vary = ", ".join(f"{v.key} in [{v.lo:g}, {v.hi:g}]" for v in varies) or "seeds only"
    print(f"{scn.name}: {summary['runs']} runs ({vary}; {summary['resumed_from_store']} "
          f"already in {out / 'campaign.sqlite'})")
    for p in summary["by_clearing_time"]:
        lo, hi = p["wilson95"]
        bad = f", {p['non_finite']} non-finite" if p["non_finite"] else ""
        print(f"  t_cl = {p['t_cl']:g} s: {p['stable']} of {p['runs']} stable, P = "
              f"{p['p_stable']:.3f} (Wilson 95 %: {lo:.3f} - {hi:.3f}){bad}")
    print(f"wrote {out / 'montecarlo.json'} and {out / 'montecarlo.png'}")
    return EXIT_OK
