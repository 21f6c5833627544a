"""A reader of PSS/E RAW power-flow files, revisions 32, 33 and 34 (our own, MIT).

What is read, per block (everything else must be empty, or the file is refused):

- case identification: SBASE (MVA), the revision, the base frequency (Hz);
- buses (number, name, base kV, type IDE, the stored voltage VM, VA);
- loads (PL + jQL constant power, IP + jIQ constant current, YP + jYQ constant admittance,
  all in MW/Mvar at 1 pu voltage; YQ is negative for an inductive load, as PSS/E writes it);
- fixed shunts (GL + jBL, MW/Mvar at 1 pu);
- generators (PG, QG, the limits QT/QB, the set point VS, MBASE and the source impedance);
- non-transformer branches (R, X, total charging B in pu on SBASE, line shunts GI, BI, GJ,
  BJ) and, in revision 34, system switching devices (a branch of reactance X);
- two- and three-winding transformers (the codes CW, CZ, CM, the ratios WINDV, NOMV, the
  phase shifts ANG, the impedances and the magnetising admittance);
- switched shunts, held at their initial susceptance BINIT (Mvar at 1 pu) as PSS/E does
  with its switched-shunt adjustment off.

Area, zone, owner, inter-area transfer and multi-section-line groupings are metadata a
power flow without area-interchange control does not use: skipped, and counted. Two-terminal
and multi-terminal dc lines, VSC dc lines, FACTS devices, GNE devices, induction machines
and impedance correction tables change the solution: a file that has any is refused,
naming the block and the line, rather than solved without them.

The file format: comma- or blank-separated fields, strings in single quotes, ``/`` starts a
comment outside quotes, an empty field (``,,``) takes the default, a block ends at a record
``0`` and the data end at ``Q``. Every error names the file, the line and the field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swingloop.bus.errors import CaseError

REVISIONS = (32, 33, 34)

# (name, kind, default): kind "i" integer, "f" float, "s" string; default None = required
Field = tuple[str, str, Any]

BUS: list[Field] = [("I", "i", None), ("NAME", "s", ""), ("BASKV", "f", 0.0),
                    ("IDE", "i", 1), ("AREA", "i", 1), ("ZONE", "i", 1), ("OWNER", "i", 1),
                    ("VM", "f", 1.0), ("VA", "f", 0.0)]
LOAD: list[Field] = [("I", "i", None), ("ID", "s", "1"), ("STATUS", "i", 1),
                     ("AREA", "i", 1), ("ZONE", "i", 1), ("PL", "f", 0.0), ("QL", "f", 0.0),
                     ("IP", "f", 0.0), ("IQ", "f", 0.0), ("YP", "f", 0.0), ("YQ", "f", 0.0)]
FSHUNT: list[Field] = [("I", "i", None), ("ID", "s", "1"), ("STATUS", "i", 1),
                       ("GL", "f", 0.0), ("BL", "f", 0.0)]
_GEN_HEAD: list[Field] = [("I", "i", None), ("ID", "s", "1"), ("PG", "f", 0.0),
                          ("QG", "f", 0.0), ("QT", "f", 9999.0), ("QB", "f", -9999.0),
                          ("VS", "f", 1.0), ("IREG", "i", 0)]
_GEN_TAIL: list[Field] = [("MBASE", "f", 0.0), ("ZR", "f", 0.0), ("ZX", "f", 1.0),
                          ("RT", "f", 0.0), ("XT", "f", 0.0), ("GTAP", "f", 1.0),
                          ("STAT", "i", 1), ("RMPCT", "f", 100.0), ("PT", "f", 9999.0),
                          ("PB", "f", -9999.0)]
# revision 34 as PSS/E 34.0 writes it; later releases add fields (NREG after IREG), which
# the block's "@!" header line names, and then the header decides (see _by_header)
GEN = {32: _GEN_HEAD + _GEN_TAIL, 33: _GEN_HEAD + _GEN_TAIL, 34: _GEN_HEAD + _GEN_TAIL}
_BR_HEAD: list[Field] = [("I", "i", None), ("J", "i", None), ("CKT", "s", "1"),
                         ("R", "f", 0.0), ("X", "f", None), ("B", "f", 0.0)]
_BR_TAIL: list[Field] = [("GI", "f", 0.0), ("BI", "f", 0.0), ("GJ", "f", 0.0),
                         ("BJ", "f", 0.0), ("ST", "i", 1)]
BRANCH = {32: _BR_HEAD + [(f"RATE{c}", "f", 0.0) for c in "ABC"] + _BR_TAIL,
          33: _BR_HEAD + [(f"RATE{c}", "f", 0.0) for c in "ABC"] + _BR_TAIL,
          34: _BR_HEAD + [("NAME", "s", "")] + [(f"RATE{n}", "f", 0.0) for n in range(1, 13)]
          + _BR_TAIL}
SWDEV: list[Field] = ([("I", "i", None), ("J", "i", None), ("CKT", "s", "1"),
                       ("X", "f", 0.0001)] + [(f"RATE{n}", "f", 0.0) for n in range(1, 13)]
                      + [("STAT", "i", 1)])
XF1: list[Field] = [("I", "i", None), ("J", "i", None), ("K", "i", 0), ("CKT", "s", "1"),
                    ("CW", "i", 1), ("CZ", "i", 1), ("CM", "i", 1), ("MAG1", "f", 0.0),
                    ("MAG2", "f", 0.0), ("NMETR", "i", 2), ("NAME", "s", ""),
                    ("STAT", "i", 1)]
XF2_2W: list[Field] = [("R1_2", "f", 0.0), ("X1_2", "f", None), ("SBASE1_2", "f", 0.0)]
XF2_3W: list[Field] = XF2_2W + [("R2_3", "f", 0.0), ("X2_3", "f", None),
                                ("SBASE2_3", "f", 0.0), ("R3_1", "f", 0.0),
                                ("X3_1", "f", None), ("SBASE3_1", "f", 0.0),
                                ("VMSTAR", "f", 1.0), ("ANSTAR", "f", 0.0)]
XF_WINDING: list[Field] = [("WINDV", "f", None), ("NOMV", "f", 0.0), ("ANG", "f", 0.0)]
XF_LAST_2W: list[Field] = [("WINDV", "f", None), ("NOMV", "f", 0.0)]
_SWS_HEAD = {32: [("I", "i", None), ("MODSW", "i", 1), ("ADJM", "i", 0), ("STAT", "i", 1),
                  ("VSWHI", "f", 1.0), ("VSWLO", "f", 1.0), ("SWREM", "i", 0),
                  ("RMPCT", "f", 100.0), ("RMIDNT", "s", ""), ("BINIT", "f", 0.0)],
             34: [("I", "i", None), ("ID", "s", "1"), ("MODSW", "i", 1), ("ADJM", "i", 0),
                  ("STAT", "i", 1), ("VSWHI", "f", 1.0), ("VSWLO", "f", 1.0),
                  ("SWREG", "i", 0), ("NREG", "i", 0), ("RMPCT", "f", 100.0),
                  ("RMIDNT", "s", ""), ("BINIT", "f", 0.0)]}
SWSHUNT = {32: _SWS_HEAD[32], 33: _SWS_HEAD[32], 34: _SWS_HEAD[32]}
_CANON = {"ST": "STAT", "STATUS": "STAT"}  # one status name whatever the block calls it

# the blocks after the identification, in file order; "read" ones are parsed, "meta" ones
# skipped and counted, "refuse" ones must be empty
_BLOCKS_33 = [("bus", "read"), ("load", "read"), ("fshunt", "read"), ("gen", "read"),
              ("branch", "read"), ("transformer", "read"), ("area", "meta"),
              ("two-terminal dc", "refuse"), ("vsc dc", "refuse"),
              ("impedance correction", "refuse"), ("multi-terminal dc", "refuse"),
              ("multi-section line", "meta"), ("zone", "meta"), ("inter-area", "meta"),
              ("owner", "meta"), ("facts", "refuse"), ("swshunt", "read"),
              ("gne", "refuse"), ("induction machine", "refuse")]
BLOCKS = {32: _BLOCKS_33, 33: _BLOCKS_33,
          34: [("system-wide", "meta"), *_BLOCKS_33[:5], ("swdev", "read"),
               *_BLOCKS_33[5:], ("substation", "meta")]}


@dataclass
class Record:
    """One record: its values by field name and the (first) line it came from."""

    values: dict[str, Any]
    line: int

    def __getitem__(self, key: str) -> Any:
        return self.values[key]


@dataclass
class RawCase:
    """A RAW file as read: the records of every block read, in file order."""

    path: Path
    revision: int
    sbase: float  # MVA
    frequency: float  # Hz
    title: tuple[str, str]
    buses: list[Record] = field(default_factory=list)
    loads: list[Record] = field(default_factory=list)
    fixed_shunts: list[Record] = field(default_factory=list)
    generators: list[Record] = field(default_factory=list)
    branches: list[Record] = field(default_factory=list)
    switching_devices: list[Record] = field(default_factory=list)
    # each: {"head": Record, "impedance": Record, "windings": [Record, ...]} (2 or 3)
    transformers: list[dict[str, Any]] = field(default_factory=list)
    switched_shunts: list[Record] = field(default_factory=list)
    skipped: dict[str, int] = field(default_factory=dict)  # metadata block -> records

    def where(self, line: int) -> str:
        return f"{self.path}:{line}"


def tokens(text: str) -> list[str | None]:
    """The fields of one line: quoted strings unquoted (blanks kept), ``None`` for an empty
    field between commas, nothing after a ``/`` outside quotes."""
    out: list[str | None] = []
    cur: list[str] = []
    quoted = in_quote = False
    pending = False  # a comma was seen and no field has followed it yet
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if in_quote:
            if c == "'":
                in_quote = False
            else:
                cur.append(c)
        elif c == "'":
            in_quote = quoted = True
        elif c == "/":
            break
        elif c == ",":
            out.append("".join(cur) if cur or quoted else None)
            cur, quoted, pending = [], False, True
        elif c in " \t\r\n":
            if cur or quoted:
                out.append("".join(cur))
                cur, quoted, pending = [], False, False
                # blanks then a comma close the same field: skip to it
                j = i + 1
                while j < n and text[j] in " \t":
                    j += 1
                if j < n and text[j] == ",":
                    i = j
                    pending = True
        else:
            cur.append(c)
        i += 1
    if in_quote:
        raise ValueError("a quoted string is not closed")
    if cur or quoted:
        out.append("".join(cur))
    elif pending:
        out.append(None)
    return out


def _convert(raw: str | None, spec: Field, where: str) -> Any:
    name, kind, default = spec
    if raw is None or raw == "":
        if default is None:
            raise CaseError(f"{where}: field {name} is missing (it has no default)")
        return default
    if kind == "s":
        return raw.strip()
    try:
        v = float(raw)
    except ValueError:
        raise CaseError(f"{where}: field {name} = {raw!r} is not a number") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise CaseError(f"{where}: field {name} = {raw!r} is not finite")
    if kind == "i":
        if v != int(v):
            raise CaseError(f"{where}: field {name} = {raw!r} is not an integer")
        return int(v)
    return v


def record(toks: list[str | None], specs: list[Field], where: str,
           header: list[str] | None = None) -> dict[str, Any]:
    """The named values of one line's tokens (fields past the specs are ignored: they are
    ones this reader does not use). With the block's ``@!`` header line, each field is
    found by its name there instead of by its place."""
    if header is None:
        return {s[0]: _convert(toks[i] if i < len(toks) else None, s, where)
                for i, s in enumerate(specs)}
    place = {_canon(h): i for i, h in enumerate(header)}
    return {s[0]: _convert(toks[place[_canon(s[0])]]
                           if _canon(s[0]) in place and place[_canon(s[0])] < len(toks)
                           else None, s, where) for s in specs}


def _canon(name: str) -> str:
    name = name.replace(" ", "").replace("'", "").upper()
    return _CANON.get(name, name)


class _Lines:
    """The file's lines with their numbers, one at a time."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self.lines = path.read_text(encoding="latin-1").splitlines()
        except OSError as e:
            raise CaseError(f"{path}: cannot be read ({e.strerror})") from None
        self.i = 0
        self.header: list[str] | None = None  # the current block's "@!" field names
        data = [k for k, t in enumerate(self.lines, 1) if not t.lstrip().startswith("@!")]
        self.last = data[-1] if data else 0  # the number of the last line that is not one

    def next(self, what: str) -> tuple[int, str]:
        """The next line that is not a "@!" header (a header is kept in ``header``)."""
        while True:
            if self.i >= len(self.lines):
                raise CaseError(f"{self.path}:{self.i}: the file ends inside {what}")
            self.i += 1
            text = self.lines[self.i - 1]
            if not text.lstrip().startswith("@!"):
                return self.i, text
            try:
                self.header = [t or "" for t in tokens(text.lstrip()[2:])]
            except ValueError:
                self.header = None

    def toks(self, what: str) -> tuple[int, list[str | None]]:
        n, text = self.next(what)
        try:
            return n, tokens(text)
        except ValueError as e:
            raise CaseError(f"{self.path}:{n}: {e} ({what})") from None

    def at_end(self) -> bool:
        """No data line is left (header lines do not count)."""
        return self.i >= self.last


def _end_of_block(toks: list[str | None]) -> bool:
    return bool(toks) and toks[0] is not None and toks[0].strip() in ("0", "Q")


def _identification(lines: _Lines) -> tuple[int, float, float, tuple[str, str]]:
    n, toks = lines.toks("the case identification")
    where = f"{lines.path}:{n}"
    head = record(toks, [("IC", "i", 0), ("SBASE", "f", 100.0), ("REV", "i", None),
                         ("XFRRAT", "f", 0.0), ("NXFRAT", "f", 0.0), ("BASFRQ", "f", 60.0)],
                  where)
    if head["IC"] != 0:
        raise CaseError(f"{where}: field IC = {head['IC']} (a change file); only a base case "
                        "(IC = 0) is read")
    rev = head["REV"]
    if rev not in REVISIONS:
        raise CaseError(f"{where}: field REV = {rev}: RAW revision {rev} is not read "
                        f"(revisions {', '.join(map(str, REVISIONS))} are)")
    if head["SBASE"] <= 0:
        raise CaseError(f"{where}: field SBASE = {head['SBASE']} must be > 0 MVA")
    title = (lines.next("the title")[1].strip(), lines.next("the title")[1].strip())
    return rev, head["SBASE"], head["BASFRQ"] or 60.0, title


def _transformer(lines: _Lines, n: int, toks: list[str | None]) -> dict[str, Any]:
    where = f"{lines.path}:{n}"
    head = Record(record(toks, XF1, where), n)
    three = head["K"] != 0
    n2, t2 = lines.toks("a transformer record")
    imp = Record(record(t2, XF2_3W if three else XF2_2W, f"{lines.path}:{n2}"), n2)
    windings = []
    for w in range(3 if three else 2):
        nw, tw = lines.toks("a transformer record")
        specs = XF_WINDING if three or w == 0 else XF_LAST_2W
        windings.append(Record(record(tw, specs, f"{lines.path}:{nw}"), nw))
    return {"head": head, "impedance": imp, "windings": windings}


def read_raw(path: str | Path) -> RawCase:
    """The RAW file at ``path``, read (see the module docstring for what and how)."""
    lines = _Lines(Path(path))
    rev, sbase, freq, title = _identification(lines)
    case = RawCase(path=lines.path, revision=rev, sbase=sbase, frequency=freq, title=title)
    targets = {"bus": (case.buses, BUS), "load": (case.loads, LOAD),
               "fshunt": (case.fixed_shunts, FSHUNT), "gen": (case.generators, GEN[rev]),
               "branch": (case.branches, BRANCH[rev]), "swdev": (case.switching_devices, SWDEV),
               "swshunt": (case.switched_shunts, SWSHUNT[rev])}
    for name, how in BLOCKS[rev]:
        if lines.at_end():
            break
        count = 0
        lines.header = None
        while not lines.at_end():
            n, toks = lines.toks(f"{name} data")
            if not toks:
                continue
            if _end_of_block(toks):
                if toks[0] is not None and toks[0].strip() == "Q":
                    lines.i = len(lines.lines)
                break
            count += 1
            where = f"{lines.path}:{n}"
            if how == "refuse":
                raise CaseError(f"{where}: {name} data are not modelled by swingloop's power "
                                "flow and dynamics; remove them from the case (or convert "
                                "them) rather than have them ignored")
            if how == "meta":
                continue
            if name == "transformer":
                case.transformers.append(_transformer(lines, n, toks))
            else:
                out, specs = targets[name]
                out.append(Record(record(toks, specs, where, lines.header), n))
        if how == "meta" and count:
            case.skipped[name] = count
    if not case.buses:
        raise CaseError(f"{case.path}: no bus data")
    _check_status(case)
    return case


def _check_status(case: RawCase) -> None:
    """Status fields are 0 or 1 (a value out of that range is a field read from the wrong
    place or a wrong file): an error naming the line, never a guess."""
    for recs, name in ((case.loads, "STATUS"), (case.fixed_shunts, "STATUS"),
                       (case.generators, "STAT"), (case.branches, "ST"),
                       (case.switching_devices, "STAT"), (case.switched_shunts, "STAT")):
        for r in recs:
            if r[name] not in (0, 1):
                raise CaseError(f"{case.where(r.line)}: field {name} = {r[name]} must be 0 "
                                "or 1")
