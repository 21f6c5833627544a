"""The lanes (the compiled trajectory engine) against the step engine: wall time per 5 s
closed-loop trajectory (fuzzy SMES law, gamma uplink jitter, bursty frame loss, downlink
jitter and loss) by lane count, and whole campaigns of the command line on both engines.

    python -m bench.lanes [--campaign-runs 10000] [--write]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from bench.common import ROOT, timeit, write_section
from swingloop.engine.inprocess import run
from swingloop.engine.trajectory import run_lanes
from swingloop.scenario import resolve

IMPAIRED = dict(link__delay=0.01, link__jitter=0.005, link__drop=0.02,
                uplink__jitter=0.004, uplink__jitter_dist="gamma", uplink__shape=2.0,
                uplink__loss="burst", uplink__drop=0.02, uplink__burst=3.0)
CAMPAIGN = ["paper_smes", "--vary", "link.delay=0:0.03", "--set", "link.jitter=0.005",
            "--set", "link.drop=0.02", "--set", "uplink.loss=burst", "--set",
            "uplink.drop=0.05", "--set", "uplink.burst=3", "--clears", "0.33"]


def lanes(n: int, law: str = "fuzzy") -> list:
    base = resolve("paper_smes").replace(control__smes=law, **IMPAIRED)
    return [base.replace(link__seed=i, uplink__seed=1000 + i) for i in range(n)]


def per_trajectory(n: int, law: str = "fuzzy") -> float:
    scns = lanes(n, law)
    d = scns[0].fault.t_fault + scns[0].study.window
    if n == 1:
        return timeit(lambda: run(scns[0], clear=0.3, duration=d, stop_unstable=True), 3)[0]
    return timeit(lambda: run_lanes(scns, clears=np.full(n, 0.3), duration=d), 1)[0] / n


def campaign(runs: int, engine: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "swingloop.cli", "montecarlo", *CAMPAIGN,
                        "--runs", str(runs), "--out", tmp, "--no-progress"], cwd=ROOT,
                       check=True, capture_output=True,
                       env={**os.environ, "SWINGLOOP_ENGINE": engine})
        return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign-runs", type=int, default=10000)
    ap.add_argument("--scalar-runs", type=int, default=200,
                    help="the step engine's campaign (its time per run is extrapolated)")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    rows = ["| engine | lanes | law | wall per trajectory (ms) | against the step engine |",
            "| --- | ---: | --- | ---: | ---: |"]
    scalar = {}
    for law in ("fuzzy", "damping"):
        scalar[law] = per_trajectory(1, law)
        rows.append(f"| step | 1 | {law} | {scalar[law] * 1e3:.0f} | 1.0 |")
        for n in ((16, 64, 256, 1024) if law == "fuzzy" else (1024,)):
            t = per_trajectory(n, law)
            rows.append(f"| lanes | {n} | {law} | {t * 1e3:.1f} | "
                        f"{scalar[law] / t:.1f}x |")
            print(rows[-1], flush=True)
    t_scalar = campaign(a.scalar_runs, "step")
    t_batch = campaign(a.campaign_runs, "auto")
    est = t_scalar / a.scalar_runs * a.campaign_runs
    body = "\n".join([
        "## The lanes against the step engine", "",
        "Wall time per closed-loop trajectory (paper_smes, 5.1 s simulated, 1 kHz, gamma uplink "
        "jitter, 2 % bursty frame loss, 5 ms uniform downlink jitter, 2 % command loss), one "
        "process:", "", *rows, "",
        f"A whole campaign, `swingloop montecarlo {' '.join(CAMPAIGN)} --runs N` on both "
        "cores: ",
        "",
        "| engine | runs | wall (s) | per run (ms) |", "| --- | ---: | ---: | ---: |",
        f"| step (`SWINGLOOP_ENGINE=step`) | {a.scalar_runs} | {t_scalar:.1f} | "
        f"{t_scalar / a.scalar_runs * 1e3:.0f} |",
        f"| lanes | {a.campaign_runs} | {t_batch:.1f} | "
        f"{t_batch / a.campaign_runs * 1e3:.1f} |", "",
        f"{a.campaign_runs} runs on the step engine would take about {est:.0f} s "
        f"(extrapolated from its {a.scalar_runs}): the lanes are "
        f"{est / t_batch:.1f}x faster on the campaign."])
    print(body)
    if a.write:
        write_section("lanes", body, "python -m bench.lanes --write")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
