"""A RAW case as a per-unit network: buses, the admittance matrix, loads and generators.

Everything is in per unit on the case's SBASE (MVA) and each bus's base kV. Conventions:

- A branch i-j with series admittance y = 1/(R + jX), total charging B, off-nominal ratios
  t_i = a_i e^{j phi} (winding 1, phase shift phi) and t_j = a_j (winding 2) gives
      Y_ii += (y + jB/2)/|t_i|^2 + (G_I + jB_I),    Y_ij += -y/(conj(t_i) t_j),
      Y_jj += (y + jB/2)/t_j^2 + (G_J + jB_J),      Y_ji += -y/(t_i conj(t_j)),
  the line shunts G_I + jB_I, G_J + jB_J being a branch's own (zero for transformers).
- A transformer's ratios: CW = 1 WINDV in pu of the bus base voltage, CW = 2 WINDV in kV
  (divided by the bus base kV), CW = 3 WINDV in pu of NOMV (times NOMV over the bus base
  kV). Its impedance: CZ = 1 on SBASE, CZ = 2 on SBASE1-2, CZ = 3 the load loss in W and
  |Z| on SBASE1-2; on the voltage base NOMV1 when it is given, so scaled by
  (NOMV1/BASKV_I)^2. Its magnetising admittance (CM = 1: MAG1 + jMAG2 on SBASE; CM = 2: the
  no-load loss in W and the exciting current in pu on SBASE1-2) sits at the winding-1 bus
  of a two-winding transformer, at the star point of a three-winding one.
- A three-winding transformer is three two-winding branches to a star bus added after the
  case's buses: Z_1 = (Z_12 + Z_31 - Z_23)/2 and its cyclic permutations. STAT 0 all out,
  1 all in, 2 winding 2 out, 3 winding 3 out, 4 winding 1 out.
- A load takes S = S_P + S_I |V| + conj(Y_Z) |V|^2 (constant power PL + jQL, constant
  current IP + jIQ, constant admittance YP + jYQ, the last folded into Y as a shunt; YQ > 0
  is capacitive, as PSS/E writes it). Fixed shunts GL + jBL and switched shunts at BINIT are
  shunts of Y.
- A generator in service (STAT = 1) at a bus of type 2 (PV) or 3 (swing) injects PG and
  regulates its own bus to VS; the swing bus also holds the stored angle VA. One that
  regulates a remote bus (IREG) holds its own bus at the stored VM instead (counted in the
  notes). Transformer tap and phase-shift control (COD) is not modelled: the ratios stay
  at WINDV and ANG. Generators at
  one bus share the bus's reactive power in proportion to their ranges QT - QB (equally when
  a range is unlimited or zero).
- A branch with |R + jX| below 1e-4 pu is a bus tie, modelled as X = 1e-4 pu (counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from swingloop.bus.errors import CaseError
from swingloop.pssenet.raw import RawCase, Record

Z_TIE = 1e-4  # pu: below this |Z| a branch is a bus tie


@dataclass
class Branch:
    """One two-port of Y (a line, a switching device or one winding of a transformer)."""

    f: int  # bus index (0-based, in Network order)
    t: int
    y: complex  # series admittance, pu
    b: float  # total charging, pu
    ti: complex  # off-nominal ratio at f (with its phase shift)
    tj: float  # off-nominal ratio at t
    sh_f: complex  # shunt at f, pu
    sh_t: complex  # shunt at t, pu
    name: str  # e.g. "line 1-2:1", "xfmr 2-30:1", "xfmr 4-5-6:1 w2"
    line: int  # where it came from in the RAW file

    def two_port(self) -> tuple[complex, complex, complex, complex]:
        """(y_ff, y_ft, y_tf, y_tt): the branch's entries of Y (module docstring)."""
        yff = (self.y + 0.5j * self.b) / abs(self.ti) ** 2 + self.sh_f
        ytt = (self.y + 0.5j * self.b) / self.tj ** 2 + self.sh_t
        return yff, -self.y / (self.ti.conjugate() * self.tj), -self.y / (self.ti * self.tj), ytt


@dataclass
class Network:
    """The case in per unit: bus i is ``numbers[i]`` (star buses of three-winding
    transformers numbered from max + 1 on)."""

    case: RawCase
    numbers: np.ndarray  # int, the case's bus numbers
    names: list[str]
    base_kv: np.ndarray
    kind: np.ndarray  # int: 1 PQ, 2 PV, 3 swing (star buses 1)
    v0: np.ndarray  # the stored voltage magnitude, pu
    a0: np.ndarray  # the stored angle, rad
    shunt: np.ndarray  # complex, pu: fixed + switched + constant-admittance load
    load_p: np.ndarray  # complex constant-power load, pu
    load_i: np.ndarray  # complex constant-current load (at 1 pu), pu
    gens: list[dict[str, Any]]  # in service, at PV or swing buses
    branches: list[Branch]
    v_set: np.ndarray  # pu, NaN where no generator regulates
    p_gen: np.ndarray  # pu, the scheduled generation per bus
    notes: list[str] = field(default_factory=list)  # what was done that a user should know
    bus_index: dict[int, int] = field(default_factory=dict)  # case bus number -> index

    @property
    def n(self) -> int:
        return len(self.numbers)

    @property
    def sbase(self) -> float:
        return self.case.sbase

    def index(self, number: int) -> int:
        """The index of the case's bus ``number``."""
        if number not in self.bus_index:
            raise CaseError(f"{self.case.path}: bus {number} is not a bus in service of the "
                            "case")
        return self.bus_index[number]

    def ybus(self, out_of_service: frozenset[str] = frozenset()) -> sp.csr_matrix:
        """The admittance matrix (shunts included), without the named branches."""
        rows, cols, vals = [], [], []
        for br in self.branches:
            if br.name in out_of_service:
                continue
            yff, yft, ytf, ytt = br.two_port()
            rows += [br.f, br.f, br.t, br.t]
            cols += [br.f, br.t, br.f, br.t]
            vals += [yff, yft, ytf, ytt]
        idx = np.arange(self.n)
        rows += list(idx)
        cols += list(idx)
        vals += list(self.shunt)
        return sp.csr_matrix((np.array(vals, complex), (rows, cols)), shape=(self.n, self.n))


def _ratio(cw: int, windv: float, nomv: float, bus_kv: float, where: str) -> float:
    if cw == 1:
        return windv
    if cw == 2:
        if bus_kv <= 0:
            raise CaseError(f"{where}: CW = 2 needs the bus's base kV (it is {bus_kv})")
        return windv / bus_kv
    if cw == 3:
        return windv * (nomv / bus_kv if nomv and bus_kv > 0 else 1.0)
    raise CaseError(f"{where}: field CW = {cw} must be 1, 2 or 3")


def _impedance(cz: int, r: float, x: float, sbase_w: float, sbase: float, vscale: float,
               where: str) -> complex:
    """R + jX of one winding pair on the system base."""
    if cz == 1:
        z = complex(r, x)
    elif cz in (2, 3):
        if sbase_w <= 0:
            raise CaseError(f"{where}: CZ = {cz} needs the winding base SBASE (it is "
                            f"{sbase_w})")
        if cz == 3:  # R is the load loss in W, X is |Z|, both on the winding base
            r = r / (sbase_w * 1e6)
            x = math.sqrt(max(x * x - r * r, 0.0))
        z = complex(r, x) * sbase / sbase_w
    else:
        raise CaseError(f"{where}: field CZ = {cz} must be 1, 2 or 3")
    return z * vscale


def _magnetising(head: Record, sbase: float, sbase_w: float, where: str) -> complex:
    cm, g, b = head["CM"], head["MAG1"], head["MAG2"]
    if cm == 1:
        return complex(g, b)
    if cm == 2:  # no-load loss in W, exciting current in pu on the winding base
        gs = g / (sbase * 1e6)
        ys = abs(b) * sbase_w / sbase if sbase_w > 0 else abs(b)
        return complex(gs, -math.sqrt(max(ys * ys - gs * gs, 0.0)))
    raise CaseError(f"{where}: field CM = {cm} must be 1 or 2")


class _Builder:
    def __init__(self, case: RawCase) -> None:
        self.case = case
        self.index: dict[int, int] = {}
        self.numbers: list[int] = []
        self.names: list[str] = []
        self.kv: list[float] = []
        self.kind: list[int] = []
        self.v0: list[float] = []
        self.a0: list[float] = []
        self.branches: list[Branch] = []
        self.notes: list[str] = []
        self.ties = 0
        self.star_shunts: list[tuple[int, complex]] = []
        self.isolated: set[int] = set()

    def bus(self, number: int, where: str, field_name: str) -> int | None:
        """The index of an in-service bus, None for an isolated one (type 4)."""
        if number in self.index:
            return self.index[number]
        if number in self.isolated:
            return None
        raise CaseError(f"{where}: field {field_name} = {number} is not a bus of the case")

    def add_buses(self) -> None:
        for r in self.case.buses:
            where = self.case.where(r.line)
            if r["I"] in self.index or r["I"] in self.isolated:
                raise CaseError(f"{where}: field I = {r['I']}: bus {r['I']} is given twice")
            if r["IDE"] == 4:
                self.isolated.add(r["I"])
                continue
            if r["IDE"] not in (1, 2, 3):
                raise CaseError(f"{where}: field IDE = {r['IDE']} must be 1, 2, 3 or 4")
            self.index[r["I"]] = len(self.numbers)
            self.numbers.append(r["I"])
            self.names.append(r["NAME"])
            self.kv.append(r["BASKV"])
            self.kind.append(r["IDE"])
            self.v0.append(r["VM"])
            self.a0.append(math.radians(r["VA"]))

    def add_branch(self, f: int, t: int, z: complex, **kw: Any) -> None:
        if abs(z) < Z_TIE:
            z, self.ties = complex(0.0, Z_TIE), self.ties + 1
        self.branches.append(Branch(f=f, t=t, y=1 / z, **kw))

    def add_lines(self) -> None:
        for r in self.case.branches:
            where = self.case.where(r.line)
            i, j = self.bus(abs(r["I"]), where, "I"), self.bus(abs(r["J"]), where, "J")
            if r["ST"] != 1 or i is None or j is None:
                continue
            self.add_branch(i, j, complex(r["R"], r["X"]), b=r["B"], ti=1 + 0j, tj=1.0,
                            sh_f=complex(r["GI"], r["BI"]), sh_t=complex(r["GJ"], r["BJ"]),
                            name=f"line {abs(r['I'])}-{abs(r['J'])}:{r['CKT']}",
                            line=r.line)
        for r in self.case.switching_devices:
            where = self.case.where(r.line)
            i, j = self.bus(r["I"], where, "I"), self.bus(r["J"], where, "J")
            if r["STAT"] == 1 and i is not None and j is not None:
                self.add_branch(i, j, complex(0.0, r["X"]), b=0.0, ti=1 + 0j, tj=1.0,
                                sh_f=0j, sh_t=0j, name=f"switch {r['I']}-{r['J']}:{r['CKT']}",
                                line=r.line)

    def add_transformers(self) -> None:
        for xf in self.case.transformers:
            if xf["head"]["K"] == 0:
                self._two_winding(xf)
            else:
                self._three_winding(xf)

    def _winding(self, xf: dict[str, Any], w: int, bus: int, where: str) -> tuple[complex,
                                                                                    float]:
        """(ratio with phase shift, voltage-base scale of the impedance) of winding w."""
        rec = xf["windings"][w]
        kv = self.kv[bus]
        a = _ratio(xf["head"]["CW"], rec["WINDV"], rec["NOMV"], kv, where)
        if a == 0:
            a = 1.0
        phase = math.radians(rec.values.get("ANG", 0.0))
        vscale = (rec["NOMV"] / kv) ** 2 if rec["NOMV"] and kv > 0 else 1.0
        return a * complex(math.cos(phase), math.sin(phase)), vscale

    def _two_winding(self, xf: dict[str, Any]) -> None:
        head, imp = xf["head"], xf["impedance"]
        where = self.case.where(head.line)
        i, j = self.bus(head["I"], where, "I"), self.bus(head["J"], where, "J")
        if head["STAT"] == 0 or i is None or j is None:
            return
        ti, vscale = self._winding(xf, 0, i, where)
        tj, _ = self._winding(xf, 1, j, where)
        z = _impedance(head["CZ"], imp["R1_2"], imp["X1_2"], imp["SBASE1_2"], self.case.sbase,
                       vscale, self.case.where(imp.line))
        ym = _magnetising(head, self.case.sbase, imp["SBASE1_2"], where)
        self.add_branch(i, j, z, b=0.0, ti=ti, tj=abs(tj), sh_f=ym, sh_t=0j,
                        name=f"xfmr {head['I']}-{head['J']}:{head['CKT']}", line=head.line)

    def _three_winding(self, xf: dict[str, Any]) -> None:
        head, imp = xf["head"], xf["impedance"]
        where = self.case.where(head.line)
        ends = [self.bus(head[k], where, k) for k in ("I", "J", "K")]
        stat = head["STAT"]
        if stat == 0:
            return
        star = len(self.numbers)
        self.numbers.append(max([*self.numbers, *self.isolated]) + 1)
        self.names.append(f"star {head['I']}-{head['J']}-{head['K']}")
        self.kv.append(1.0)
        self.kind.append(1)
        self.v0.append(imp["VMSTAR"])
        self.a0.append(math.radians(imp["ANSTAR"]))
        self.index[self.numbers[-1]] = star
        pairs = []
        for w, (a, b) in enumerate((("R1_2", "X1_2"), ("R2_3", "X2_3"), ("R3_1", "X3_1"))):
            base = ("SBASE1_2", "SBASE2_3", "SBASE3_1")[w]
            bus = ends[w]
            vscale = self._winding(xf, w, bus, where)[1] if bus is not None else 1.0
            pairs.append(_impedance(head["CZ"], imp[a], imp[b], imp[base], self.case.sbase,
                                    vscale, self.case.where(imp.line)))
        z12, z23, z31 = pairs
        zw = [(z12 + z31 - z23) / 2, (z12 + z23 - z31) / 2, (z23 + z31 - z12) / 2]
        off = {2: 1, 3: 2, 4: 0}.get(stat)
        for w, bus in enumerate(ends):
            if bus is None or w == off:
                continue
            ti, _ = self._winding(xf, w, bus, where)
            self.add_branch(bus, star, zw[w], b=0.0, ti=ti, tj=1.0, sh_f=0j, sh_t=0j,
                            name=f"xfmr {head['I']}-{head['J']}-{head['K']}:{head['CKT']} "
                                 f"w{w + 1}", line=head.line)
        ym = _magnetising(head, self.case.sbase, imp["SBASE1_2"], where)
        self.star_shunts.append((star, ym))


def _injections(b: _Builder, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    case, sb = b.case, b.case.sbase
    shunt = np.zeros(n, complex)
    load_p = np.zeros(n, complex)
    load_i = np.zeros(n, complex)
    for r in case.loads:
        k = b.bus(r["I"], case.where(r.line), "I")
        if r["STATUS"] == 1 and k is not None:
            load_p[k] += complex(r["PL"], r["QL"]) / sb
            load_i[k] += complex(r["IP"], r["IQ"]) / sb
            shunt[k] += complex(r["YP"], r["YQ"]) / sb
    for r in case.fixed_shunts:
        k = b.bus(r["I"], case.where(r.line), "I")
        if r["STATUS"] == 1 and k is not None:
            shunt[k] += complex(r["GL"], r["BL"]) / sb
    for r in case.switched_shunts:
        k = b.bus(r["I"], case.where(r.line), "I")
        if r["STAT"] == 1 and k is not None:
            shunt[k] += 1j * r["BINIT"] / sb
    for star, ym in b.star_shunts:
        shunt[star] += ym
    return shunt, load_p, load_i


def _generators(b: _Builder, n: int, kind: np.ndarray) -> tuple[list[dict[str, Any]],
                                                                 np.ndarray, np.ndarray]:
    case, sb = b.case, b.case.sbase
    gens: list[dict[str, Any]] = []
    v_set = np.full(n, np.nan)
    p_gen = np.zeros(n)
    ignored = remote = 0
    for r in case.generators:
        where = case.where(r.line)
        k = b.bus(r["I"], where, "I")
        if r["STAT"] != 1 or k is None:
            continue
        if kind[k] not in (2, 3):
            ignored += 1
            continue
        far = r["IREG"] not in (0, r["I"])
        remote += far
        if np.isnan(v_set[k]):  # VS is the remote bus's set point: hold the own bus at the
            v_set[k] = b.v0[k] if far else r["VS"]  # case's stored voltage instead
        p_gen[k] += r["PG"] / sb
        gens.append({"bus": k, "number": r["I"], "id": r["ID"], "pg": r["PG"] / sb,
                     "qg": r["QG"] / sb, "qmax": r["QT"] / sb, "qmin": r["QB"] / sb,
                     "vs": r["VS"], "mbase": r["MBASE"] or sb,
                     "zsource": complex(r["ZR"], r["ZX"]), "line": r.line})
    for k in np.flatnonzero((kind >= 2) & np.isnan(v_set)):
        b.notes.append(f"bus {b.numbers[k]} is of type {kind[k]} with no generator in "
                       "service: solved as a load bus")
        kind[k] = 1
    if ignored:
        b.notes.append(f"{ignored} generator(s) in service at load buses (type 1): not "
                       "dispatched, as PSS/E does")
    if remote:
        b.notes.append(f"{remote} generator(s) regulate a remote bus (IREG): their own bus "
                       "is held at its stored voltage VM instead (remote regulation is not "
                       "modelled)")
    return gens, v_set, p_gen


def build(case: RawCase) -> Network:
    """The per-unit network of a RAW case (see the module docstring); errors name the file,
    line and field."""
    b = _Builder(case)
    b.add_buses()
    b.add_lines()
    b.add_transformers()
    n = len(b.numbers)
    kind = np.array(b.kind, int)
    shunt, load_p, load_i = _injections(b, n)
    gens, v_set, p_gen = _generators(b, n, kind)
    if b.ties:
        b.notes.append(f"{b.ties} branch(es) with |Z| < {Z_TIE} pu modelled as X = {Z_TIE} pu")
    net = Network(case=case, numbers=np.array(b.numbers), names=b.names,
                  base_kv=np.array(b.kv), kind=kind, v0=np.array(b.v0), a0=np.array(b.a0),
                  shunt=shunt, load_p=load_p, load_i=load_i, gens=gens,
                  branches=b.branches, v_set=v_set, p_gen=p_gen, notes=b.notes,
                  bus_index=dict(b.index))
    _check_islands(net)
    return net


def _check_islands(net: Network) -> None:
    """One island with one swing bus: the power flow solves nothing else."""
    swing = np.flatnonzero(net.kind == 3)
    where = str(net.case.path)
    if len(swing) == 0:
        raise CaseError(f"{where}: no swing bus (IDE = 3) with a generator in service")
    if len(swing) > 1:
        named = ", ".join(str(net.numbers[k]) for k in swing)
        raise CaseError(f"{where}: {len(swing)} swing buses ({named}); one island with one "
                        "swing bus is solved")
    f = [br.f for br in net.branches]
    t = [br.t for br in net.branches]
    g = sp.csr_matrix((np.ones(len(f)), (f, t)), shape=(net.n, net.n))
    count, label = connected_components(g, directed=False)
    if count > 1:
        main = label[swing[0]]
        apart = [int(net.numbers[k]) for k in np.flatnonzero(label != main)]
        shown = ", ".join(map(str, apart[:10])) + (" ..." if len(apart) > 10 else "")
        raise CaseError(f"{where}: {len(apart)} bus(es) not connected to the swing bus "
                        f"{net.numbers[swing[0]]}: {shown} (mark them isolated, IDE = 4)")
