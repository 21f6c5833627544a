"""`swingloop margin`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swingloop.bus.cli import EXIT_FAIL, EXIT_OK
from swingloop.bus.errors import ParameterError
from swingloop.commands.common import add_control, add_scenario, add_study, load, progress

NAME = "margin"
HELP = ("the stability frontier over two impairments at once (e.g. delay x burst length, "
        "delay x reporting rate) at one clearing time: a PNG and a JSON certificate that "
        "`--rerun` reproduces byte for byte")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)
    sp.add_argument("--x", default="link.delay=0:0.06:7", metavar="KEY=LO:HI:N",
                    help="first dimension: SECTION.KEY=LO:HI:N (N points) or KEY=a,b,c "
                         "(default link.delay=0:0.06:7)")
    sp.add_argument("--y", default="uplink.burst=1:5:3", metavar="KEY=LO:HI:N",
                    help="second dimension (default uplink.burst=1:5:3; give it a loss: "
                         "--set uplink.loss='\"burst\"' --set uplink.drop=0.05)")
    sp.add_argument("--clear", type=float,
                    help="clearing time t_cl in s (default: the scenario's fault.clear)")
    sp.add_argument("--seeds", type=int, default=1,
                    help="seeds per cell (link, uplink and pmu seed = 0..N-1; default 1)")
    sp.add_argument("--out", default="margin", help="directory for margin.json and "
                    "margin.png (default ./margin)")
    sp.add_argument("--rerun", metavar="CERT",
                    help="recompute a certificate and compare byte for byte (exit 1 if "
                         "anything differs); every other option is ignored")
    sp.add_argument("--json", action="store_true", help="print the certificate")
    add_study(sp)
    add_control(sp)


def run(args: argparse.Namespace) -> int:
    from swingloop.margin import dumps, margin, parse_axis, rerun_args

    if args.rerun:
        path = Path(args.rerun)
        old = path.read_text(encoding="utf-8")
        try:
            cert = json.loads(old)
        except json.JSONDecodeError as e:
            raise ParameterError(f"--rerun {path}: not JSON ({e})") from None
        scn, x, y, clear, seeds = rerun_args(cert)
    else:
        scn = load(args)
        x, y = parse_axis(args.x), parse_axis(args.y)
        clear = scn.fault.clear if args.clear is None else args.clear
        seeds = args.seeds
        if seeds < 1:
            raise ParameterError(f"--seeds {seeds}: need at least 1")
    n = len(x.values) * len(y.values) * seeds
    with progress(0, f"margin ({n} runs)", not args.no_progress) as bar:
        cert = margin(scn, x, y, clear=clear, seeds=seeds, jobs=args.jobs, progress=bar,
                      scheduler=args.scheduler)
    text = dumps(cert)
    if args.rerun:
        same = text == old
        print(f"{path}: {'identical' if same else 'DIFFERENT'} on rerun "
              f"({len(text.encode())} bytes)")
        return EXIT_OK if same else EXIT_FAIL
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "margin.json").write_text(text, encoding="utf-8")
    from swingloop.plots import frontier_map

    frontier_map(out / "margin.png", cert, title=f"{scn.name}: stable at t_cl = {clear:g} s")
    if args.json:
        print(text, end="")
        return EXIT_OK
    print(f"{scn.name}: stability frontier at t_cl = {clear:g} s ({n} closed-loop runs, "
          f"laws {cert['laws'] or 'none'})")
    for f in cert["frontier"]:
        xm = "nothing stable" if f["x_max"] is None else f"{x.key} <= {f['x_max']:g}"
        print(f"  {y.key} = {f['y']:g}: {xm}")
    if cert["non_monotone_rows"]:
        print(f"  note: rows {cert['non_monotone_rows']} have stable cells beyond a failing "
              "one")
    print(f"wrote {out / 'margin.json'} and {out / 'margin.png'} (rerun: swingloop margin "
          f"--rerun {out / 'margin.json'})")
    return EXIT_OK
