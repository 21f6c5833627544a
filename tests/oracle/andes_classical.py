"""Regenerate tests/data/classical_andes.json: ANDES's classical-machine (GENCLS)
trajectories on its bundled Kundur and WECC cases, after a bus fault cleared by opening a
branch.

ANDES (GPL-3.0) is a test-time oracle only: nothing of swingloop imports it, and the case
files are read from the installed package. The DYR files' own events (ANDES 'Toggle'
records) are switched off; the event is each case's entry in EVENTS. ANDES runs its
implicit trapezoidal method at a fixed 1 ms step, with its stop on an angle separation
above 180 degrees switched off (the runs go to 5 s); loads are constant impedance (ANDES's
default). Recorded: every machine's rotor angle against the centre of inertia (rad,
weights 2 H MBASE) every 20 ms from 0 to 5 s, to 1e-8 rad; and the eigenvalues of ANDES's
linearisation at the power flow (its EIG routine), to 1e-9.

    pip install 'swingloop[oracle]'            # or: pip install andes
    python tests/oracle/andes_classical.py      # writes tests/data/classical_andes.json
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import tempfile
from pathlib import Path

import andes
import numpy as np
from variants import case_file

ROOT = Path(__file__).resolve().parents[2]
# case -> (raw, dyr, faulted bus, (from, to, circuit) opened at clearing), fault 1.0-1.1 s
# (WECC's machines are 117 degrees apart before the fault; the first WECC event swings them
# to 189 degrees and back, the second loses synchronism, in both tools alike)
EVENTS = {"kundur": ("kundur/kundur.raw", "kundur/kundur_gencls.dyr", 8, (8, 9, "1")),
          "wecc": ("wecc/wecc.raw", "wecc/wecc_gencls.dyr", 79, (77, 79, "2")),
          "wecc_unstable": ("wecc/wecc.raw", "wecc/wecc_gencls.dyr", 30, (30, 79, "1")),
          # swingloop's own IEEE 39 files (swingloop/scenarios/cases), the event of its ieee39
          # scenario
          "ieee39_swingloop": ("swingloop:ieee39.raw", "swingloop:ieee39.dyr", 21,
                               (21, 22, "1"))}
T_FAULT, T_CLEAR, DURATION, H, EVERY = 1.0, 1.1, 5.0, 1e-3, 20


_VARIANTS = tempfile.TemporaryDirectory(prefix="swingloop-variants-")


def case_path(name: str) -> str:
    """A case file: ANDES's bundled ``DIR/FILE``, ``swingloop:FILE`` of this project's
    swingloop/scenarios/cases, or ``variant:KIND:DIR/FILE`` (variants.py) or
    ``convert:WHICH:DIR/FILE``
    (convert.py) written for this run."""
    return str(case_file(name, Path(andes.__file__).parent / "cases", Path(_VARIANTS.name)))


def load(raw: str, dyr: str, **kw):
    """ANDES's system of the pair (raw, dyr), loaded with andes.load's keywords kw. The pair
    ``convert:raw:DIR/FILE``, ``convert:dyr:DIR/FILE`` is ANDES's own case FILE, loaded as
    it stands (the files convert.py writes from it are what swingloop reads); any other
    pair, a converted RAW with a variant of its DYR among them, ANDES reads as files."""
    if raw.startswith("convert:raw:") and dyr == "convert:dyr:" + raw.split(":", 2)[2]:
        return andes.load(str(Path(andes.__file__).parent / "cases" / raw.split(":", 2)[2]),
                          **kw)
    return andes.load(case_path(raw), addfile=case_path(dyr), **kw)


def line_idx(ss, f: int, t: int, ckt: str) -> str:
    """ANDES's Line idx of branch f-t, the ckt-th of its parallel circuits in file order."""
    hits = [ss.Line.idx.v[i] for i in range(ss.Line.n)
            if {ss.Line.bus1.v[i], ss.Line.bus2.v[i]} == {f, t}]
    return hits[int(ckt) - 1]


def _id(subidx) -> str:
    """The machine id as the RAW file writes it (ANDES may read '1' as the number 1.0; a
    spreadsheet case gives none, NaN, and convert.py writes '1')."""
    if subidx is None or (isinstance(subidx, float) and math.isnan(subidx)):
        return "1"
    return str(int(subidx)) if isinstance(subidx, float) and subidx == int(subidx) else \
        str(subidx).strip()


def simulate(raw: str, dyr: str, bus: int, branch: tuple[int, int, str],
             t_clear: float, config: tuple[str, ...] = (), xf: float = 1e-4) -> tuple:
    """(system, t, angles from the inertia centre) of ANDES's run: the fault at ``bus``
    through j ``xf`` pu from T_FAULT to ``t_clear`` (none when they are equal), ``branch``
    opened at ``t_clear``, the case's own events off, DURATION s at a fixed H step;
    ``config``: ANDES config options besides those (``"PQ.p2p=1"``)."""
    ss = prepared(raw, dyr, bus, branch, t_clear, config, xf)
    ss.TDS.run()
    _, rel = angles(ss, np.asarray(ss.dae.ts.x))
    return ss, np.asarray(ss.dae.ts.t), rel


def prepared(raw: str, dyr: str, bus: int, branch: tuple[int, int, str], t_clear: float,
             config: tuple[str, ...] = (), xf: float = 1e-4, tf: float = DURATION):
    """ANDES's system of :func:`simulate`, set up and its power flow solved, its time
    domain not yet run (to ``tf`` s when it is)."""
    ss = load(raw, dyr, setup=False, no_output=True, default_config=True,
              config_option=["PFlow.tol=1e-12", "TDS.tstep=0.001", "TDS.fixt=1",
                             "TDS.shrinkt=0", "TDS.tol=1e-10", f"TDS.tf={tf:g}",
                             "TDS.criteria=0", *config])
    own = list(ss.Toggle.idx.v) if ss.Toggle.n else []
    if t_clear > T_FAULT:
        ss.add("Fault", {"bus": bus, "tf": T_FAULT, "tc": t_clear, "xf": xf, "rf": 0.0})
    ss.add("Toggle", {"model": "Line", "dev": line_idx(ss, *branch), "t": t_clear})
    ss.setup()
    for idx in own:
        ss.Toggle.set_status(idx, 0)
    ss.PFlow.run()
    return ss


MACHINE_MODELS = ("GENCLS", "GENROU")


def angles(ss, x: np.ndarray) -> tuple[list[str], np.ndarray]:
    """("BUS:ID" per machine, the machines' angles from the inertia centre, weights 2 H
    MBASE, a column each) of the states x, over every machine model of the case."""
    names, cols, w = [], [], []
    for model in MACHINE_MODELS:
        m = getattr(ss, model)
        if not m.n:
            continue
        cols.append(x[:, m.delta.a])
        w.append(np.asarray(m.M.vin) * m.Sn.v)  # 2 H on the machine base, times MBASE
        names += [f"{int(b)}:{_id(i)}" for b, i in zip(ss.StaticGen.get("bus", m.gen.v),
                                                       ss.StaticGen.get("subidx", m.gen.v),
                                                       strict=True)]
    delta, weight = np.hstack(cols), np.concatenate(w)
    return names, delta - (delta @ weight / weight.sum())[:, None]


def run(raw: str, dyr: str, bus: int, branch: tuple[int, int, str],
        config: tuple[str, ...] = (), xf: float = 1e-4) -> dict:
    ss, t, rel = simulate(raw, dyr, bus, branch, T_CLEAR, config, xf)
    if t[-1] < DURATION - H / 2:  # never interpolate past where ANDES stopped
        raise SystemExit(f"ANDES stopped at t = {t[-1]:.4f} s on {raw}")
    grid = np.arange(0, round(DURATION / H) + 1, EVERY) * H
    cols = [np.interp(grid, t, rel[:, j]) for j in range(rel.shape[1])]
    names, _ = angles(ss, np.asarray(ss.dae.ts.x)[:1])
    return {"andes": andes.__version__, "t": grid.tolist(), "raw": raw, "dyr": dyr,
            "delta_coi": {n: np.round(c, 8).tolist() for n, c in zip(names, cols, strict=True)},
            "event": {"bus": bus, "trip": list(branch), "t_fault": T_FAULT,
                      "t_clear": T_CLEAR}}


def modes(raw: str, dyr: str) -> dict:
    """ANDES's small-signal eigenvalues of the case before any event."""
    ss = load(raw, dyr, setup=True, no_output=True, default_config=True,
              config_option=["PFlow.tol=1e-12"])
    ss.PFlow.run()
    ss.EIG.run()
    mu = np.asarray(ss.EIG.mu, complex)
    mu = mu[np.lexsort((mu.real, mu.imag))]
    return {"re": np.round(mu.real, 9).tolist(), "im": np.round(mu.imag, 9).tolist()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "data" /
                    "classical_andes.json")
    ap.add_argument("--only", choices=sorted(EVENTS),
                    help="rerun one case and update its entry in --out")
    a = ap.parse_args()
    andes.config_logger(stream_level=logging.ERROR)
    names = [a.only] if a.only else list(EVENTS)
    out = json.loads(a.out.read_text()) if a.only and a.out.exists() else {}
    out |= {k: run(*EVENTS[k]) | {"modes": modes(*EVENTS[k][:2])} for k in names}
    a.out.write_text(json.dumps(out, sort_keys=True) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
