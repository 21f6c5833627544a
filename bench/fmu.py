"""What an FMU law costs per control step, against the same law in Python.

    python -m bench.fmu [--calls 20000] [--repeat 5] [--write]

Builds the tests' washout FMU (tests/fmus.py: C, FMI 2.0 and 3.0 co-simulation), puts it in
the loop as ``[control] smes = "fmu:..."`` and times ``law.step`` (the frame's inputs set,
one ``doStep``, the outputs read and checked) over ``--calls`` calls; the median of
``--repeat`` repeats, in microseconds per call, beside the Python twin's. ``--write`` puts
the table into BENCHMARKS.md. Goal (issue "Speak the field's own interfaces"): an FMU law's
step <= 20 us per call.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from bench.common import write_section
from controller_node.law import make_law
from swingloop.bus.messages import Frame
from swingloop.bus.scenario import apply_sets
from swingloop.scenario import resolve
from tests.fmus import WashoutLaw, build

GOAL_US = 20.0
SETS = ['law.fmu.inputs="w_in = P_A"', 'law.fmu.outputs="u_P = yP, u_Q = yQ"']


def per_call_us(law, calls: int, repeat: int) -> float:
    frames = [Frame(k, k * 1e-3, 0.5 + 0.001 * (k % 97), -0.5, 0.1, -0.1, 1.0, 1.0, 1.0,
                    (0.0, 0.0, 0.0)) for k in range(calls)]
    ts = []
    for _ in range(repeat):
        s = law.initial_state()
        t0 = time.perf_counter()
        for f in frames:
            s, _ = law.step(s, f, 1e-3)
        ts.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(ts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.fmu", description=__doc__.split(
        "\n\n")[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for v in (2, 3):
            path = build(Path(tmp), v)
            scn = apply_sets(resolve("both").replace(control__smes=f"fmu:{path}",
                                                     control__devices="smes"), SETS)
            _, law = make_law(scn, "smes")
            rows.append((f"FMU, FMI {v}.0 co-simulation", per_call_us(law, a.calls,
                                                                     a.repeat)))
            law.close()
        twin = WashoutLaw(resolve("both"), "smes")
        rows.append(("the same law in Python", per_call_us(twin, a.calls, a.repeat)))
    lines = ["| law | step (us per call, median of repeats) |", "|---|---|"]
    lines += [f"| {name} | {us:.2f} |" for name, us in rows]
    worst = max(us for name, us in rows if name.startswith("FMU"))
    text = "\n".join(lines) + (f"\n\nGoal: an FMU law's step <= {GOAL_US:g} us per call: "
                               f"{'met' if worst <= GOAL_US else 'MISSED'} ({worst:.2f} us).")
    print(text)
    if a.write:
        write_section("fmu", "## An FMU law's step (issue 24)\n\nThe washout law of the "
                      f"tests, {a.calls} calls, {a.repeat} repeats.\n\n" + text,
                      f"python -m bench.fmu --calls {a.calls} --repeat {a.repeat} --write")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
