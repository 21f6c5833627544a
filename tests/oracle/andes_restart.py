"""Regenerate tests/data/restart_andes.json: ANDES's runs of the spreadsheet IEEE 39
(``ieee39_full``, the bus-16 fault with 16-17 opened at clearing) and of IEEE 14 (the bus-2
fault, 2-4 opened), as andes_dynamic.py and andes_cct.py run them, near swingloop's
critical clearing time, with and without a physical start for ANDES's Newton iteration at
the clearing instant.

Why: ANDES's search (andes_cct.py --detailed) finds every ieee39_full fault from 195 ms on
"lost" or unfinished, and stops at the clearing of every IEEE 14 fault from 235 ms on. At
the clearing ANDES restarts the network's algebraic variables from their pre-fault values
with the bus angles of the fault-on network; after 195 ms of a bolted fault the rotors have
moved 60-80 degrees, and from that start its Newton iteration lands on a solution of its
polar equations in which a load bus sits at |V| = 0 (a line's and a constant-impedance
load's power are proportional to |V|, so such a bus is balanced at any angle): a bolted
fault that never clears, after which the machines part at about 1.44 s (on IEEE 14 the
Newton iteration at the clearing does not converge at all). A restarted run differs in one
thing: at the clearing instant the bus voltages ANDES starts its Newton iteration from are
the post-clearing network's solution for the machines' internal voltages at that instant,
computed by swingloop's network solution from swingloop's state (both tools' fault-on
voltages agree within 3e-4 pu there), and the Jacobian is refreshed every iteration
(``TDS.honest=1``). What ANDES converges to from there satisfies its own equations at its
own tolerance, step by step, to the end.

Recorded per run: the fault's length, the start, the lowest bus voltage after the
clearing and its bus, whether synchronism was lost (a machine past 180 degrees from the
inertia centre within 5 s) and when, the largest such angle, and how far ANDES got.
ANDES (GPL-3.0) is a test-time oracle only, its case read from the installed package.
Each run takes one to three minutes here.

    python tests/oracle/andes_restart.py      # writes tests/data/restart_andes.json
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import andes
import numpy as np
from andes_classical import DURATION, T_FAULT, H, angles, case_path, prepared
from andes_dynamic import EVENTS

from swingloop.pssenet import dynamic as dy
from swingloop.pssenet.dyr import read_dyr
from swingloop.pssenet.network import build
from swingloop.pssenet.powerflow import solve
from swingloop.pssenet.raw import read_raw
from swingloop.pssenet.reduction import Event, admittance, reduced, spans

ROOT = Path(__file__).resolve().parents[2]

# case -> (fault length ms, restarted) of each run
RUNS = {"ieee39_full": ((200, False), (211, True), (212, True)),
        "ieee14": ((240, False), (347, True), (348, True))}
XF = 1e-4  # pu: the bolted fault's reactance, as both tools' searches use
DEAD = 1e-6  # pu: a bus voltage below this after the clearing is the false solution


def post_clearing_voltages(raw: str, dyr: str, bus: int, branch: tuple[int, int, str],
                           t_clear: float) -> dict[int, complex]:
    """Bus number -> the post-clearing network's voltage (pu) for swingloop's machine
    internal voltages at ``t_clear`` (its fault-on trajectory to that instant)."""
    net = build(read_raw(case_path(raw)))
    pf = solve(net)
    dyn = dy.dynamics(net, pf, read_dyr(case_path(dyr)), dyr, convention="andes")
    f, t, c = branch
    trip = (f"line {f}-{t}:{c}",)
    ev = Event(bus, T_FAULT, t_clear, trip, 1j * XF)
    # swingloop's fault-on trajectory to the clearing instant, step by step (RK4, 1 ms)
    plan = spans(net, ev, lambda **kw: reduced(net, pf, dyn, **kw), duration=t_clear, h=H)
    x, zs = dyn.x0.copy(), 1 / dyn.y_source
    work, cwork = dy.scratch(len(dyn.bus))
    no_loads = np.zeros((0, dy.N_L), complex)  # every load an admittance, as in ANDES
    k = 0
    for y_red, k_stop in plan:
        for _ in range(k, k_stop):
            dy.rk4_step(x, y_red, dyn.G, dyn.Ex, dyn.T, dyn.S, zs, dyn.omega_b, H, work,
                        cwork, no_loads)
        k = max(k, k_stop)
    # the machines' internal voltages then, on the post-clearing network
    e = np.array([dy._emf(x, dyn.G, i) for i in range(len(dyn.bus))])
    y = admittance(net, pf, dyn, frozenset(trip))
    inj = np.zeros(net.n, complex)
    np.add.at(inj, dyn.bus, dyn.y_source * e)
    v = np.linalg.solve(y, inj)
    return {int(b): complex(v[net.index(int(b))]) for b in net.numbers}


def run(case: str, ms: int, restart: bool) -> dict:
    raw, dyr, bus, branch = EVENTS[case]
    t_clear = round(T_FAULT + ms * H, 6)
    # restarted: first to the clearing instant, with a Jacobian refreshed every iteration
    ss = prepared(raw, dyr, bus, branch, t_clear, ("TDS.honest=1",) if restart else (), XF,
                  tf=t_clear if restart else DURATION)
    ss.TDS.run()
    ia, iv = np.asarray(ss.Bus.a.a), np.asarray(ss.Bus.v.a)
    numbers = [int(b) for b in ss.Bus.idx.v]
    if restart and float(ss.dae.t) < t_clear - H / 2:
        raise SystemExit(f"{case}, {ms} ms: ANDES stopped at t = {float(ss.dae.t):.4f} s, "
                         "during the fault, before the restart")
    if restart:  # stopped at the clearing: the start, then on to the end
        v = post_clearing_voltages(raw, dyr, bus, branch, t_clear)
        start = np.array([v[b] for b in numbers])
        ss.dae.y[ia], ss.dae.y[iv] = np.angle(start), np.abs(start)
        ss.vars_to_models()  # the models read their variables from the DAE arrays again
        ss.TDS.config.tf = DURATION
        ss.TDS.run()
    t = np.asarray(ss.dae.ts.t)
    ys = np.asarray(ss.dae.ts.y)
    _, rel = angles(ss, np.asarray(ss.dae.ts.x))
    after = np.flatnonzero(t > t_clear + 1e-9)
    v_after = ys[after][:, iv].min(axis=0) if len(after) else None
    base = {"ms": ms, "restart": restart, "t_end": round(float(t[-1]), 6),
            "finished": bool(t[-1] >= DURATION - H / 2)}
    if not len(after):  # its Newton iteration failed at the clearing itself
        return {**base, "lost": None, "t_lost": None, "peak_deg": None, "v_min_after": None,
                "v_min_bus": None, "dead_bus": None}
    low = int(np.argmin(v_after))
    worst = np.max(np.abs(rel), axis=1)
    out = np.flatnonzero(worst > np.pi)
    return {**base, "lost": bool(len(out)),
            "t_lost": round(float(t[out[0]]), 6) if len(out) else None,
            "peak_deg": round(float(np.degrees(worst.max())), 4),
            "v_min_after": float(v_after[low]), "v_min_bus": numbers[low],
            "dead_bus": bool(v_after[low] < DEAD)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "data" / "restart_andes.json")
    a = ap.parse_args()
    andes.config_logger(stream_level=logging.ERROR)
    cases = {}
    for case, runs in RUNS.items():
        raw, dyr, bus, branch = EVENTS[case]
        cases[case] = {"raw": raw, "dyr": dyr, "bus": bus, "trip": list(branch), "runs": []}
        for ms, restart in runs:
            r = run(case, ms, restart)
            print(case, json.dumps(r), flush=True)
            cases[case]["runs"].append(r)
    a.out.write_text(json.dumps({"andes": andes.__version__, "t_fault": T_FAULT, "h": H,
                                 "duration": DURATION, "xf": XF, "cases": cases}, indent=1)
                     + "\n", encoding="utf-8")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
