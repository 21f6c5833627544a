"""Controller step cost per sample in the node path (estimator + inference + limit), and the
wall time of `swingloop reproduce`.

Run: python -m bench.controller [--reproduce]   (writes the `controller` section of BENCHMARKS.md)
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from bench.common import write_section
from controller_node.runner import Runner
from swingloop.bus.scenario import Scenario
from swingloop.engine.inprocess import run


def frames(scn: Scenario, controller: str) -> list:
    """A realistic stream: the frames of a controlled fault trajectory."""
    s = scn.replace(control__devices=controller)
    runner = Runner(s, controller)
    out = []

    class Tap:
        device = controller

        def answer(self, frame):
            out.append(frame)
            return runner.answer(frame)

    run(s, clear=0.3, duration=3.0, runners=[Tap()])
    return out


def per_sample_us(scn: Scenario, controller: str, estimator: str) -> tuple[float, float]:
    """The law's own step, and the runner's whole answer (law + checks + link draw)."""
    s = scn.replace(control__estimator=estimator, control__devices=controller)
    fr = frames(s, controller)
    reps = []
    for _ in range(5):
        r = Runner(s, controller)
        t0 = time.perf_counter()
        for f in fr:
            r.answer(f)
        reps.append((time.perf_counter() - t0) / len(fr) * 1e6)
    return statistics.median(reps), min(reps)


def main() -> None:
    scn = Scenario()
    rows = []
    for c in ("smes", "sssc"):
        for e in ("phasor", "paper"):
            med, best = per_sample_us(scn, c, e)
            rows.append(f"| {c} | {e} | {med:.1f} | {best:.1f} | < 50 |")
    body = ["## Controller step (issue 3)", "",
            "Per sample of a 3 s fault trajectory (3001 frames): `Runner.answer`, the one "
            "answer path of every mode (estimator + fuzzy inference + device limit + output "
            "checks + link draw), Python floats.", "",
            "| controller | estimator | us/sample (median of 5) | best | goal |",
            "|---|---|---|---|---|", *rows]
    if "--reproduce" in sys.argv:
        with tempfile.TemporaryDirectory() as d:
            from swingloop.reproduce import reproduce

            t0 = time.perf_counter()
            reproduce(scn, Path(d))
            wall = time.perf_counter() - t0
        body += ["", f"`swingloop reproduce` (every study, figures, report): {wall:.0f} s wall "
                 "(goal < 120 s)."]
    text = "\n".join(body)
    print(text)
    write_section("controller", text, "python -m bench.controller --reproduce")


if __name__ == "__main__":
    main()
