"""The two-area system's cost (Kundur's system from its PSS/E files, the detailed and the
classical machines): a step with its outputs, a realtime launch at 1 kHz (both controllers
and the recorder), and the batched CCT sweep against the scalar bisection.

    python -m bench.twoarea [--steps 5000] [--duration 10] [--lanes 256] [--write]

Step cost: ``output()`` and ``step()`` of the plant alone, per step (median, mean, p99 of
``--steps`` steps after the fault). Realtime: ``launch twoarea_both --clock realtime``; the
plant's work per tick (outputs, commands, CSV row, RK4 step) from its timing summary.
Sweep: ``swingloop.api.lanes`` (the compiled lanes) over ``--lanes`` clearing times in
[0, 0.4] s with a 5 s window, and ``swingloop cct`` (0.1 ms bisection, the trajectory
engine) on the same plant, in this process.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import write_section
from plant_node.model import make_model
from swingloop.api import lanes
from swingloop.bus.rt import RT_SETTINGS
from swingloop.bus.scenario import Scenario
from swingloop.launch import launch
from swingloop.scenario import resolve
from swingloop.studies import find_cct

# the machines -> the uncontrolled scenario of the files that write them
LEVELS = {"detailed (GENROU, SEXS, TGOV1)": ("twoarea", {}),
          "classical (GENCLS)": ("kundur_psse_smes", {"control__devices": "none"})}


def _uncontrolled(level: str) -> Scenario:
    name, changes = LEVELS[level]
    return resolve(name).replace(**changes) if changes else resolve(name)


def step_cost(level: str, n: int) -> dict[str, float]:
    p = make_model(_uncontrolled(level).replace(fault__t_fault=0.0, fault__clear=0.05))
    p.output()  # the compiled pieces loaded before the clock starts
    p.step()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        p.output()
        p.step()
        ts.append((time.perf_counter_ns() - t0) / 1e3)
    ts.sort()
    return {"p50": ts[len(ts) // 2], "mean": statistics.fmean(ts),
            "p99": ts[int(0.99 * (len(ts) - 1))]}


def realtime(name: str | Scenario, duration: float, rt: bool = False) -> dict[str, Any]:
    """``launch NAME --clock realtime`` (with ``--rt``'s settings when rt) for duration s:
    the plant's timing summary."""
    scn = (resolve(name) if isinstance(name, str) else name).replace(
        sim__duration=duration, **(RT_SETTINGS if rt else {}))
    with tempfile.TemporaryDirectory() as d:
        res = launch(scn, clock="realtime", runs_dir=Path(d), record=True, log=lambda m: None)
    p = res.summaries["plant"] or {}
    t = p.get("timing") or {}
    return {"ok": res.ok, "work": t.get("work_ms", {}), "late": t.get("late_ms", {}),
            "overruns": p.get("overruns", sum((t.get("overruns_by_cause") or {}).values())),
            "steps": p.get("steps")}


def realtime_row(label: str, r: dict[str, Any]) -> str:
    """A table row of :func:`realtime`'s figures."""
    w, lt = r["work"], r["late"]
    nan = float("nan")
    return (f"| {label}{'' if r['ok'] else ' FAILED'} | {w.get('mean', nan) * 1e3:.0f} us | "
            f"{w.get('p50', nan) * 1e3:.0f} us | {w.get('p99', nan) * 1e3:.0f} us | "
            f"{lt.get('p99', nan):.2f} ms | {lt.get('max', nan):.1f} ms | "
            f"{r['overruns']} of {r['steps']} |")


def sweep_row(label: str, s: dict[str, float]) -> str:
    """A table row of :func:`sweep_scenario`'s figures."""
    return (f"| {label} | {s['batch_s']:.1f} s | {s['cct_batch']:.4f} s (grid "
            f"{s['res_ms']:.2f} ms) | {s['scalar_s']:.1f} s ({s['runs']} runs) | "
            f"{s['cct_scalar']:.4f} s |")


def sweep(level: str, n: int) -> dict[str, float]:
    return sweep_scenario(_uncontrolled(level), n)


def sweep_scenario(scn: Scenario, n: int) -> dict[str, float]:
    """``lanes`` over n clearing times in [0, 0.4] s (5 s window), against ``find_cct``'s
    bisection on the same scenario."""
    clears = np.linspace(0.0, 0.4, n)
    lanes([scn], clears=[0.1], duration=0.01)  # the kernels loaded before the clock starts
    t0 = time.perf_counter()
    s = lanes([scn] * n, clears=clears)
    t_batch = time.perf_counter() - t0
    stable = s.stable
    first_bad = int(np.argmin(stable)) if not stable.all() else n
    t0 = time.perf_counter()
    c = find_cct(scn)
    t_scalar = time.perf_counter() - t0
    return {"batch_s": t_batch, "cct_batch": float(clears[max(first_bad - 1, 0)]),
            "res_ms": float(clears[1] - clears[0]) * 1e3, "scalar_s": t_scalar,
            "cct_scalar": c.cct_s, "runs": c.evaluations}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--lanes", type=int, default=256)
    ap.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    a = ap.parse_args(argv)
    rows = ["| machines | step + outputs p50 | mean | p99 |", "|---|---|---|---|"]
    for level in LEVELS:
        c = step_cost(level, a.steps)
        rows.append(f"| {level} | {c['p50']:.0f} us | {c['mean']:.0f} us | {c['p99']:.0f} us |")
        print(rows[-1], flush=True)
    rrows = ["| `launch ... --clock realtime` | plant work per tick: mean | p50 | p99 | lateness "
             "p99 | max | overruns |", "|---|---|---|---|---|---|---|"]
    for name, what in (("twoarea", "no controller"),
                       ("twoarea_both", "SMES and SSSC fuzzy, 100 frames/s")):
        r = realtime(name, a.duration)
        rrows.append(realtime_row(f"`{name}` ({what})", r))
        print(rrows[-1], flush=True)
    rt = (f"Real time, {a.duration:g} s runs at 1 kHz with the recorder (the plant's work: "
          "outputs, commands, RK4 step, publishing):\n\n" + "\n".join(rrows))
    srows = [f"| machines | {a.lanes}-lane sweep (5 s window) | its CCT | bisection "
             "(trajectory engine) | its CCT |", "|---|---|---|---|---|"]
    for level in LEVELS:
        s = sweep(level, a.lanes)
        srows.append(sweep_row(level, s))
        print(srows[-1], flush=True)
    body = ("## The two-area system\n\nKundur's system from its PSS/E files "
            "(`swingloop/scenarios/cases/kundur.raw` with `kundur_full.dyr` or `kundur.dyr`). "
            "The plant "
            "alone, per step (`output()` then `step()`, "
            f"{a.steps} steps from a fault):\n\n" + "\n".join(rows) + "\n\n" + rt +
            "\n\nCCT sweeps of the uncontrolled plant (bus-7 fault, 7-8:1 opened):\n\n" +
            "\n".join(srows))
    print(body)
    if a.write:
        write_section("twoarea", body, f"python -m bench.twoarea --steps {a.steps} "
                      f"--duration {a.duration:g} --lanes {a.lanes} --write")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
