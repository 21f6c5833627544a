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

from swingloop.loops import make_controller

from bench.common import write_section
from bus.scenario import Scenario
from swingloop.inprocess import run


def frames(scn: Scenario, controller: str) -> list:
    """A realistic stream: the frames of a controlled fault trajectory."""
    from swingloop.loops import ControllerLoop

    out = []

    class Tap(ControllerLoop):
        def on_measurement(self, k, o, u):
            out.append((o.frame, u))
            super().on_measurement(k, o, u)

    s = scn.replace(control__devices=controller)
    run(s, clear=0.3, duration=3.0, loops=[Tap(s, controller)])
    return out


def per_sample_us(scn: Scenario, controller: str, estimator: str) -> tuple[float, float]:
    s = scn.replace(control__estimator=estimator)
    fr = frames(s, controller)
    ctrl = make_controller(s, controller)
    reps = []
    for _ in range(5):
        st = ctrl.initial_state()
        t0 = time.perf_counter()
        for f, u in fr:
            st, _, _ = ctrl.step(st, f, 0.001, u_applied=u)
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
            "Per sample of a 3 s fault trajectory (3001 frames), estimator + fuzzy inference + "
            "device limit, Python floats (the node path).", "",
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
