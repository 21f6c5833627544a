"""Cases derived from ANDES's bundled ones, for models no bundled case uses: written at
test time from the installed package's files (never committed), the same way by the oracle
scripts and the tests. A name ``variant:KIND:DIR/FILE`` is FILE of ANDES's cases with the
change KIND made to it; FILE may itself be a converted one, ``convert:dyr:DIR/FILE``
(convert.py: a spreadsheet case as RAW and DYR files), and :func:`materialise` writes
``convert:`` names too.

    sexs     every EXDC2 record replaced by a SEXS (T_A/T_B 0.1, T_B 10 s, K 100, T_E 0.05 s,
             E_FD within [0, 5])
    ieeest   every IEEEST record's filters made live (the bundled ones are all pass-through
             or a lag): A1..A6 = 0.05, 4e-4, 0.03, 2e-4, 0.02, 5e-5 (s, s^2), T1, T2 =
             0.15, 0.05 s, the rest as it was. ANDES's linearisation freezes IEEEST's
             second-order lead-lag when A3..A6 are all zero (its time domain does not), so
             its eigenvalues are compared on this variant
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

try:  # as the oracle scripts import it (tests/oracle on the path), or as tests.oracle
    import convert
except ImportError:
    from tests.oracle import convert


def _sexs(record: str) -> str:
    m = re.match(r"(\s*)(\d+)\s+'EXDC2\s*'\s+(\S+)", record)
    if m is None:
        return record
    return f"{m.group(1)}{m.group(2)} 'SEXS' {m.group(3)}  0.1  10.0  100.0  0.05  0.0  5.0 "


def _ieeest(record: str) -> str:
    head = re.match(r"(\s*\d+\s+'IEEEST'\s+\S+)", record)
    if head is None:
        return record
    v = record[head.end():].split()  # IC IB A1..A6 T1..T6 KS LSMAX LSMIN VCU VCL
    v[2:10] = ["0.05", "4e-4", "0.03", "2e-4", "0.02", "5e-5", "0.15", "0.05"]
    return f"{head.group(1)} {' '.join(v)} "


CHANGES: dict[str, Callable[[str], str]] = {"sexs": _sexs, "ieeest": _ieeest}


def materialise(name: str, cases: Path, out_dir: Path) -> Path:
    """The file of the variant ``name`` (``variant:KIND:DIR/FILE``), or of the converted
    ``convert:WHICH:DIR/FILE``, written into out_dir."""
    if name.startswith("convert:"):
        return convert.materialise(name, cases, out_dir)
    _, kind, rel = name.split(":", 2)
    src = materialise(rel, cases, out_dir) if rel.startswith("convert:") else cases / rel
    records = src.read_text(encoding="latin-1").split("/")
    out = out_dir / f"{src.stem}_{kind}{src.suffix}"
    out.write_text("/".join(CHANGES[kind](r) for r in records), encoding="latin-1")
    return out
