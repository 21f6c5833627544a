"""What the channel model costs: microseconds per draw for each model, the in-process 5 s
closed loop with an ideal and with an impaired channel both ways, and a margin grid.

    python -m bench.channel [--write]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time

from bench.common import ROOT, timeit, write_section
from swingloop.bus.channel import Channel
from swingloop.bus.scenario import LinkParams, apply_sets
from swingloop.engine.inprocess import run
from swingloop.scenario import resolve

MODELS = {
    "constant": {},
    "uniform jitter": {"jitter": 0.005},
    "gamma jitter": {"jitter": 0.004, "jitter_dist": "gamma"},
    "pareto jitter": {"jitter": 0.004, "jitter_dist": "pareto", "shape": 3.0},
    "gamma + slot + burst loss": {"jitter": 0.004, "jitter_dist": "gamma", "slot": 0.02,
                                  "loss": "burst", "drop": 0.05, "burst": 3.0},
    "gilbert-elliott, no reordering": {"jitter": 0.004, "loss": "gilbert_elliott",
                                       "ge_p": 0.05, "ge_r": 0.3, "reorder": False},
}
IMPAIRED = ["uplink.jitter=0.004", 'uplink.jitter_dist="gamma"', 'uplink.loss="burst"',
            "uplink.drop=0.05", "uplink.burst=3", "link.jitter=0.003"]
N_DRAWS = 200_000


def draws_us(kw: dict) -> float:
    ch = Channel(LinkParams(delay=0.01, **kw), 1)
    t0 = time.perf_counter()
    for i in range(N_DRAWS):
        ch.transit(i, i * 1e-3)
    return (time.perf_counter() - t0) / N_DRAWS * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    a = ap.parse_args(argv)
    lines = ["| channel model | us per message |", "|---|---|"]
    for name, kw in MODELS.items():
        lines.append(f"| {name} | {draws_us(kw):.2f} |")
    ideal = resolve("wams_smes").replace(uplink__delay=0.0, link__delay=0.028)
    impaired = apply_sets(resolve("wams_smes"), IMPAIRED)
    t_ideal, _ = timeit(lambda: run(ideal), 5)
    t_imp, _ = timeit(lambda: run(impaired), 5)
    lines += ["", "| in-process 5.5 s closed loop (SMES, learned delay) | wall s (median of 5) |",
              "|---|---|", f"| 28 ms on the downlink, ideal uplink | {t_ideal:.2f} |",
              f"| 14 + 14 ms, gamma jitter and 5 % bursty loss on the uplink, jitter on the "
              f"downlink | {t_imp:.2f} |"]
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "swingloop.cli", "margin", "wams_smes", "--x",
                        "link.delay=0:0.06:7", "--y", "uplink.burst=1:5:3", "--set",
                        'uplink.loss="burst"', "--set", "uplink.drop=0.05", "--out", d,
                        "--no-progress"], cwd=ROOT, check=True, capture_output=True)
        t_margin = time.perf_counter() - t0
    lines += ["", f"`swingloop margin wams_smes` (7 x 3 grid, 21 closed-loop runs on every "
              f"core): {t_margin:.1f} s wall"]
    body = "\n".join(lines)
    print(body)
    if a.write:
        write_section("channel", "## The channel model's cost\n\n" + body,
                      "python -m bench.channel --write")
    return 0


if __name__ == "__main__":
    sys.exit(main())
