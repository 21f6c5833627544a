"""The one loop engine against the loops it replaced: paired runs, A and B in turn.

Absolute bus figures on this shared 2-core VM drift by tens of percent from hour to hour, so
the comparison is paired: the same command from this checkout (A) and from a checkout of the
baseline commit (B), alternated, and the ratio of medians reported.

Run:  git worktree add /tmp/base d80782f && python -m bench.engine --baseline /tmp/base
      (writes the `engine` section of BENCHMARKS.md; about 5 minutes)
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import ROOT, write_section

CASES = {
    "lockstep, SMES (paper_smes, 5.5 s)": (["paper_smes", "--clock", "lockstep"], "steps_per_s"),
    "lockstep, SMES + SSSC (both, 5.5 s)": (["both", "--clock", "lockstep"], "steps_per_s"),
    "realtime 1 kHz, SMES + SSSC, round trip p50 (ms)": (
        ["both", "--set", "sim.duration=5.0", "--set", "link.delay=0.0"], "rtt_p50"),
    "realtime 1 kHz, SMES + SSSC, round trip p99 (ms)": (
        ["both", "--set", "sim.duration=5.0", "--set", "link.delay=0.0"], "rtt_p99"),
}


def _launch(root: Path, args: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([sys.executable, "-m", "swingloop.cli", "launch", *args, "--runs-dir", d,
                        "--no-record"], cwd=root, env={**os.environ, "PYTHONPATH": str(root)},
                       capture_output=True, timeout=300, check=True)
        p = json.loads(Path(glob.glob(f"{d}/*/plant.json")[0]).read_text())
    rtt = p["rtt_ms"].values()
    return {"steps_per_s": p["steps_per_s"],
            "rtt_p50": statistics.mean(v["p50"] for v in rtt) if rtt else 0.0,
            "rtt_p99": statistics.mean(v["p99"] for v in rtt) if rtt else 0.0}


def _cct_wall(root: Path, scenario: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "swingloop.cli", "cct", scenario, "--json"], cwd=root,
                   env={**os.environ, "PYTHONPATH": str(root)}, capture_output=True,
                   timeout=300, check=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.engine")
    ap.add_argument("--baseline", required=True, type=Path, help="checkout of the baseline")
    ap.add_argument("--pairs", type=int, default=5)
    args = ap.parse_args()
    rows = []
    runs: dict[str, tuple[list[float], list[float]]] = {}
    for _ in range(args.pairs):  # A B A B ...: both sides see the same drift
        for argv in {tuple(a) for a, _ in CASES.values()}:
            a, b = _launch(ROOT, list(argv)), _launch(args.baseline, list(argv))
            for name, (cargv, key) in CASES.items():
                if tuple(cargv) == argv:
                    runs.setdefault(name, ([], []))
                    runs[name][0].append(a[key])
                    runs[name][1].append(b[key])
        for sc in ("uncontrolled", "paper_smes", "paper_sssc"):
            name = f"in-process CCT search, {sc} (whole process, s)"
            runs.setdefault(name, ([], []))
            runs[name][0].append(_cct_wall(ROOT, sc))
            runs[name][1].append(_cct_wall(args.baseline, sc))
    for name, (a, b) in runs.items():
        ma, mb = statistics.median(a), statistics.median(b)
        rows.append(f"| {name} | {ma:.3f} | {mb:.3f} | {ma / mb:.2f} | "
                    f"{min(a):.3f}-{max(a):.3f} | {min(b):.3f}-{max(b):.3f} |")
    body = ["## The loop engine against the loops it replaced (issue 9)", "",
            f"A = this checkout, B = the baseline ({args.baseline}); {args.pairs} pairs, run "
            "in turn; medians and the ratio A/B of medians. Steps/s: higher is better; "
            "round trips and wall times: lower is better.", "",
            "| measure | A (median) | B (median) | A/B | A range | B range |",
            "|---|---|---|---|---|---|", *rows]
    text = "\n".join(body)
    print(text)
    write_section("engine", text, f"python -m bench.engine --baseline {args.baseline}")


if __name__ == "__main__":
    main()
