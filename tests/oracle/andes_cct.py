"""Regenerate tests/data/cct_andes.json: the critical clearing time by ANDES's trajectories
on its bundled classical-machine (GENCLS) cases, for the events of andes_classical.py
(with --detailed, tests/data/cct_detailed_andes.json: the detailed cases of
andes_dynamic.py).

The search is swingloop's own definition, run on ANDES's trajectories: bisection on the
fault's length in steps of 1 ms from 0 to 1 s, the event's branch opened at clearing, 5 s
simulated at ANDES's fixed 1 ms step (its 180-degree stop switched off); synchronism is
lost when a machine's angle from the centre of inertia passes 180 degrees. A run ANDES
cannot carry to the end (its Newton iteration fails after a long fault) counts as lost and
is listed under "unfinished" with the instant it stopped (on ieee39_full, past 194 ms,
ANDES's own restart at the clearing lands on a network with a bus at 0 V: andes_restart.py
shows it and restarts it physically). ANDES (GPL-3.0)
is a test-time oracle only; its case files are read from the installed package (and
swingloop's own IEEE 39 files from swingloop/scenarios/cases). Every run takes a minute or so on
WECC: the search of the three ANDES cases (25 runs) took 29 minutes here.

    python tests/oracle/andes_cct.py      # writes tests/data/cct_andes.json
    python tests/oracle/andes_cct.py --detailed kundur_full ieee14 kundur_swingloop
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path

import andes
import numpy as np
from andes_classical import DURATION, EVENTS, T_FAULT, H, simulate
from andes_dynamic import EVENTS as DETAILED

ROOT = Path(__file__).resolve().parents[2]
LONGEST = 1.0  # s: the longest fault searched


UNFINISHED: dict[str, float] = {}  # fault length (ms) -> where ANDES stopped (s), this case


def lost(raw: str, dyr: str, bus: int, branch: tuple[int, int, str], steps: int) -> bool:
    """Whether synchronism is lost with the fault cleared after ``steps`` ms."""
    _, t, rel = simulate(raw, dyr, bus, branch, round(T_FAULT + steps * H, 6))
    peak = float(np.max(np.abs(rel)))
    if peak <= math.pi and t[-1] < DURATION - H / 2:
        UNFINISHED[str(steps)] = round(float(t[-1]), 4)
        return True
    return peak > math.pi


def search(raw: str, dyr: str, bus: int, branch: tuple[int, int, str]) -> dict:
    span = round(LONGEST / H)
    lo, hi, runs = 0, span, 2
    if lost(raw, dyr, bus, branch, 0):  # the branch's opening alone loses synchronism
        return {"cct": None, "lost_at_once": True, "runs": 1}
    if not lost(raw, dyr, bus, branch, span):
        return {"cct": None, "lost_at_once": False, "runs": runs}
    while hi - lo > 1:
        mid = (lo + hi) // 2
        runs += 1
        if lost(raw, dyr, bus, branch, mid):
            hi = mid
        else:
            lo = mid
    return {"cct": round(lo * H, 6), "lost_at_once": False, "runs": runs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, help="default tests/data/cct_andes.json, "
                                             "or cct_detailed_andes.json with --detailed")
    ap.add_argument("--detailed", nargs="*", choices=sorted(DETAILED), metavar="CASE",
                    help="the detailed cases of andes_dynamic.py instead (these, or all)")
    ap.add_argument("--only", choices=sorted(EVENTS),
                    help="search one case and update its entry in --out")
    a = ap.parse_args()
    andes.config_logger(stream_level=logging.ERROR)
    data = ROOT / "tests" / "data"
    if a.out is None:
        a.out = data / ("cct_andes.json" if a.detailed is None else "cct_detailed_andes.json")
    events = EVENTS if a.detailed is None else {
        k: v for k, v in DETAILED.items() if not a.detailed or k in a.detailed}
    # a named case (--only, or --detailed with names) updates its entry; the rest stay
    out = json.loads(a.out.read_text()) if (a.only or a.detailed) and a.out.exists() else {}
    for k, (raw, dyr, bus, branch) in events.items():
        if a.only and k != a.only:
            continue
        UNFINISHED.clear()
        out[k] = search(raw, dyr, bus, branch) | {"unfinished": dict(UNFINISHED)} | {
            "andes": andes.__version__, "raw": raw, "dyr": dyr,
            "event": {"bus": bus, "trip": list(branch), "t_fault": T_FAULT,
                      "longest": LONGEST, "duration": DURATION, "h": H}}
        print(k, out[k]["cct"], flush=True)
    a.out.write_text(json.dumps(out, sort_keys=True) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
