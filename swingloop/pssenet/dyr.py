"""A reader of PSS/E DYR dynamic-data files (our own, MIT).

A record is ``IBUS 'MODEL' ID`` followed by the model's integer codes (ICONs) and its
constants (CONs), free format over as many lines as it needs, ended by ``/``. The models in
:data:`LAYOUTS` are read with their constants named and their count checked; any other
model is kept as it stands and listed by name and count (:func:`census`), never skipped or
silently replaced. Errors name the file, the line and the model.

The parameter names and orders are PSS/E's, as its model library documents them.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from swingloop.bus.errors import CaseError
from swingloop.pssenet.raw import tokens

_SAT = ["S1_0", "S1_2"]  # saturation at 1.0 and 1.2 pu of flux
_DC_EXC = ["TR", "KA", "TA", "TB", "TC", "VRMAX", "VRMIN", "KE", "TE", "KF", "TF1",
           "SWITCH", "E1", "SE1", "E2", "SE2"]

# model -> (kind, ICON names, CON names)
LAYOUTS: dict[str, tuple[str, list[str], list[str]]] = {
    "GENCLS": ("machine", [], ["H", "D"]),
    "GENROU": ("machine", [], ["Tdo_p", "Tdo_pp", "Tqo_p", "Tqo_pp", "H", "D", "Xd", "Xq",
                               "Xd_p", "Xq_p", "Xd_pp", "Xl", *_SAT]),
    "GENSAL": ("machine", [], ["Tdo_p", "Tdo_pp", "Tqo_pp", "H", "D", "Xd", "Xq", "Xd_p",
                               "Xd_pp", "Xl", *_SAT]),
    "SEXS": ("exciter", [], ["TA_TB", "TB", "K", "TE", "EMIN", "EMAX"]),
    "IEEEX1": ("exciter", [], _DC_EXC),
    "EXDC2": ("exciter", [], _DC_EXC),
    "ESDC2A": ("exciter", [], _DC_EXC),
    "EXST1": ("exciter", [], ["TR", "VIMAX", "VIMIN", "TC", "TB", "KA", "TA", "VRMAX",
                              "VRMIN", "KC", "KF", "TF"]),
    "ESST3A": ("exciter", [], ["TR", "VIMAX", "VIMIN", "KM", "TC", "TB", "KA", "TA",
                               "VRMAX", "VRMIN", "KG", "KP", "KI", "VBMAX", "KC", "XL",
                               "VGMAX", "THETAP", "TM", "VMMAX", "VMMIN"]),
    "TGOV1": ("governor", [], ["R", "T1", "VMAX", "VMIN", "T2", "T3", "DT"]),
    "IEEEG1": ("governor", ["JBUS", "M"], ["K", "T1", "T2", "T3", "UO", "UC", "PMAX", "PMIN",
                                           "T4", "K1", "K2", "T5", "K3", "K4", "T6", "K5",
                                           "K6", "T7", "K7", "K8"]),
    "IEEEST": ("stabiliser", ["IC", "IB"], ["A1", "A2", "A3", "A4", "A5", "A6", "T1", "T2",
                                            "T3", "T4", "T5", "T6", "KS", "LSMAX", "LSMIN",
                                            "VCU", "VCL"]),
    "ST2CUT": ("stabiliser", ["ICS1", "IB1", "ICS2", "IB2"],
               ["K1", "K2", *(f"T{n}" for n in range(1, 11)), "LSMAX", "LSMIN", "VCU", "VCL"]),
}


@dataclass
class DyrRecord:
    """One dynamic model of one machine (bus, machine id)."""

    bus: int
    model: str
    id: str
    values: list[float]  # ICONs then CONs, as written (a model of LAYOUTS only)
    line: int
    params: dict[str, float] | None  # by name, for a model of LAYOUTS
    raw: tuple[str, ...] = ()  # the fields after the id as written, for any other model

    @property
    def kind(self) -> str:
        return LAYOUTS[self.model][0] if self.model in LAYOUTS else "unknown"


def _records(path: Path) -> list[tuple[int, list[str | None]]]:
    """(first line, tokens) of each '/'-ended record. After a '/', the rest of the line is
    a comment unless it starts another record (a number and a quoted model name)."""
    try:
        text = path.read_text(encoding="latin-1")
    except OSError as e:
        raise CaseError(f"{path}: cannot be read ({e.strerror})") from None
    out: list[tuple[int, list[str | None]]] = []
    cur: list[str | None] = []
    start = 0
    for n, line in enumerate(text.splitlines(), 1):
        rest: str | None = line
        while rest is not None:
            body, slash, after = _split_slash(rest)
            try:
                toks = [t for t in tokens(body) if t is not None]
            except ValueError as e:
                raise CaseError(f"{path}:{n}: {e}") from None
            if toks and not cur:
                start = n
            cur += toks
            if slash and cur:
                out.append((start, cur))
                cur = []
            rest = after if slash and _starts_record(after) else None
    if cur:
        raise CaseError(f"{path}:{start}: the record is not ended by '/'")
    return out


def _starts_record(text: str) -> bool:
    parts = text.split(None, 1)
    return (len(parts) == 2 and parts[0].lstrip("-").isdigit()
            and parts[1].lstrip().startswith("'"))


def _split_slash(line: str) -> tuple[str, bool, str]:
    """The line before a '/' outside quotes, whether there was one, and the rest."""
    quoted = False
    for i, c in enumerate(line):
        if c == "'":
            quoted = not quoted
        elif c == "/" and not quoted:
            return line[:i], True, line[i + 1:]
    return line, False, ""


def _number(tok: str | None, where: str, what: str) -> float:
    try:
        v = float(tok or "")
    except ValueError:
        raise CaseError(f"{where}: {what} = {tok!r} is not a number") from None
    if v != v or abs(v) == float("inf"):
        raise CaseError(f"{where}: {what} = {tok!r} is not finite")
    return v


def read_dyr(path: str | Path) -> list[DyrRecord]:
    """The records of the DYR file at ``path``, in file order."""
    p = Path(path)
    out = []
    for line, toks in _records(p):
        where = f"{p}:{line}"
        if len(toks) < 3:
            raise CaseError(f"{where}: a record needs IBUS 'MODEL' ID (it has "
                            f"{len(toks)} fields)")
        model = (toks[1] or "").strip().upper()
        if not (toks[0] or "").lstrip("-").isdigit():  # not a machine's record (an event
            out.append(DyrRecord(bus=0, model=model, id=(toks[2] or "").strip(), values=[],
                                 line=line, params=None))  # of another tool): listed
            continue
        bus = _number(toks[0], where, "IBUS")
        mid = (toks[2] or "").strip()
        if model not in LAYOUTS:  # kept as written (a USRMDL carries strings, too)
            out.append(DyrRecord(bus=int(bus), model=model, id=mid, values=[], line=line,
                                 params=None, raw=tuple(t or "" for t in toks[3:])))
            continue
        values = [_number(t, where, f"{model} value {k + 1}") for k, t in enumerate(toks[3:])]
        params = None
        if model in LAYOUTS:
            _, icons, cons = LAYOUTS[model]
            names = icons + cons
            if len(values) != len(names):
                raise CaseError(f"{where}: {model} at bus {int(bus)} machine {mid!r} has "
                                f"{len(values)} values; {model} has {len(names)} "
                                f"({', '.join(names)})")
            params = dict(zip(names, values, strict=True))
        out.append(DyrRecord(bus=int(bus), model=model, id=mid, values=values, line=line,
                             params=params))
    return out


def census(records: list[DyrRecord]) -> list[tuple[str, str, int]]:
    """(model, kind or "unknown", count), by kind then name."""
    counts = Counter(r.model for r in records)
    rows = [(m, LAYOUTS[m][0] if m in LAYOUTS else "unknown", n) for m, n in counts.items()]
    order = {"machine": 0, "exciter": 1, "governor": 2, "stabiliser": 3, "unknown": 4}
    return sorted(rows, key=lambda r: (order[r[1]], r[0]))
