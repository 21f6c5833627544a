"""Regenerate tests/data/twoarea_andes.json: ANDES's answers on the two-area system.

ANDES (GPL-3.0) is a test-time oracle only: nothing of swingloop imports it. This script
builds the two-area system in ANDES from the defaults of ``twoarea.params`` (the same data
the plant model uses, read from the same declarations) and records

- the power flow: bus voltages, generator P and Q, the tie flow out of bus 7;
- with classical machines (GENCLS, D = 0): the state matrix's eigenvalues, the rotor angles
  of a bus-7 fault cleared after 0.15 s by opening circuit 7-8a, and the critical clearing
  times of that event and of a self-clearing bus-8 fault (bisection to 0.1 ms);
- with detailed machines (GENROU, no saturation, SEXS exciter and TGOV1 governor set to the
  plant's exciter and governor): the eigenvalues, the inter-area mode among them.

    pip install 'swingloop[oracle]'      # or: pip install andes
    python tests/oracle/andes_twoarea.py  # writes tests/data/twoarea_andes.json (~2 min)

``tests/test_twoarea.py`` compares the plant model with the file; its ``slow`` test reruns
this script when ANDES is installed and compares the fresh numbers with the committed ones.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from twoarea.grid import branches  # noqa: E402
from twoarea.params import (  # noqa: E402
    EventParams,
    ExciterParams,
    GovernorParams,
    GridParams,
    MachineParams,
)

OUT = ROOT / "tests" / "data" / "twoarea_andes.json"
T_FAULT = 1.0
WINDOW = 5.0  # s after the fault: the CCT criterion's window
TSTEP = 0.001
SAMPLE = 0.01  # s between recorded trajectory samples


def build(level: str, *, fault_bus: int | None = None, clear: float = 0.0,
          trip: str | None = None) -> object:
    import andes

    andes.config_logger(stream_level=50)
    g, m, ex, gov = GridParams(), MachineParams(), ExciterParams(), GovernorParams()
    ss = andes.System()
    for i in range(1, 12):
        ss.add("Bus", dict(idx=i, name=f"B{i}", Vn=230.0 if i > 4 else 20.0))
    for br in branches(g, m.S_n):
        if br.name.startswith("T"):  # transformer data given on the machine rating
            ss.add("Line", dict(idx=br.name, bus1=br.f + 1, bus2=br.t + 1, r=0.0, x=g.x_tr,
                                b=0.0, Sn=m.S_n, Vn1=20.0, Vn2=230.0, trans=1))
        else:
            ss.add("Line", dict(idx=br.name, bus1=br.f + 1, bus2=br.t + 1, r=br.r, x=br.x,
                                b=br.b, Vn1=230.0, Vn2=230.0))
    sb = g.S_base
    ss.add("Slack", dict(idx=1, bus=1, v0=g.V_1, a0=0.0, p0=g.P_2 / sb, Sn=m.S_n, Vn=20.0))
    for bus, p, v in ((2, g.P_2, g.V_2), (3, g.P_3, g.V_3), (4, g.P_4, g.V_4)):
        ss.add("PV", dict(idx=bus, bus=bus, p0=p / sb, v0=v, Sn=m.S_n, Vn=20.0))
    ss.add("PQ", dict(idx="L7", bus=7, p0=g.P_L7 / sb, q0=g.Q_L7 / sb, Vn=230.0))
    ss.add("PQ", dict(idx="L9", bus=9, p0=g.P_L9 / sb, q0=g.Q_L9 / sb, Vn=230.0))
    ss.add("Shunt", dict(idx="C7", bus=7, b=g.Q_C7 / sb, Vn=230.0))
    ss.add("Shunt", dict(idx="C9", bus=9, b=g.Q_C9 / sb, Vn=230.0))
    for k in range(1, 5):
        h = m.H_1 if k <= 2 else m.H_2
        gen = dict(idx=f"G{k}", bus=k, gen=k, Sn=m.S_n, Vn=20.0, M=2.0 * h, D=m.D, ra=m.R_a)
        if level == "classical":
            ss.add("GENCLS", dict(gen, xd1=m.xd_prime))
        else:
            ss.add("GENROU", dict(gen, xd=m.x_d, xq=m.x_q, xd1=m.xd_prime, xq1=m.xq_prime,
                                  xd2=0.25, xq2=0.25, xl=0.2, Td10=m.Td0_prime,
                                  Tq10=m.Tq0_prime, Td20=0.03, Tq20=0.05, S10=0.0, S12=0.0))
            ss.add("SEXS", dict(idx=f"E{k}", syn=f"G{k}", TATB=1.0, TB=1.0, K=ex.K_A, TE=ex.T_A,
                                EMIN=ex.E_min, EMAX=ex.E_max))
            ss.add("TGOV1", dict(idx=f"T{k}", syn=f"G{k}", R=gov.R, T1=gov.T_1, T2=gov.T_2,
                                 T3=gov.T_3, VMAX=gov.P_max, VMIN=gov.P_min, Dt=0.0))
    if fault_bus is not None:
        ss.add("Fault", dict(idx="F1", bus=fault_bus, tf=T_FAULT, tc=T_FAULT + clear,
                             xf=EventParams().x_f, rf=EventParams().r_f))
        if trip is not None:
            ss.add("Toggle", dict(idx="S1", model="Line", dev=trip, t=T_FAULT + clear))
    ss.setup()
    ss.PFlow.run()
    return ss


def power_flow() -> dict:
    ss = build("classical")
    v = ss.Bus.v.v * np.exp(1j * ss.Bus.a.v)
    p = [float(ss.Slack.p.v[0]), *map(float, ss.PV.p.v)]
    q = [float(ss.Slack.q.v[0]), *map(float, ss.PV.q.v)]
    tie = 0.0  # out of bus 7 into both 7-8 circuits, from ANDES's voltages
    for br in branches(GridParams(), MachineParams().S_n):
        if br.name.startswith("7-8"):
            i = (v[6] - v[7]) / complex(br.r, br.x) + 0.5j * br.b * v[6]
            tie += float((v[6] * i.conjugate()).real)
    return dict(v=[float(x) for x in np.abs(v)], angle=[float(x) for x in np.angle(v)],
                p_mw=[x * 100 for x in p], q_mvar=[x * 100 for x in q],
                tie_mw_from_7=tie * 100)


def eigenvalues(level: str) -> list[list[float]]:
    ss = build(level)
    ss.TDS.init()
    ss.EIG.run()
    mu = np.asarray(ss.EIG.mu)
    return [[float(z.real), float(z.imag)] for z in sorted(mu, key=lambda z: (z.imag, z.real))]


def simulate(fault_bus: int, clear: float, trip: str | None, tf: float) -> tuple:
    ss = build("classical", fault_bus=fault_bus, clear=clear, trip=trip)
    ss.TDS.config.tf = tf
    ss.TDS.config.tstep = TSTEP
    ss.TDS.config.no_tqdm = 1
    ss.TDS.config.criteria = 0
    ss.TDS.run()
    t = np.asarray(ss.dae.ts.t)
    d = np.asarray(ss.dae.ts.x[:, ss.GENCLS.delta.a])
    return t, d


def unstable(fault_bus: int, clear: float, trip: str | None) -> bool:
    t, d = simulate(fault_bus, clear, trip, T_FAULT + WINDOW)
    spread = d.max(axis=1) - d.min(axis=1)
    return bool(np.any(spread - spread[0] > math.pi)) or t[-1] < T_FAULT + WINDOW - 1e-6


def cct(fault_bus: int, trip: str | None, lo: float, hi: float, tol: float = 1e-4) -> list:
    assert not unstable(fault_bus, lo, trip) and unstable(fault_bus, hi, trip)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if unstable(fault_bus, mid, trip):
            hi = mid
        else:
            lo = mid
    return [lo, hi]


def main() -> None:
    import argparse

    import andes

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=OUT, help=f"where to write (default {OUT})")
    dest = ap.parse_args().out
    out: dict = dict(andes=andes.__version__, t_fault=T_FAULT, window=WINDOW, tstep=TSTEP)
    out["power_flow"] = power_flow()
    out["eig_classical"] = eigenvalues("classical")
    out["eig_genrou"] = eigenvalues("genrou")
    t, d = simulate(7, 0.15, "7-8a", T_FAULT + 5.0)
    # ANDES adds points at the events and steps on from there: resample (linear, 1 ms data)
    t, first = np.unique(t, return_index=True)
    grid = np.arange(0.0, t[-1] + 1e-9, SAMPLE)
    d = np.stack([np.interp(grid, t, d[first, i]) for i in range(d.shape[1])], axis=1)
    out["trajectory"] = dict(event="bus 7, cleared 0.15 s by opening 7-8a",
                             t=grid.tolist(), delta=d.tolist())
    out["cct_bus7_trip"] = cct(7, "7-8a", 0.10, 0.25)
    out["cct_bus8_self"] = cct(8, None, 0.6, 1.0)
    dest.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    print(f"{dest}: cct bus 7 {out['cct_bus7_trip']}, bus 8 {out['cct_bus8_self']}")


if __name__ == "__main__":
    main()
