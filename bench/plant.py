"""Plant throughput: one trajectory (step engine and trajectory engine), 64 lanes, a CCT
search.

Run: python -m bench.plant   (writes the `plant` section of BENCHMARKS.md)
"""

from __future__ import annotations

import numpy as np

from bench.common import timeit, write_section
from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import run
from swingloop.engine.trajectory import run_lanes
from swingloop.studies import find_cct


def main() -> None:
    scn = Scenario()
    one, _ = timeit(lambda: run(scn, clear=0.2, duration=5.0), repeat=7)
    fast, _ = timeit(lambda: run_lanes([scn], clears=[0.2], duration=5.0), repeat=7)
    batch, _ = timeit(lambda: run_lanes([scn] * 64, clears=np.linspace(0.05, 0.28, 64),
                                        duration=5.1), repeat=3)
    cct, _ = timeit(lambda: find_cct(scn), repeat=3)
    rows = [
        ("one 5 s trajectory, 1 ms RK4 (step engine)", f"{one * 1e3:.1f} ms",
         f"{5.0 / one:.0f}x", "< 100 ms (50x)"),
        ("one 5 s trajectory (trajectory engine)", f"{fast * 1e3:.2f} ms",
         f"{5.0 / fast:.0f}x", "<= 2 ms"),
        ("64 lanes x 5 s", f"{batch * 1e3:.0f} ms", f"{64 * 5.0 / batch:.0f}x (aggregate)",
         "-"),
        ("CCT search (bisection to 0.1 ms, 5 s window)", f"{cct * 1e3:.0f} ms", "-", "< 1 s"),
    ]
    body = ["## Plant (issue 2)", "",
            "| what | wall time (median) | simulated s per wall s | goal |",
            "|---|---|---|---|"]
    body += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    body += ["", "For scale, on this machine kind ANDES 2.0 took 10.3 s for one 5 s run at a "
             "1 ms step and 68 s for a CCT bisection (figures from the issue, not re-measured)."]
    text = "\n".join(body)
    print(text)
    write_section("plant", text, "python -m bench.plant")


if __name__ == "__main__":
    main()
