"""ANDES's spreadsheet cases as PSS/E RAW (revision 33) and DYR files, written at test time:
swingloop reads only RAW and DYR, and ANDES's ``ieee39/ieee39_full.xlsx`` (GENROU, IEEEX1,
TGOV1N, IEEEST) is a spreadsheet. A name ``convert:raw:DIR/FILE`` or ``convert:dyr:DIR/FILE``
is the RAW or the DYR file converted from FILE of ANDES's cases, which ANDES (GPL-3.0, a
test-time oracle only) loads and sets up; the files go to a temporary directory, never into
the repository.

What is written, and from which of ANDES's values (``v`` on the system base after its
set-up, ``vin`` as the spreadsheet gives it, on the device's own base):

- buses: number, name, base kV (Vn), type (1, 2 at a PV generator, 3 at the Slack), area,
  zone, the stored voltage (v0, pu; a0, rad, as degrees; the Slack's own a0 at its bus);
- loads (PQ): PL + jQL = (p0 + j q0) SBASE MW/Mvar, constant power, as ANDES's power flow
  has them (both tools turn them into constant admittances for the time domain);
- fixed shunts: GL + jBL = (g + j b) SBASE at 1 pu (ANDES's b > 0 is capacitive, as BL);
- generators (PV, Slack): PG, QG, QT/QB, PT/PB = the per-unit values times SBASE, VS = v0,
  MBASE = Sn, ZR + jZX = ra + j xs on MBASE, one generator per bus, id ``1``;
- lines (Line with unit ratio and no phase shift): R, X, B on the system base, the line
  shunts GI + jBI = g1 + g/2 + j b1 (ANDES splits its g between the ends as it does b),
  GJ + jBJ likewise; parallel circuits numbered 1, 2, ... in ANDES's order;
- transformers (any other Line): CW = CZ = CM = 1, R1-2 + jX1-2 on the system base,
  WINDV1 = tap at the first bus, ANG1 = phi (deg), WINDV2 = 1. ANDES puts a transformer's
  shunts inside its ratio and PSS/E's MAG1/MAG2 outside, so a transformer with any shunt is
  refused rather than written otherwise;
- GENROU: Td10 Td20 Tq10 Tq20, H = M/2 (ANDES's M is 2H), D, Xd Xq Xd1 Xq1 Xd2 Xl, S10
  S12, all on Sn (``vin``); ANDES's own ra must be its generator's (PSS/E takes it from ZR)
  and its xq2 its xd2 (PSS/E's GENROU has one subtransient reactance);
- IEEEX1: TR KA TA TB TC VRMAX VRMIN KE TE KF1 TF1, SWITCH 0, E1 SE1 E2 SE2;
- TGOV1N as TGOV1: R T1 VMAX VMIN T2 T3 Dt on the turbine base (Tn, or Sn where Tn is 0).
  ANDES's TGOV1N (andes/models/governor/tgov1.py, TGOV1NModel) differs from its TGOV1
  only in where pref and paux enter: TGOV1 has pref = R tm0 and P_d = (pref + paux -
  w_d) / R, TGOV1N pref = tm0 and P_d = pref + paux - w_d / R; with paux = 0 and pref held
  at its initial value (no AGC, no scheduling in these runs) both are tm0 - w_d / R, the
  same model. wref0 must be 1;
- IEEEST: IC = MODE, IB = busr (0: the machine's own bus), A1..A6, T1..T6, KS, LSMAX,
  LSMIN, VCU, VCL.

Left out: BusFreq (a measurement the stabilisers carry, read only for MODE 2; swingloop
computes no bus frequency), ACEc (an area control error measured from a BusFreq, which
feeds nothing in the case: no AGC reads it) and the Toggler (a machine trip at 12 s,
switched off in the spreadsheet, u = 0, and past the 5 s runs). Any other device with
entries, or a model's entry off (u = 0), is refused with its name.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from pathlib import Path

from swingloop.bus.errors import CaseError

# what the converter writes, and what it may leave out (see the module's docstring)
WRITTEN = ("Bus", "PQ", "Shunt", "PV", "Slack", "Line", "GENROU", "IEEEX1", "TGOV1N",
           "IEEEST")
LEFT_OUT = ("BusFreq", "ACEc", "Toggle", "Area")

_DONE: dict[tuple[Path, Path], tuple[Path, Path]] = {}


def _in(param, i: int) -> float:
    """The parameter's i-th value as the case gives it (its own base)."""
    vin = getattr(param, "vin", None)
    return float((param.v if vin is None else vin)[i])


def _check(ss) -> None:
    for name, m in ss.models.items():
        if m.n and name not in WRITTEN + LEFT_OUT:
            raise CaseError(f"{name} ({m.n}) has no RAW/DYR counterpart written here")
    for name in WRITTEN:
        m = getattr(ss, name)
        off = [m.idx.v[i] for i in range(m.n) if m.u.v[i] != 1]
        if off:
            raise CaseError(f"{name} {off} off (u = 0): not written")


def _buses(ss) -> list[str]:
    kind = dict.fromkeys(ss.Bus.idx.v, 1) | dict.fromkeys(ss.PV.bus.v, 2) | \
        dict.fromkeys(ss.Slack.bus.v, 3)
    slack_a = dict(zip(ss.Slack.bus.v, ss.Slack.a0.v, strict=True))
    b = ss.Bus
    return [f"{n}, '{b.name.v[i]}', {b.Vn.v[i]:.6g}, {kind[n]}, {b.area.v[i] or 1}, "
            f"{b.zone.v[i] or 1}, 1, {b.v0.v[i]:.10g}, "
            f"{math.degrees(slack_a.get(n, b.a0.v[i])):.10g}, 1.1, 0.9, 1.1, 0.9"
            for i, n in enumerate(b.idx.v)]


def _loads_shunts(ss, sb: float) -> tuple[list[str], list[str]]:
    q, s = ss.PQ, ss.Shunt
    loads = [f"{q.bus.v[i]}, '{k + 1}', 1, 1, 1, {q.p0.v[i] * sb:.10g}, {q.q0.v[i] * sb:.10g}"
             ", 0, 0, 0, 0, 1, 1, 0" for i, k in zip(range(q.n), _circuits(q.bus.v), strict=True)]
    shunts = [f"{s.bus.v[i]}, '{k + 1}', 1, {s.g.v[i] * sb:.10g}, {s.b.v[i] * sb:.10g}"
              for i, k in zip(range(s.n), _circuits(s.bus.v), strict=True)]
    return loads, shunts


def _circuits(keys) -> list[int]:
    """The 0-based count of each key's earlier occurrences (parallel devices)."""
    seen: Counter = Counter()
    out = []
    for k in keys:
        out.append(seen[k])
        seen[k] += 1
    return out


def _generators(ss, sb: float) -> list[str]:
    out, buses = [], []
    for m in (ss.PV, ss.Slack):
        for i in range(m.n):
            buses.append(m.bus.v[i])
            out.append(f"{m.bus.v[i]}, '1', {m.p0.v[i] * sb:.10g}, {m.q0.v[i] * sb:.10g}, "
                       f"{m.qmax.v[i] * sb:.10g}, {m.qmin.v[i] * sb:.10g}, "
                       f"{m.v0.v[i]:.10g}, 0, {m.Sn.v[i]:.10g}, {_in(m.ra, i):.10g}, "
                       f"{_in(m.xs, i):.10g}, 0, 0, 1, 1, 100, {m.pmax.v[i] * sb:.10g}, "
                       f"{m.pmin.v[i] * sb:.10g}")
    if len(set(buses)) != len(buses):
        raise CaseError(f"two generators at one bus ({buses}): one per bus is written")
    return out


def _branches(ss) -> tuple[list[str], list[str]]:
    L = ss.Line
    lines, xfs = [], []
    ckt = _circuits([frozenset((L.bus1.v[i], L.bus2.v[i])) for i in range(L.n)])
    for i in range(L.n):
        f, t, c = L.bus1.v[i], L.bus2.v[i], ckt[i] + 1
        r, x, b, g = L.r.v[i], L.x.v[i], L.b.v[i], L.g.v[i]
        g1, b1, g2, b2 = L.g1.v[i], L.b1.v[i], L.g2.v[i], L.b2.v[i]
        if not L.trans.v[i] and L.tap.v[i] == 1.0 and L.phi.v[i] == 0.0:
            lines.append(f"{f}, {t}, '{c}', {r:.10g}, {x:.10g}, {b:.10g}, 0, 0, 0, "
                         f"{g1 + g / 2:.10g}, {b1:.10g}, {g2 + g / 2:.10g}, {b2:.10g}, 1, 1, "
                         "0, 1, 1")
            continue
        if any((b, g, g1, b1, g2, b2)):
            raise CaseError(f"Line {L.idx.v[i]} ({f}-{t}): a transformer with shunts, "
                            "which ANDES puts inside its ratio and PSS/E outside")
        # the fields after those read (ratings, control codes) as PSS/E writes them unused
        xfs += [f"{f}, {t}, 0, '{c}', 1, 1, 1, 0, 0, 2, '', 1, 1, 1, ''",
                f"{r:.10g}, {x:.10g}, {ss.config.mva:g}",
                f"{L.tap.v[i]:.10g}, 0, {math.degrees(L.phi.v[i]):.10g}, 0, 0, 0, 0, 0, "
                "1.1, 0.9, 1.1, 0.9, 33, 0, 0, 0, 0",
                "1, 0"]
    return lines, xfs


def raw_text(ss) -> str:
    """The RAW (revision 33) text of ANDES's set-up system ``ss``."""
    sb = float(ss.config.mva)
    loads, shunts = _loads_shunts(ss, sb)
    lines, xfs = _branches(ss)
    areas = [f"{a}, 0, 0, 10, '{n}'" for a, n in zip(ss.Area.idx.v, ss.Area.name.v,
                                                    strict=True)]
    blocks = [_buses(ss), loads, shunts, _generators(ss, sb), lines, xfs, areas]
    head = [f"0, {sb:g}, 33, 0, 1, {ss.config.freq:g}  / converted from ANDES's case",
            "written by tests/oracle/convert.py at test time", "from ANDES's spreadsheet"]
    end = "0 / end of block"  # ANDES's reader ends a block at "0 " only
    body = [line for block in blocks for line in (*block, end)]
    # two-terminal dc, VSC dc, impedance correction, multi-terminal dc, multi-section line,
    # zone, inter-area, owner, FACTS, switched shunt, GNE, induction machine: none
    return "\n".join(head + body + [end] * 12 + ["Q", ""])


def _genrou(ss) -> dict[str, tuple[int, str]]:
    """Each GENROU's DYR record, by its idx: (bus, record)."""
    g, out = ss.GENROU, {}
    gen_ra = dict(zip(ss.StaticGen.get("idx", g.gen.v), ss.StaticGen.get("ra", g.gen.v),
                      strict=True))
    vn = dict(zip(ss.Bus.idx.v, ss.Bus.Vn.v, strict=True))
    for i in range(g.n):
        where = f"GENROU {g.idx.v[i]}"
        if abs(_in(g.ra, i) - gen_ra[g.gen.v[i]]) > 1e-12 or _in(g.xq2, i) != _in(g.xd2, i):
            raise CaseError(f"{where}: ra not its generator's, or xq2 != xd2")
        if g.Vn.v[i] != vn[g.bus.v[i]] or _in(g.kp, i) or _in(g.kw, i):
            raise CaseError(f"{where}: Vn not its bus's, or kp/kw not zero")
        v = [_in(g.Td10, i), _in(g.Td20, i), _in(g.Tq10, i), _in(g.Tq20, i),
             _in(g.M, i) / 2, _in(g.D, i), _in(g.xd, i), _in(g.xq, i), _in(g.xd1, i),
             _in(g.xq1, i), _in(g.xd2, i), _in(g.xl, i), _in(g.S10, i), _in(g.S12, i)]
        out[g.idx.v[i]] = (int(g.bus.v[i]), f"{int(g.bus.v[i])} 'GENROU' 1 " + _nums(v))
    return out


def _nums(v: list[float]) -> str:
    return " ".join(f"{x:.10g}" for x in v) + " /"


def _controls(ss, machines: dict[str, tuple[int, str]]) -> list[str]:
    out = []
    e = ss.IEEEX1
    for i in range(e.n):
        v = [_in(getattr(e, k), i) for k in ("TR", "KA", "TA", "TB", "TC", "VRMAX", "VRMIN",
                                               "KE", "TE", "KF1", "TF1")]
        v += [0.0] + [_in(getattr(e, k), i) for k in ("E1", "SE1", "E2", "SE2")]
        out.append(f"{machines[e.syn.v[i]][0]} 'IEEEX1' 1 " + _nums(v))
    t = ss.TGOV1N
    for i in range(t.n):
        if t.wref0.v[i] != 1.0:
            raise CaseError(f"TGOV1N {t.idx.v[i]}: wref0 = {t.wref0.v[i]:g}, not 1")
        v = [_in(getattr(t, k), i) for k in ("R", "T1", "VMAX", "VMIN", "T2", "T3", "Dt")]
        out.append(f"{machines[t.syn.v[i]][0]} 'TGOV1' 1 " + _nums(v))
    s = ss.IEEEST
    exc_syn = dict(zip(e.idx.v, e.syn.v, strict=True))
    for i in range(s.n):
        ib = 0 if s.busr.v[i] is None else int(s.busr.v[i])
        v = [_in(s.MODE, i), ib] + [_in(getattr(s, k), i) for k in (
            "A1", "A2", "A3", "A4", "A5", "A6", "T1", "T2", "T3", "T4", "T5", "T6", "KS",
            "LSMAX", "LSMIN", "VCU", "VCL")]
        out.append(f"{machines[exc_syn[s.avr.v[i]]][0]} 'IEEEST' 1 " + _nums(v))
    return out


def dyr_text(ss) -> str:
    """The DYR text of ANDES's set-up system ``ss``: machines, then their controls."""
    machines = _genrou(ss)
    return "\n".join([rec for _, rec in machines.values()] + _controls(ss, machines)) + "\n"


def convert(case: Path, out_dir: Path) -> tuple[Path, Path]:
    """(RAW, DYR) converted from ANDES's case file ``case``, written into out_dir once per
    process."""
    key = (case, out_dir)
    if key not in _DONE:
        import andes

        andes.config_logger(stream_level=logging.ERROR)
        ss = andes.load(str(case), setup=True, no_output=True, default_config=True)
        if ss is None:
            raise CaseError(f"{case}: ANDES cannot load it")
        _check(ss)
        raw, dyr = out_dir / f"{case.stem}.raw", out_dir / f"{case.stem}.dyr"
        raw.write_text(raw_text(ss), encoding="latin-1")
        dyr.write_text(dyr_text(ss), encoding="latin-1")
        _DONE[key] = (raw, dyr)
    return _DONE[key]


def materialise(name: str, cases: Path, out_dir: Path) -> Path:
    """The file of ``convert:raw:DIR/FILE`` or ``convert:dyr:DIR/FILE``, written into
    out_dir."""
    _, which, rel = name.split(":", 2)
    if which not in ("raw", "dyr"):
        raise CaseError(f"{name}: convert:raw: or convert:dyr: expected")
    raw, dyr = convert(cases / rel, out_dir)
    return raw if which == "raw" else dyr
