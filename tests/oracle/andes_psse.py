"""Regenerate tests/data/psse_andes.json: ANDES's power flow on its own bundled RAW cases.

ANDES (GPL-3.0) is a test-time oracle only: nothing of swingloop imports it, and its case
files are read from the installed package, never copied. For each case this records ANDES's
solved bus voltages (magnitude pu, angle rad, by bus number) and each generator's P and Q
(MW, Mvar, by bus number and id), with ANDES's own tolerance and iteration count.

    pip install 'swingloop[oracle]'      # or: pip install andes
    python tests/oracle/andes_psse.py     # writes tests/data/psse_andes.json (~1 min)

``tests/test_psse.py`` compares swingloop's reader and Newton-Raphson power flow with the
file; its ``slow`` test reruns this script and compares the fresh numbers with the committed.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import andes

ROOT = Path(__file__).resolve().parents[2]
# convert:raw:DIR/FILE: ANDES's spreadsheet case FILE, solved by ANDES as it stands (its
# RAW conversion, tests/oracle/convert.py, is what swingloop solves)
CASES = ["ieee14/ieee14.raw", "ieee39/ieee39.raw", "kundur/kundur.raw", "npcc/npcc.raw",
         "wecc/wecc.raw", "wscc9/wscc9.raw", "wscc9/wscc9_3wxfr.raw",
         "convert:raw:ieee39/ieee39_full.xlsx"]


def case_path(name: str) -> Path:
    """ANDES's bundled case file of ``DIR/FILE`` or of ``convert:raw:DIR/FILE``."""
    return Path(andes.__file__).parent / "cases" / name.removeprefix("convert:raw:")


def _id(subidx) -> str:
    """The generator's id as the RAW file (or convert.py, for a spreadsheet's none) has it."""
    return "1" if subidx is None or subidx != subidx else str(subidx).strip()


def solve(name: str) -> dict:
    ss = andes.load(str(case_path(name)), setup=True, no_output=True, default_config=True,
                    config_option=["PFlow.tol=1e-12", "PFlow.max_iter=50"])
    ss.PFlow.run()
    if not ss.PFlow.converged:
        raise SystemExit(f"ANDES's power flow did not converge on {name}")
    sb = ss.config.mva
    gens = {}
    for model in (ss.PV, ss.Slack):
        for i in range(model.n):
            if model.u.v[i] != 1:
                continue
            key = f"{model.bus.v[i]}:{_id(model.subidx.v[i])}"
            gens[key] = [float(model.p.v[i] * sb), float(model.q.v[i] * sb)]
    return {"andes": andes.__version__, "iterations": int(ss.PFlow.niter),
            "v": {str(b): float(v) for b, v in zip(ss.Bus.idx.v, ss.Bus.v.v, strict=True)},
            "a": {str(b): float(a) for b, a in zip(ss.Bus.idx.v, ss.Bus.a.v, strict=True)},
            "gens": gens}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "data" / "psse_andes.json")
    a = ap.parse_args()
    logging.getLogger("andes").setLevel(logging.ERROR)
    andes.config_logger(stream_level=logging.ERROR)
    out = {name: solve(name) for name in CASES}
    a.out.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
