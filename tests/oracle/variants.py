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
    signals  the stabilisers' other inputs: every IEEEST as in ``ieeest`` with IC = 2 (bus
             frequency), every ST2CUT's first input ICS1 = 4 (accelerating power)
    zip      (a RAW file) every load's PL + jQL split into constant power, current and
             admittance, the shares of ZIP_SHARES (0.4, 0.3, 0.3) of its power at the bus's
             stored voltage, and every bus's stored voltage VM, VA made swingloop's power
             flow solution of the file as it was: so both tools solve to the same point,
             where the loads draw PL + jQL as before (ANDES reads a RAW load as constant
             power at the stored voltage)
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path

from swingloop.pssenet.network import build
from swingloop.pssenet.powerflow import solve
from swingloop.pssenet.raw import read_raw

try:  # as the oracle scripts import it (tests/oracle on the path), or as tests.oracle
    import convert
except ImportError:
    from tests.oracle import convert

ZIP_SHARES = (0.4, 0.3, 0.3)  # the zip variant's constant power, current and admittance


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


def _signals(record: str) -> str:
    record = _ieeest(record)
    for model, at in (("IEEEST", "2"), ("ST2CUT", "4")):
        head = re.match(rf"(\s*\d+\s+'{model}'\s+\S+\s+)(\S+)", record)
        if head is not None:
            return f"{head.group(1)}{at}{record[head.end():]}"
    return record


CHANGES: dict[str, Callable[[str], str]] = {"sexs": _sexs, "ieeest": _ieeest,
                                            "signals": _signals}


ROOT = Path(__file__).resolve().parents[2]


def case_file(name: str, cases: Path, out_dir: Path) -> Path:
    """An oracle's case file: ANDES's bundled ``DIR/FILE`` (under ``cases``),
    ``swingloop:FILE`` (this project's swingloop/scenarios/cases), a variant of an ANDES file
    (``variant:KIND:DIR/FILE``) or a conversion of one (``convert:WHICH:DIR/FILE``,
    convert.py), these two written into ``out_dir``."""
    if name.startswith("swingloop:"):
        return ROOT / "swingloop" / "scenarios" / "cases" / name.split(":", 1)[1]
    if name.startswith(("variant:", "convert:")):
        return materialise(name, cases, out_dir)
    return cases / name


def _block_end(line: str) -> bool:
    return re.match(r"\s*0\s*(/|$)", line) is not None


def _zip(text: str, path: Path) -> str:
    """The zip variant of the RAW file at ``path`` (its text): the module docstring."""
    net = build(read_raw(path))
    pf = solve(net, tol=1e-12)
    v = {int(n): complex(pf.V[i]) for i, n in enumerate(net.numbers)}
    lines = text.splitlines()
    out, block = lines[:3], 0  # the header; then block 0 the buses, 1 the loads
    for line in lines[3:]:
        if block > 1 or _block_end(line):
            block += _block_end(line) and block <= 1
            out.append(line)
            continue
        f = line.split(",")
        vk = v[int(f[0])]
        if block == 0:
            f[7], f[8] = f"{abs(vk):.12f}", f"{math.degrees(math.atan2(vk.imag, vk.real)):.10f}"
        else:
            p, q = float(f[5]), float(f[6])
            a, b, c = ZIP_SHARES
            m = abs(vk)
            f[5:11] = [f"{x:.10f}" for x in (a * p, a * q, b * p / m, b * q / m,
                                             c * p / m ** 2, -c * q / m ** 2)]
        out.append(",".join(f))
    return "\n".join(out) + "\n"


WHOLE: dict[str, Callable[[str, Path], str]] = {"zip": _zip}  # changes of a whole file


def materialise(name: str, cases: Path, out_dir: Path) -> Path:
    """The file of the variant ``name`` (``variant:KIND:DIR/FILE``), or of the converted
    ``convert:WHICH:DIR/FILE``, written into out_dir."""
    if name.startswith("convert:"):
        return convert.materialise(name, cases, out_dir)
    _, kind, rel = name.split(":", 2)
    src = materialise(rel, cases, out_dir) if rel.startswith("convert:") else cases / rel
    text = src.read_text(encoding="latin-1")
    out = out_dir / f"{src.stem}_{kind}{src.suffix}"
    if kind in WHOLE:
        out.write_text(WHOLE[kind](text, src), encoding="latin-1")
    else:
        out.write_text("/".join(CHANGES[kind](r) for r in text.split("/")),
                       encoding="latin-1")
    return out
