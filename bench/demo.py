"""How often `swingloop demo` gives the same verdict: N runs, quiet or beside CPU-bound load.

    python -m bench.demo [--runs 20] [--no-rt] [--load 2] [--write]

Runs the real command (``swingloop demo --out DIR [--no-rt]``) ``--runs`` times, optionally
beside ``--load`` busy loops (bench/load.py, stopped by their pids at the end), and tabulates
each run's verdict, first-swing peak, overruns, worst lateness, watchdog trips and the
timing verdict from the plant's summary.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

from bench.load import start_load, stop_load


def one_demo(rt: bool) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="swingloop-demo-") as d:
        cmd = [sys.executable, "-m", "swingloop.cli", "demo", "--out", d] + (
            [] if rt else ["--no-rt"])
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        (plant,) = Path(d).glob("*/plant.json")
        p = json.loads(plant.read_text())
    tm = p.get("timing") or {}
    return {"exit": r.returncode, "verdict": (p.get("verdict") or "?").split(" ")[0],
            "peak_deg": p.get("first_swing_peak_deg"),
            "overrun_pct": 100 * p.get("overrun_rate", 0.0), "worst_ms": p.get("max_late_ms"),
            "watchdog": sum((p.get("watchdog") or {}).values()),
            "trustworthy": tm.get("trustworthy")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--no-rt", dest="rt", action="store_false",
                    help="the demo without its realtime settings")
    ap.add_argument("--load", type=int, default=0, help="busy loops beside the runs")
    ap.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    a = ap.parse_args(argv)
    loops = start_load(a.load, 60.0 * a.runs) if a.load else []
    rows = []
    try:
        for _ in range(a.runs):
            rows.append(one_demo(a.rt))
            print(json.dumps(rows[-1]), flush=True)
    finally:
        stop_load(loops)
    verdicts = Counter(r["verdict"] for r in rows)
    ovr = sorted(r["overrun_pct"] for r in rows)
    peaks = [r["peak_deg"] for r in rows if r["peak_deg"] is not None]
    summary = (f"{a.runs} runs, {'realtime settings' if a.rt else '--no-rt'}, "
               f"{a.load} busy loops beside: verdicts {dict(verdicts)}; first-swing peak "
               f"{min(peaks):.2f}-{max(peaks):.2f} deg; overruns median {ovr[len(ovr) // 2]:.2f} "
               f"%, worst {ovr[-1]:.2f} %; timing trustworthy in "
               f"{sum(bool(r['trustworthy']) for r in rows)} of {a.runs}; watchdog trips "
               f"{sum(r['watchdog'] for r in rows)}")
    print(summary)
    if a.write:
        from bench.common import write_section

        name = f"demo-{'rt' if a.rt else 'nort'}-load{a.load}"
        write_section(name, summary, f"python -m bench.demo --runs {a.runs}"
                      f"{'' if a.rt else ' --no-rt'} --load {a.load} --write")
    return 0 if len(verdicts) == 1 else 1


if __name__ == "__main__":
    raise SystemExit(main())
