"""Regenerate tests/data/dynamic_andes.json: ANDES's trajectories of its bundled cases whose
every machine and control swingloop simulates in detail (GENROU and GENCLS machines; EXDC2,
IEEEX1, ESDC2A, EXST1 and ESST3A exciters; TGOV1 and IEEEG1 governors; IEEEST and ST2CUT
stabilisers), after a bus fault cleared by opening a branch.

As andes_classical.py (whose runs this reuses): ANDES (GPL-3.0) a test-time oracle only,
its case files read from the installed package, the DYR files' own events off, its
implicit trapezoidal method at a fixed 1 ms step (NPCC rerun at 0.25 ms moved no angle by
more than 0.0024 degree), the fault from 1.0 to 1.1 s, constant-impedance loads; recorded:
every machine's angle against the centre of inertia every 20 ms from 0 to 5 s, to 1e-8 rad.
ANDES reads four models otherwise than PSS/E's library (EXDC2's regulator limits
constant, IEEEG1's valve rate limits on the system base, ESDC2A without its transducer
lag, ESST3A's V_E from the current on the system base), so swingloop is compared with
``convention = "andes"``.

    python tests/oracle/andes_dynamic.py      # writes tests/data/dynamic_andes.json
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import andes
from andes_classical import run

ROOT = Path(__file__).resolve().parents[2]
# case -> (raw, dyr, faulted bus, (from, to, circuit) opened at clearing), fault 1.0-1.1 s
EVENTS = {"kundur_full": ("kundur/kundur.raw", "kundur/kundur_full.dyr", 8, (8, 9, "1")),
          # 48 machines, 24 IEEEX1 regulators of which a dozen reach their limits
          "npcc_full": ("npcc/npcc.raw", "npcc/npcc_full.dyr", 45, (45, 46, "1")),
          "ieee14": ("ieee14/ieee14.raw", "ieee14/ieee14.dyr", 2, (2, 4, "1")),
          # 29 machines swinging 87 degrees apart, every kind of control
          "wecc_full": ("wecc/wecc.raw", "wecc/wecc_full.dyr", 79, (77, 79, "2")),
          # Kundur's full case with SEXS exciters (no bundled case has SEXS; variants.py)
          "kundur_sexs": ("kundur/kundur.raw", "variant:sexs:kundur/kundur_full.dyr", 8,
                          (8, 9, "1")),
          # IEEE 14 and WECC with their IEEEST filters live (variants.py)
          "ieee14_ieeest": ("ieee14/ieee14.raw", "variant:ieeest:ieee14/ieee14.dyr", 2,
                            (2, 4, "1")),
          "wecc_ieeest": ("wecc/wecc.raw", "variant:ieeest:wecc/wecc_full.dyr", 79,
                          (77, 79, "2")),
          # IEEE 14 with its stabilisers on the bus frequency and the accelerating power
          "ieee14_signals": ("ieee14/ieee14.raw", "variant:signals:ieee14/ieee14.dyr", 2,
                             (2, 4, "1")),
          # our own files of Kundur's system (swingloop/scenarios/cases: GENROU, SEXS, TGOV1), the
          # twoarea scenarios' event
          "kundur_swingloop": ("swingloop:kundur.raw", "swingloop:kundur_full.dyr", 7,
                               (7, 8, "1")),
          # ANDES's spreadsheet IEEE 39 (GENROU, IEEEX1, TGOV1N, IEEEST on the electrical
          # power), run by ANDES as it stands; swingloop reads its RAW/DYR conversion
          # (convert.py)
          "ieee39_full": ("convert:raw:ieee39/ieee39_full.xlsx",
                          "convert:dyr:ieee39/ieee39_full.xlsx", 16, (16, 17, "1")),
          # its IEEEST filters live (variants.py), for the eigenvalues
          "ieee39_full_ieeest": ("convert:raw:ieee39/ieee39_full.xlsx",
                                 "variant:ieeest:convert:dyr:ieee39/ieee39_full.xlsx", 16,
                                 (16, 17, "1"))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "data" /
                    "dynamic_andes.json")
    ap.add_argument("--only", nargs="*", choices=sorted(EVENTS), metavar="CASE",
                    help="rerun these cases and update their entries in --out")
    a = ap.parse_args()
    andes.config_logger(stream_level=logging.ERROR)
    out = json.loads(a.out.read_text()) if a.only and a.out.exists() else {}
    out |= {k: run(*v) for k, v in EVENTS.items() if not a.only or k in a.only}
    a.out.write_text(json.dumps(out, sort_keys=True) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
