"""Realtime and lockstep over the bus, quiet and beside CPU-bound load, with and without
the realtime settings: the table of BENCHMARKS.md's "Real time under load" section.

    python -m bench.realtime [--runs 3] [--duration 5] [--write]

Each cell: ``--runs`` launches of the ``both`` scenario (SMES and SSSC controllers and the
recorder, 1 kHz), one after another; the figures are medians over the runs of each run's
round trip p50 and p99 (both devices pooled), overrun fraction and worst lateness, and the
lockstep steps/s. "loaded" is two busy loops (bench/load.py) beside the runs.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path
from typing import Any

from bench.load import start_load, stop_load

CONDITIONS = (("quiet", 0, False), ("quiet", 0, True), ("loaded", 2, False),
              ("loaded", 2, True))


def one(clock: str, rt: bool, duration: float, runs_dir: Path,
        record: bool = True) -> dict[str, Any]:
    from swingloop.bus.rt import RT_SETTINGS
    from swingloop.launch import launch
    from swingloop.scenario import resolve

    scn = resolve("both").replace(sim__duration=duration)
    if rt:
        scn = scn.replace(**RT_SETTINGS)
    res = launch(scn, clock=clock, runs_dir=runs_dir, record=record, log=lambda m: None)
    p = res.summaries["plant"] or {}
    rtt = [v for v in (p.get("rtt_ms") or {}).values() if v.get("n")]
    return {"ok": res.ok, "p50": statistics.median(v["p50"] for v in rtt) if rtt else None,
            "p99": max(v["p99"] for v in rtt) if rtt else None,
            "overrun_pct": 100 * p.get("overrun_rate", 0.0), "worst_ms": p.get("max_late_ms"),
            "steps_per_s": p.get("steps_per_s"), "watchdog": sum((p.get("watchdog") or
                                                                 {}).values())}


def cell(clock: str, rt: bool, runs: int, duration: float, runs_dir: Path,
         record: bool = True) -> dict[str, float]:
    rs = [one(clock, rt, duration, runs_dir, record) for _ in range(runs)]

    def med(k: str) -> float:
        xs = [r[k] for r in rs if r[k] is not None]
        return statistics.median(xs) if xs else float("nan")

    return {k: med(k) for k in ("p50", "p99", "overrun_pct", "worst_ms", "steps_per_s")} | {
        "watchdog": sum(r["watchdog"] for r in rs), "failed": sum(not r["ok"] for r in rs)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--runs-dir", default="runs/bench-realtime")
    ap.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    a = ap.parse_args(argv)
    runs_dir = Path(a.runs_dir)
    lines = ["| machine | settings | round trip p50 | p99 | overruns | worst late | watchdog "
             "trips | lockstep steps/s (with recorder / without) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, load, rt in CONDITIONS:
        loops = start_load(load, 1800.0) if load else []
        try:
            r = cell("realtime", rt, a.runs, a.duration, runs_dir)
            ls = cell("lockstep", rt, a.runs, a.duration, runs_dir)
            ls_nr = cell("lockstep", rt, a.runs, a.duration, runs_dir, record=False)
        finally:
            stop_load(loops)
        row = (f"| {name} | {'--rt' if rt else 'default'} | {r['p50']:.2f} ms | "
               f"{r['p99']:.2f} ms | {r['overrun_pct']:.2f} % | {r['worst_ms']:.1f} ms | "
               f"{r['watchdog']} | {ls['steps_per_s']:,.0f} / {ls_nr['steps_per_s']:,.0f} |")
        print(row, flush=True)
        lines.append(row)
    body = ("Both controllers (SMES, SSSC, 10 ms link delay) and the recorder, 1 kHz, "
            f"{a.duration:g} s runs; medians over {a.runs} runs per cell (round trip p99: the "
            "worse device). Loaded: two busy loops beside the runs.\n\n" + "\n".join(lines))
    print(body)
    if a.write:
        from bench.common import write_section

        write_section("realtime-load", body, f"python -m bench.realtime --runs {a.runs} "
                      f"--duration {a.duration:g} --write")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
