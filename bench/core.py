"""The compiled core against the previous implementation: the goals of the compiled-core
issue, each measured here and in a checkout of the baseline commit, in turn, in fresh
processes (warm compile cache on this side: ``swingloop prepare`` first).

Run:  git worktree add /tmp/base 65c928c && swingloop prepare && \\
      python -m bench.core --baseline /tmp/base [--heavy]
      (writes the `core` section of BENCHMARKS.md; about 10 minutes, 25 with --heavy)

In-process figures are the median of repeats after one warm-up call, through
``swingloop.api`` (the same calls on both sides); whole-process figures are wall times of
the CLI as a user runs it. ``--heavy`` adds the README's 10,000-run campaign and
``swingloop reproduce`` (minutes each on the baseline).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import ROOT, write_section

IN_PROCESS = r'''
import json, statistics, sys, time
import swingloop.api as sl

def t(fn, n):
    fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter(); fn(); ts.append(time.perf_counter() - t0)
    return statistics.median(ts)

unc, smes, ta = (sl.scenario(n) for n in ("uncontrolled", "paper_smes", "twoarea_smes"))
lanes = [smes.replace(link__jitter=0.005, link__drop=0.05, uplink__drop=0.02,
                      link__seed=100 + i, uplink__seed=200 + i) for i in range(1024)]
out = {
    "uncontrolled 5 s trajectory (ms)": 1e3 * t(lambda: sl.simulate(unc), 7),
    "uncontrolled CCT search (ms)": 1e3 * t(lambda: sl.cct(unc), 5),
    "paper_smes 5.5 s trajectory (ms)": 1e3 * t(lambda: sl.simulate(smes), 5),
    "paper_smes CCT search (s)": t(lambda: sl.cct(smes), 2),
    "1,024 paper_smes lanes, jitter and loss (s)": t(lambda: sl.lanes(lanes, clears=0.3), 1),
    "two-area 5 s trajectory (ms)": 1e3 * t(lambda: sl.simulate(ta, duration=5.0), 3),
    "two-area CCT search (s)": t(lambda: sl.cct(ta), 1),
}
print(json.dumps(out))
'''

TICK = r'''
import json, time
from swingloop.scenario import resolve
from plant_node.loop import PlantLoop
from controller_node.runner import Runner

def per_tick(name, n=5000):
    loop = PlantLoop(resolve(name).replace(fault__enabled=False))
    for _ in range(200):
        loop.observe(); loop.apply_due(loop.t); loop.step()
    t0 = time.perf_counter()
    for _ in range(n):
        loop.observe(); loop.apply_due(loop.t); loop.step()
    return (time.perf_counter() - t0) / n

def answer(name, n=3000):
    scn = resolve(name)
    loop = PlantLoop(scn)
    frames = []
    for _ in range(n):
        tick = loop.observe(); frames.append(tick.frame); loop.step()
    r = Runner(scn, "smes")
    for f in frames[:100]:
        r.answer(f)
    r = Runner(scn, "smes")
    t0 = time.perf_counter()
    for f in frames:
        r.answer(f)
    return (time.perf_counter() - t0) / n

print(json.dumps({
    "single-machine plant's own computing per 1 kHz tick (us)": 1e6 * per_tick("paper_smes"),
    "two-area plant's own computing per tick (us)": 1e6 * per_tick("twoarea_smes"),
    "Runner.answer, fuzzy SMES law (us)": 1e6 * answer("paper_smes"),
}))
'''


def _py(root: Path, code: str) -> dict:
    r = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(root)}, timeout=3000)
    if r.returncode:
        raise RuntimeError(f"{root}: {r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def _wall(root: Path, argv: list[str]) -> float:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "swingloop.cli", *argv], cwd=d,
                       env={**os.environ, "PYTHONPATH": str(root)}, capture_output=True,
                       timeout=3000, check=True)
        return time.perf_counter() - t0


def _lockstep(root: Path) -> float:
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([sys.executable, "-m", "swingloop.cli", "launch", "paper_smes",
                        "--clock", "lockstep", "--runs-dir", d, "--no-record"], cwd=root,
                       env={**os.environ, "PYTHONPATH": str(root)}, capture_output=True,
                       timeout=600, check=True)
        return json.loads(next(Path(d).glob("*/plant.json")).read_text())["steps_per_s"]


CAMPAIGN = ["montecarlo", "paper_smes", "--runs", "10000", "--vary", "link.delay=0:0.03",
            "--set", "link.jitter=0.005", "--set", "link.drop=0.02", "--set", "uplink.loss=burst",
            "--set", "uplink.drop=0.05", "--set", "uplink.burst=3", "--clears", "0.33",
            "--json", "--no-progress"]


def measure(root: Path, heavy: bool) -> dict[str, float]:
    out = {**_py(root, IN_PROCESS), **_py(root, TICK)}
    out["`swingloop cct --json`, whole process (s)"] = _wall(root, ["cct", "--json"])
    out["`swingloop cct twoarea_smes --json`, whole process (s)"] = _wall(
        root, ["cct", "twoarea_smes", "--json"])
    out["lockstep, one controller (steps/s)"] = _lockstep(root)
    if heavy:
        out["10,000-run Monte Carlo campaign, whole process (s)"] = _wall(root, CAMPAIGN)
        with tempfile.TemporaryDirectory() as d:
            out["`swingloop reproduce`, whole process (s)"] = _wall(
                root, ["reproduce", "--out", d, "--no-progress"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.core")
    ap.add_argument("--baseline", required=True, type=Path, help="checkout of the baseline")
    ap.add_argument("--pairs", type=int, default=2, help="A/B rounds of the quick cases")
    ap.add_argument("--heavy", action="store_true", help="add the campaign and reproduce")
    args = ap.parse_args()
    runs: dict[str, tuple[list[float], list[float]]] = {}
    for i in range(args.pairs):
        heavy = args.heavy and i == 0
        a, b = measure(ROOT, heavy), measure(args.baseline, heavy)
        for k in a:
            runs.setdefault(k, ([], []))
            runs[k][0].append(a[k])
            runs[k][1].append(b.get(k, float("nan")))
    rows = []
    for name, (a, b) in runs.items():
        ma, mb = statistics.median(a), statistics.median(b)
        rows.append(f"| {name} | {ma:.4g} | {mb:.4g} | {mb / ma:.1f}x |")
    body = ["## The compiled core against the numpy/Python implementation (issue 21)", "",
            f"A = this checkout (warm compile cache), B = the baseline ({args.baseline}, the "
            f"commit before the compiled core); {args.pairs} rounds A, B in turn, medians. "
            "The last column is B/A: how many times faster A is (for steps/s, below 1 "
            "means A is faster).", "",
            "| measure | A | B | B/A |", "|---|---|---|---|", *rows]
    text = "\n".join(body)
    print(text)
    cmd = f"python -m bench.core --baseline {args.baseline}" + (" --heavy" if args.heavy else "")
    write_section("core", text, cmd)


if __name__ == "__main__":
    main()
