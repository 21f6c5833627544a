"""The validation tables of docs/NETWORKS.md, from swingloop's runs on ANDES's own bundled
cases against ANDES's answers committed in tests/data (written by the other scripts here:
andes_psse.py, andes_classical.py, andes_dynamic.py, andes_eig.py, andes_cct.py,
andes_zip.py); needs
ANDES installed for its case files, not to run it.

    python tests/oracle/networks_table.py           # print the tables
    python tests/oracle/networks_table.py --write   # rewrite docs/NETWORKS.md's block

Each figure is the largest gap over the case: per generator for the power flow (MW, Mvar),
per machine and recorded instant (every 20 ms, 0-5 s) for the angles from the inertia
centre (degrees), per eigenvalue matched one to one for the modes (1/s), and the CCT (s)
of both tools on the same 1 ms grid. The detailed models are read with
``convention = "andes"``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from swingloop.docs import replace_block  # noqa: E402
from swingloop.pssenet import dynamic as dy  # noqa: E402
from swingloop.pssenet.dyr import read_dyr  # noqa: E402
from swingloop.pssenet.loads import load_model  # noqa: E402
from swingloop.pssenet.network import build  # noqa: E402
from swingloop.pssenet.params import CaseParams  # noqa: E402
from swingloop.pssenet.powerflow import solve  # noqa: E402
from swingloop.pssenet.raw import read_raw  # noqa: E402
from swingloop.pssenet.reduction import Event, relative_to_coi  # noqa: E402
from tests.oracle.variants import case_file  # noqa: E402

DATA = ROOT / "tests" / "data"
DOC = ROOT / "docs" / "NETWORKS.md"
# ANDES's IEEEST linearisation freezes an all-pass filter (variants.py): the modes of the
# cases with one are compared on the variant with its filters live (tests/test_dynamic.py
# compares the same cases)
EIG_CASES = ("kundur_full", "kundur_sexs", "npcc_full", "ieee14_ieeest", "wecc_ieeest",
             "kundur_swingloop", "ieee14_signals", "ieee39_full_ieeest")


def _cases() -> Path:
    spec = importlib.util.find_spec("andes")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("ANDES's bundled cases are read from the installed package: "
                         "pip install 'swingloop[oracle]'")
    return Path(spec.submodule_search_locations[0]) / "cases"


_TMP = tempfile.TemporaryDirectory(prefix="swingloop-variants-")


def path(name: str) -> Path:
    """A case file: ANDES's ``DIR/FILE``, ``swingloop:FILE`` (swingloop/scenarios/cases), a variant
    (variants.py) or a spreadsheet case converted (convert.py)."""
    return case_file(name, _cases(), Path(_TMP.name))


def _load(ref: dict, convention: str = "psse"):
    net = build(read_raw(path(ref["raw"])))
    pf = solve(net)
    dyn = dy.dynamics(net, pf, read_dyr(path(ref["dyr"])), ref["dyr"], convention=convention)
    return net, pf, dyn


def _event(ref: dict) -> Event:
    f, t, c = ref["event"]["trip"]
    return Event(bus=ref["event"]["bus"], t_fault=ref["event"]["t_fault"],
                 t_clear=ref["event"]["t_clear"], trip=(f"line {f}-{t}:{c}",),
                 z_fault=complex(0.0, ref["event"].get("x_f", 1e-4)))


def power_flow_gap(name: str, ref: dict) -> tuple[float, float]:
    """(MW, Mvar): the largest gap of a generator's output."""
    net = build(read_raw(path(name)))
    pf = solve(net)
    mine = {f"{b}:{i}": (p, q) for b, i, p, q in pf.gen_pq()}
    return (max(abs(mine[k][0] - p) for k, (p, _) in ref["gens"].items()),
            max(abs(mine[k][1] - q) for k, (_, q) in ref["gens"].items()))


def trajectory_gap(ref: dict, convention: str, loads: tuple[str, float] = ("z", 0.0)
                   ) -> tuple[float, float]:
    """(largest gap, largest swing) of the angles from the inertia centre, degrees, with
    the loads ``(plant.case.loads, plant.case.load_v_min)``."""
    net, pf, dyn = _load(ref, convention)
    t, delta = dy.trajectory(net, pf, dyn, _event(ref), duration=ref["t"][-1],
                             loads=load_model(net, pf, *loads))
    every = round((ref["t"][1] - ref["t"][0]) / (t[1] - t[0]))
    rel = np.degrees(relative_to_coi(delta, dyn.M)[::every])
    gaps = [np.max(np.abs(rel[:, j] - np.degrees(ref["delta_coi"][n])))
            for j, n in enumerate(dyn.name)]
    return float(max(gaps)), float(np.max(np.abs(rel)))


def modes_gap(ref: dict, key: str, convention: str) -> tuple[float, int, int]:
    """(largest gap 1/s, our eigenvalues, ANDES's): ours matched one to one."""
    net, pf, dyn = _load(ref, convention)
    ours = dy.modes(net, pf, dyn)
    theirs = np.array(ref[key]["re"]) + 1j * np.array(ref[key]["im"])
    gap = np.abs(ours[:, None] - theirs[None, :])
    rows, cols = linear_sum_assignment(gap)
    return float(np.max(gap[rows, cols])), len(ours), len(theirs)


def cct_pair(ref: dict, event_ref: dict, convention: str) -> tuple[float | None, float | None]:
    """(swingloop's CCT, ANDES's), s (None: lost at once)."""
    net, pf, dyn = _load(event_ref, convention)
    e = ref["event"]
    res = dy.cct(net, pf, dyn, _event(event_ref), duration=e["duration"], h=e["h"],
                 longest=e["longest"])
    return res.cct, ref["cct"]


def _sig(x: float) -> str:
    return f"{x:.2g}" if x < 0.01 else f"{x:.4f}".rstrip("0").rstrip(".")


def _what(dyn: dy.Dynamics) -> str:
    return dyn.kinds().replace("machines (", "machines: ").rstrip(")")


def tables() -> str:
    """The markdown of the block: four tables."""
    out: list[str] = []
    pf = json.loads((DATA / "psse_andes.json").read_text())
    out += ["Power flow, per generator:", "",
            "| case | buses | largest gap, MW | largest gap, Mvar |", "|---|---|---|---|"]
    for name, ref in sorted(pf.items()):
        if name == "wscc9/wscc9_3wxfr.raw":  # degenerate (see below): solved, not compared
            continue
        p, q = power_flow_gap(name, ref)
        out.append(f"| {name} | {len(ref['v'])} | {_sig(p)} | {_sig(q)} |")

    cl = json.loads((DATA / "classical_andes.json").read_text())
    dyn_ref = json.loads((DATA / "dynamic_andes.json").read_text())
    files: dict[str, tuple[str, str]] = {}
    for src in ("classical_andes", "dynamic_andes", "eig_andes", "zip_andes"):
        for k, v in json.loads((DATA / f"{src}.json").read_text()).items():
            files[k] = (v["raw"], v["dyr"])
    out += ["", "The cases below: files under ANDES's `cases/` folder, `swingloop:` this "
            "project's `swingloop/scenarios/cases/`, `variant:KIND:` an ANDES file with the change "
            "KIND of `tests/oracle/variants.py`, `convert:raw:` and `convert:dyr:` the "
            "RAW and DYR files `tests/oracle/convert.py` writes from an ANDES spreadsheet "
            "case (both written at run time):", "",
            "| case | RAW | DYR |", "|---|---|---|"]
    out += [f"| `{k}` | {raw} | {dyr} |" for k, (raw, dyr) in sorted(files.items())]
    out += ["", "Rotor angles from the inertia centre over 5 s after a bus fault (1.0-1.1 s) "
            "cleared by opening a branch, every machine every 20 ms:", "",
            "| case | machines and controls | event | largest gap, deg | largest angle, deg |",
            "|---|---|---|---|---|"]
    rows = [(k, v, "psse") for k, v in sorted(cl.items())]
    rows += [(k, v, "andes") for k, v in sorted(dyn_ref.items())]
    for name, ref, conv in rows:
        gap, swing = trajectory_gap(ref, conv)
        e = ref["event"]
        f, t, c = e["trip"]
        out.append(f"| `{name}` | {_what(_load(ref, conv)[2])} | bus {e['bus']}, "
                   f"{f}-{t}:{c} opened | {_sig(gap)} | {swing:.0f} |")

    out += _zip_table()

    eig = json.loads((DATA / "eig_andes.json").read_text())
    out += ["", "Eigenvalues at the power flow, each of ours matched one to one to ANDES's: "
            "the state matrix of ANDES's own residuals differentiated, and its EIG "
            "routine's (ANDES's extra eigenvalues are its BusFreq blocks at the buses no "
            "stabiliser here reads the frequency of, and ESDC2A's transducer lags, which "
            "its time domain skips):", "",
            "| case | eigenvalues: ours / ANDES's | largest gap to ANDES's equations "
            "differentiated, 1/s | to ANDES's EIG, 1/s |", "|---|---|---|---|"]
    for name, ref in sorted(cl.items()):
        if "modes" in ref:
            g, n, m = modes_gap({**ref, "eig": ref["modes"]}, "eig", "psse")
            out.append(f"| `{name}` (GENCLS) | {n} / {m} | | {_sig(g)} |")
    for name in EIG_CASES:
        ref = eig[name]
        g, n, m = modes_gap(ref, "numeric", "andes")
        gs, _, _ = modes_gap(ref, "symbolic", "andes")
        out.append(f"| `{name}` | {n} / {m} | {_sig(g)} | {_sig(gs)} |")

    out += ["", "Critical clearing time, the longest fault on a 1 ms grid after which no "
            "machine passes 180 deg from the inertia centre within 5 s:", "",
            "| case | event | swingloop, s | ANDES, s |", "|---|---|---|---|"]
    ccts = [(k, v, cl[k], "psse") for k, v in
            sorted(json.loads((DATA / "cct_andes.json").read_text()).items())]
    ccts += [(k, v, dyn_ref[k], "andes") for k, v in
             sorted(json.loads((DATA / "cct_detailed_andes.json").read_text()).items())]
    restart = json.loads((DATA / "restart_andes.json").read_text())
    for name, ref, ev, conv in ccts:
        ours, theirs = cct_pair(ref, ev, conv)
        e = ev["event"]
        f, t, c = e["trip"]
        fmt = lambda x: "lost at once" if x is None else f"{x:.3f}"  # noqa: E731
        stops = sorted(int(k) for k in ref["unfinished"])
        note = (f" (a lower bound: ANDES stops at the clearing of the "
                f"{', '.join(map(str, stops))} ms faults)" if stops and ref["cct"] is not None
                and stops[0] == round(ref["cct"] * 1e3) + 1 else "")
        if name in restart["cases"] and conv == "andes":
            note += restart_note(restart["cases"][name]["runs"])
        out.append(f"| `{name}` | bus {e['bus']}, {f}-{t}:{c} opened | {fmt(ours)} | "
                   f"{fmt(theirs)}{note} |")
    return "\n".join(out)


def restart_note(runs: list[dict]) -> str:
    """What ANDES gives restarted at the clearing (andes_restart.py): the fault it holds and
    the next one, which it loses; and what its own restart does."""
    held = max(r["ms"] for r in runs if r["restart"] and r["finished"] and not r["lost"])
    lost = min(r["ms"] for r in runs if r["restart"] and r["lost"])
    own = "".join(
        f"; its own restart of the {r['ms']} ms fault "
        + (f"leaves bus {r['v_min_bus']} at {r['v_min_after']:.0e} pu" if r["dead_bus"] else
           "does not converge" if r["lost"] is None else "holds" if not r["lost"] else "loses")
        for r in runs if not r["restart"])
    return (f"; restarted at the clearing from the post-clearing network's voltages "
            f"(`tests/oracle/andes_restart.py`) it holds the {held} ms fault and loses the "
            f"{lost} ms one: {held / 1e3:.3f}{own}")


def _zip_table() -> list[str]:
    """The trajectories with ANDES's loads away from constant impedance (andes_zip.py):
    ours with ``loads = "zip"`` and no conversion (as ANDES 2.0's time domain), then at
    the default ``load_v_min`` and with constant-admittance loads, to show what each
    costs."""
    ref_all = json.loads((DATA / "zip_andes.json").read_text())
    v_min = CaseParams.load_v_min
    out = ["", "The same with ANDES's loads held at constant power, or split into constant "
           "power, current and impedance, in the time domain (its PQ `p2p`, `p2i`, `p2z` "
           "and `q2q`, `q2i`, `q2z`; `tests/oracle/andes_zip.py`; the split case's RAW file "
           "the `zip` variant, its loads split alike), the fault through j x_f; ours with "
           "`loads = \"zip\"`, with no conversion (`load_v_min = 0`, as ANDES 2.0's time "
           f"domain), at the default `load_v_min = {v_min:g}` and as constant admittances "
           "(`z`):", "",
           "| case | loads: power, current, impedance | event | largest gap, deg: zip, no "
           f"conversion | zip, load_v_min {v_min:g} | z | largest angle, deg |",
           "|---|---|---|---|---|---|---|"]
    for name, ref in sorted(ref_all.items()):
        gap, swing = trajectory_gap(ref, "andes", ("zip", 0.0))
        conv = trajectory_gap(ref, "andes", ("zip", v_min))[0]
        z = trajectory_gap(ref, "andes")[0]
        e = ref["event"]
        f, t, c = e["trip"]
        split = "/".join(f"{x:g}" for x in ref["loads"]["p"])
        out.append(f"| `{name}` | {split} | bus {e['bus']} through j{e['x_f']:g} pu, "
                   f"{f}-{t}:{c} opened | {_sig(gap)} | {_sig(conv)} | {_sig(z)} | "
                   f"{swing:.0f} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help="rewrite docs/NETWORKS.md's block")
    a = ap.parse_args()
    text = tables()
    if a.write:
        replace_block(DOC, "validation", text)
        print(f"wrote {DOC}")
    else:
        print(text)


if __name__ == "__main__":
    main()
