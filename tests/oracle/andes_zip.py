"""Regenerate tests/data/zip_andes.json: ANDES's trajectories of its bundled cases with the
loads held at constant power (or a mix of constant power, current and impedance) in the
time domain, after a bus fault (through a reactance) cleared by opening a branch.

As andes_dynamic.py (whose runs this reuses), but ANDES's PQ model configured away from its
default (all constant impedance in the time domain): ``PQ.p2p``, ``p2i``, ``p2z`` split
each load's active power, at its power-flow value, into constant power, current and
impedance (``q2q``, ``q2i``, ``q2z`` the reactive). ANDES 2.0's PQ switches a load to an
impedance outside [vmin, vmax] in the power flow only (``pq2z``): its time-domain equation
has no threshold, so swingloop is compared with ``loads = "zip"`` and ``load_v_min = 0``
(no conversion; docs/MODEL.md, "Loads"). ANDES reads a
RAW load as one constant-power load at the stored bus voltage (PL + IP V + YP V^2): the
bundled cases' loads have PL and QL only, so the two tools start from the same loads; the
``zip`` variant of a RAW file (variants.py) splits them into the three parts at the
solved voltages it stores, and ANDES's PQ is given the same split.

    python tests/oracle/andes_zip.py      # writes tests/data/zip_andes.json
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import andes
from andes_classical import run
from variants import ZIP_SHARES

ROOT = Path(__file__).resolve().parents[2]
# the load split per case: ANDES's PQ config and, as fractions, what the RAW variant
# swingloop reads holds (constant power, current, impedance; P then Q)
SPLITS = {"p": ((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)), "zip": (ZIP_SHARES, ZIP_SHARES)}
# case -> (raw, dyr, faulted bus, its fault reactance x_f pu, (from, to, circuit) opened
# at clearing, split), fault 1.0-1.1 s. Through j0.3 pu: with every load at constant power
# a bolted fault (or j0.2) leaves the network no solution within 0.1 s, in ANDES (its
# Newton stops) and in swingloop (its solution stops at the same instant, 1.071 s)
EVENTS = {"ieee14_p": ("ieee14/ieee14.raw", "ieee14/ieee14.dyr", 2, 0.3, (2, 4, "1"), "p"),
          # the RAW file's loads split into the three parts (variants.py), ANDES's PQ the
          # same split: constant current and impedance checked too
          "ieee14_zip": ("variant:zip:ieee14/ieee14.raw", "ieee14/ieee14.dyr", 2, 0.3,
                         (2, 4, "1"), "zip")}


def config(split: str) -> tuple[str, ...]:
    """ANDES's PQ options for a split of :data:`SPLITS`."""
    (pp, pi, pz), (qp, qi, qz) = SPLITS[split]
    return (f"PQ.p2p={pp:g}", f"PQ.p2i={pi:g}", f"PQ.p2z={pz:g}", f"PQ.q2q={qp:g}",
            f"PQ.q2i={qi:g}", f"PQ.q2z={qz:g}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "data" / "zip_andes.json")
    ap.add_argument("--only", nargs="*", choices=sorted(EVENTS), metavar="CASE",
                    help="rerun these cases and update their entries in --out")
    a = ap.parse_args()
    andes.config_logger(stream_level=logging.ERROR)
    out = json.loads(a.out.read_text()) if a.only and a.out.exists() else {}
    for k, (raw, dyr, bus, xf, branch, split) in EVENTS.items():
        if a.only and k not in a.only:
            continue
        ref = run(raw, dyr, bus, branch, config(split), xf)
        ref["event"]["x_f"] = xf
        out[k] = ref | {
            "loads": {"split": split, "p": list(SPLITS[split][0]),
                      "q": list(SPLITS[split][1]), "andes_config": list(config(split))}}
    a.out.write_text(json.dumps(out, sort_keys=True) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
