"""What ``swingloop case`` reports of a RAW (and DYR) case: a results dict and its text."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from swingloop.pssenet.dynamic import SIMULATED
from swingloop.pssenet.dyr import DyrRecord, census, read_dyr
from swingloop.pssenet.network import Network, build
from swingloop.pssenet.powerflow import PowerFlow, solve
from swingloop.pssenet.raw import read_raw


def inspect(raw: str | Path, dyr: str | Path | None = None) -> dict[str, Any]:
    """Read, build and solve the case; the figures a user checks a case by."""
    case = read_raw(raw)
    net = build(case)
    pf = solve(net)
    out: dict[str, Any] = {"raw": str(case.path), "revision": case.revision,
                           "sbase": case.sbase, "frequency": case.frequency,
                           "title": " / ".join(t for t in case.title if t),
                           "counts": _counts(net), "skipped": dict(case.skipped),
                           "notes": list(net.notes), "powerflow": _flow(pf)}
    if dyr is not None:
        out["dynamics"] = _dynamics(net, read_dyr(dyr), str(dyr))
    return out


def _counts(net: Network) -> dict[str, int]:
    c = net.case
    three = sum(1 for x in c.transformers if x["head"]["K"] != 0)
    return {"buses": len(c.buses), "pv": int(np.sum(net.kind == 2)),
            "loads": len(c.loads), "fixed shunts": len(c.fixed_shunts),
            "switched shunts": len(c.switched_shunts), "generators": len(c.generators),
            "generators in service": len(net.gens), "lines": len(c.branches),
            "switching devices": len(c.switching_devices),
            "two-winding transformers": len(c.transformers) - three,
            "three-winding transformers": three}


def _flow(pf: PowerFlow) -> dict[str, Any]:
    net, sb = pf.net, pf.net.sbase
    vm = np.abs(pf.V)
    case_buses = np.arange(len(net.numbers)) < len(net.bus_index) - _stars(net)
    lo, hi = int(np.argmin(np.where(case_buses, vm, np.inf))), int(np.argmax(vm * case_buses))
    swing = int(np.flatnonzero(net.kind == 3)[0])
    gen, load, shunt = pf.s_gen.sum() * sb, pf.s_load.sum() * sb, pf.s_shunt.sum() * sb
    return {"iterations": pf.iterations, "mismatch_mva": pf.mismatch * sb,
            "generation": [gen.real, gen.imag], "load": [load.real, load.imag],
            "shunts": [shunt.real, shunt.imag], "losses_mw": (gen - load - shunt).real,
            "swing": {"bus": int(net.numbers[swing]), "p_mw": pf.s_gen[swing].real * sb,
                      "q_mvar": pf.s_gen[swing].imag * sb},
            "v_min": [int(net.numbers[lo]), float(vm[lo])],
            "v_max": [int(net.numbers[hi]), float(vm[hi])],
            "q_outside_limits": pf.q_violations()}


def _stars(net: Network) -> int:
    return sum(1 for name in net.names if name.startswith("star "))


def _dynamics(net: Network, recs: list[DyrRecord], path: str) -> dict[str, Any]:
    gens = {(g["number"], g["id"]) for g in net.gens}
    machines = {(r.bus, r.id) for r in recs if r.kind == "machine"}
    rows = [{"model": m, "kind": kind, "count": n,
             "status": "simulated" if m in SIMULATED else
             ("read, parameters checked" if kind != "unknown" else "not known to swingloop")}
            for m, kind, n in census(recs)]
    return {"dyr": path, "models": rows,
            "generators without a machine model": sorted(f"{b}:{i}" for b, i in
                                                         gens - machines),
            "machine models without a generator in service": sorted(
                f"{b}:{i}" for b, i in machines - gens)}


def render(r: dict[str, Any]) -> str:
    """The report as text."""
    c, f = r["counts"], r["powerflow"]
    lines = [f"{r['raw']}: PSS/E RAW revision {r['revision']}, {r['sbase']:g} MVA base, "
             f"{r['frequency']:g} Hz" + (f" ({r['title']})" if r["title"] else ""),
             f"  {c['buses']} buses ({c['pv']} with voltage control), {c['loads']} loads, "
             f"{c['generators in service']} of {c['generators']} generators in service",
             f"  {c['lines']} lines, {c['two-winding transformers']} two-winding and "
             f"{c['three-winding transformers']} three-winding transformers, "
             f"{c['fixed shunts']} fixed and {c['switched shunts']} switched shunts"
             + (f", {c['switching devices']} switching devices" if c["switching devices"]
                else "")]
    if r["skipped"]:
        lines.append("  not used (metadata): " + ", ".join(f"{k} {v}" for k, v in
                                                          r["skipped"].items()))
    lines += [f"  note: {n}" for n in r["notes"]]
    g, ld = f["generation"], f["load"]
    lines += ["power flow (Newton-Raphson, reactive limits not enforced):",
              f"  converged in {f['iterations']} iterations, largest mismatch "
              f"{f['mismatch_mva']:.1e} MVA",
              f"  generation {g[0]:.1f} MW {g[1]:.1f} Mvar; load {ld[0]:.1f} MW "
              f"{ld[1]:.1f} Mvar; shunts {f['shunts'][0]:.1f} MW {f['shunts'][1]:.1f} Mvar; "
              f"losses {f['losses_mw']:.2f} MW",
              f"  swing bus {f['swing']['bus']}: {f['swing']['p_mw']:.2f} MW "
              f"{f['swing']['q_mvar']:.2f} Mvar",
              f"  voltages {f['v_min'][1]:.4f} pu (bus {f['v_min'][0]}) to "
              f"{f['v_max'][1]:.4f} pu (bus {f['v_max'][0]})"]
    lines += [f"  warning: {w}" for w in f["q_outside_limits"]]
    d = r.get("dynamics")
    if d:
        lines.append(f"dynamic models ({d['dyr']}):")
        for m in d["models"]:
            lines.append(f"  {m['model']:<8} {m['kind']:<10} {m['count']:>4}  {m['status']}")
        for key in ("generators without a machine model",
                    "machine models without a generator in service"):
            if d[key]:
                lines.append(f"  {key}: {', '.join(d[key])}")
        lines.append("  simulated by `swingloop case RAW DYR --fault BUS`: "
                     f"{', '.join(sorted(SIMULATED))} (docs/MODEL.md); the same as a "
                     "plant with controllers in the loop (`[plant] model = \"psse\"`)")
    return "\n".join(lines)
