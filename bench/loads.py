"""ZIP loads in the plant against constant admittances: what solving the load buses'
voltages by Newton's method at every RK4 stage costs (``plant.case.loads = "zip"``,
:mod:`swingloop.pssenet.loads`), on Kundur's files (``twoarea_smes``, two load buses) and IEEE 39
(``ieee39_smes``, 21).

    python -m bench.loads [--steps 5000] [--duration 10] [--write]

Per scenario and load model: the load buses solved; one plant tick from Python (a step and
its outputs, ``PssePlant.step`` and ``.output``, after 200 warm-up ticks; p50 and p99 of
``--steps``); a whole trajectory of ``--duration`` s in the trajectory engine with the
scenario's own law in the loop (``swingloop.api.simulate``, the median of three after one
that compiles); and ``launch --clock realtime`` with ``--rt``'s settings and the recorder for
``--duration`` s (the plant's work per tick and its overruns, from its timing summary).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from bench.common import write_section
from bench.twoarea import realtime, realtime_row
from plant_node.model import make_model
from swingloop.api import simulate
from swingloop.scenario import resolve

SCENARIOS = ("twoarea_smes", "ieee39_smes")
MODELS = ("z", "zip")


def tick(name: str, loads: str, steps: int) -> dict[str, float]:
    """A plant tick's cost (us) from Python: p50, p99 over ``steps`` ticks."""
    p = make_model(resolve(name).replace(plant__case__loads=loads))
    for _ in range(200):
        p.step()
        p.output()
    ts = np.empty(steps)
    for i in range(steps):
        t0 = time.perf_counter_ns()
        p.step()
        p.output()
        ts[i] = time.perf_counter_ns() - t0
    return {"nl": len(p.loads.bus), "p50": float(np.percentile(ts, 50)) / 1e3,
            "p99": float(np.percentile(ts, 99)) / 1e3}


def whole(name: str, loads: str, duration: float) -> tuple[float, str]:
    """The median of three whole trajectories (s) after one that compiles, and its status."""
    scn = resolve(name).replace(plant__case__loads=loads)
    simulate(scn, duration=duration)
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        r = simulate(scn, duration=duration)
        runs.append(time.perf_counter() - t0)
    return statistics.median(runs), r.status


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    a = ap.parse_args(argv)
    rows = ["| scenario | loads | load buses solved | tick from Python: p50 | p99 | "
            f"{a.duration:g} s trajectory, law in the loop | its status |",
            "|---|---|---|---|---|---|---|"]
    rrows = ["| `launch ... --clock realtime --rt` | plant work per tick: mean | p50 | p99 | "
             "lateness p99 | max | overruns |", "|---|---|---|---|---|---|---|"]
    for name in SCENARIOS:
        for loads in MODELS:
            t = tick(name, loads, a.steps)
            s, status = whole(name, loads, a.duration)
            rows.append(f"| `{name}` | {loads} | {t['nl']} | {t['p50']:.1f} us | "
                        f"{t['p99']:.1f} us | {s * 1e3:.0f} ms | {status} |")
            print(rows[-1], flush=True)
            rt = realtime(resolve(name).replace(plant__case__loads=loads), a.duration, rt=True)
            rrows.append(realtime_row(f"`{name}`, loads {loads}", rt))
            print(rrows[-1], flush=True)
    body = ("## ZIP loads in the plant (issue 23)\n\n"
            "The scenarios' plants with every load a constant admittance (`z`) and with the "
            "RAW file's constant-power parts solved by Newton's method at every RK4 stage and "
            "output (`zip`, `--set plant.case.loads=zip`): a tick from Python (a step and its "
            f"outputs, {a.steps} ticks), a whole {a.duration:g} s trajectory in the "
            "trajectory engine with the scenario's law, and the plant launched in real time "
            "at 1 kHz with the recorder:\n\n"
            + "\n".join(rows) + "\n\n" + "\n".join(rrows))
    print(body)
    if a.write:
        write_section("loads", body, f"python -m bench.loads --steps {a.steps} "
                      f"--duration {a.duration:g} --write")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
