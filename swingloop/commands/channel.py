"""`swingloop channel`: its arguments and its run (the help text is HELP)."""

from __future__ import annotations

import argparse
import json

from swingloop.bus.cli import EXIT_OK
from swingloop.commands.common import add_control, add_scenario, load

NAME = "channel"
HELP = ("each device's channel in both directions: the model, its mean delay, loss rate and "
        "mean loss burst (closed forms), and the equivalent `tc netem` line")


def add_arguments(sp: argparse.ArgumentParser) -> None:
    add_scenario(sp)
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    add_control(sp)


def describe(scn, device: str, direction: str) -> dict:
    from swingloop.bus.channel import ge_chain, is_ideal, netem_line

    p = scn.channel(device, direction)
    chain = ge_chain(p)
    base = type(p)()
    changed = {k: v for k, v in p.to_dict().items() if v != getattr(base, k)}
    out = {"device": device, "direction": direction, "ideal": is_ideal(p), "keys": changed}
    if p.trace:
        out["mean_delay_s"] = None
    else:
        j, k = p.jitter, p.shape
        mean_j = {"uniform": j / 2, "normal": 0.0, "exponential": j, "gamma": j * k,
                  "pareto": j / (k - 1) if k > 1 else float("inf")}[p.jitter_dist]
        out["mean_delay_s"] = p.delay + mean_j + p.slot / 2
    out["loss_rate"] = chain.loss_rate if chain else p.drop
    out["mean_loss_burst"] = chain.mean_burst if chain else (1 / (1 - p.drop) if p.drop
                                                             else 0.0)
    line, notes = netem_line(p)
    out["netem"], out["netem_notes"] = line, notes
    return out


def run(args: argparse.Namespace) -> int:
    scn = load(args)
    devices = scn.control.device_list
    rows = [describe(scn, d, way) for d in devices for way in ("up", "down")]
    if args.json:
        print(json.dumps({"scenario": scn.name, "rate_fps": 1 / scn.sim.control_period,
                          "channels": rows}))
        return EXIT_OK
    print(f"{scn.name}: frames every {scn.sim.control_period * 1e3:g} ms "
          f"({1 / scn.sim.control_period:g} frames/s)"
          + ("" if not scn.pmu.noisy else f", PMU noise |e| {scn.pmu.mag_noise:g}, "
             f"phase {scn.pmu.phase_noise:g} rad"))
    if not rows:
        print("  no device in the loop (--controller smes|sssc|both)")
    for r in rows:
        way = "plant -> controller" if r["direction"] == "up" else "controller -> plant"
        head = f"  {r['device']} {r['direction']:4s} ({way}): "
        if r["ideal"]:
            print(head + "ideal")
            continue
        md = r["mean_delay_s"]
        print(head + ", ".join(f"{k}={v!r}" for k, v in r["keys"].items()))
        print(f"      mean delay {'trace' if md is None else f'{md * 1e3:.3g} ms'}, loss rate "
              f"{r['loss_rate'] * 100:.3g} %, mean loss burst {r['mean_loss_burst']:.3g}")
        print(f"      netem: {r['netem']}")
        for n in r["netem_notes"]:
            print(f"        ({n})")
    return EXIT_OK
