"""A PSS/E case as a plant model (``[plant] model = "psse"``): its machines with their
controls on the case's network, the SMES at bus M, the SSSC in a branch at M, the frame
measured at M.

The machines and loads are those of :mod:`swingloop.pssenet.dynamic` (each machine a source behind
its subtransient impedance, its exciter, governor and stabiliser; the loads constant
admittances, or with ``plant.case.loads = "zip"`` the RAW file's own parts,
:mod:`swingloop.pssenet.loads`; one RK4 step of its kernel per tick). What the devices add: the
network is reduced once per fault phase (before, during, after) onto the machines' internal
nodes and the *kept buses* U: K (M and the far end of every branch at M), then under
``"zip"`` the load buses L not already in K. A command only changes a few entries of that
small matrix:

    SMES:  Y_KK[M, M] += (u_P + j u_Q) / |Z_th,M|        (|Z_th,M|: pre-fault, no devices)
    SSSC:  the branch's series admittance 1/(r + j x) becomes 1/(r + j (x - u)),

and the configuration under the commands in force eliminates U, keeping the load buses'
injections I_L (their nonlinear currents, :mod:`swingloop.pssenet.loads`; none under ``"z"``) as
inputs: with P_L placing them at their rows of U,

    V_U = -A_UU^-1 (A_Ug E - P_L I_L) = C [E; I_L],
    I = A_gg E + A_gU V_U = [Y_red | A_gU A_UU^-1 P_L] [E; I_L],

Y_red = A_gg - A_gU A_UU^-1 A_Ug, and V_L, the rows of C at L, is the table
:func:`swingloop.pssenet.loads.solve_voltages` solves by Newton's method at every RK4 stage and at
every output (the last solution, kept with the network, its warm start). Without load buses
it is I = Y_red E. The frame at M: V_M, side A the current into M
through the branches of ``facts.side_a``, side B the current out of M through every other
branch at M (the single-machine frame's fields and signs), each branch's current from its
two-port admittance and the voltages at its ends. A branch the event opens carries nothing
after it.

The truth (the estimators' ``ideal``): the machines split into the group behind side A and
the one behind side B (the buses each side reaches without crossing M, the electrically
nearer side for a machine both reach), ``delta_AB`` the angle between the groups' inertia
centres and ``omega_AB`` its rate (rad/s). The swing monitor's angle is the largest
rotor-angle difference between two machines (the spread).

A step that contains the fault's start or its clearing is integrated in pieces, each on
its own configuration (:mod:`plant_node.switching`), as on the other plants. A network
solution that does not converge (``"zip"`` only) stops the run with an error naming the case,
the time and the bus at the lowest voltage.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse.csgraph as csgraph

from measurement.local import LocalFrame, frame_from_phasors
from plant_node.base import PlantBase
from plant_node.linalg import solve_into
from plant_node.linear import Mode
from plant_node.model import (
    MACHINE_TRUTH,
    Description,
    PlantKernel,
    machine_truth,
    plant_group,
)
from plant_node.switching import piece_ends
from swingloop.bus.devices import STATUS_FIELDS
from swingloop.bus.errors import CaseError, ParameterError
from swingloop.bus.frame import FRAME_FIELDS
from swingloop.bus.jit import njit
from swingloop.bus.messages import truth_type
from swingloop.bus.scenario import Scenario
from swingloop.pssenet import dynamic
from swingloop.pssenet.dynamic import NX, X_DELTA, X_OMEGA, Dynamics, dynamics
from swingloop.pssenet.dyr import read_dyr
from swingloop.pssenet.loads import L_V, Loads, injection, load_model, solve_voltages
from swingloop.pssenet.network import Branch, Network, build
from swingloop.pssenet.params import SECTIONS
from swingloop.pssenet.powerflow import PowerFlow, solve
from swingloop.pssenet.raw import read_raw
from swingloop.pssenet.reduction import OSCILLATORY, admittance, onto

# the outputs row: the truth, the frame, theta_M, then the state (2 m values)
K_TRUTH, K_FRAME = 0, 2
K_TH = K_FRAME + len(FRAME_FIELDS)
K_X = K_TH + 1
BEFORE, DURING, AFTER = range(3)
# the frame-branch table's columns
FB_N, FB_SIDE, FB_SSSC, FB_ON = 0, 1, 2, 3  # FB_ON + phase: in service in that phase
N_FB = FB_ON + 3
# the scalar data: machines, kept buses U, |Z_th,M|, the SSSC's far end in U (or -1) and its
# impedance, omega_b, load buses
S_M, S_K, S_ZTH, S_SSSC_N, S_SSSC_R, S_SSSC_X, S_WB, S_NL = range(8)
N_S = 8


@dataclass(frozen=True)
class Case:
    """A case read, solved and set up: its machines with their exciters, governors and
    stabilisers (``mach``)."""

    net: Network
    pf: PowerFlow
    mach: Dynamics


@functools.lru_cache(maxsize=8)
def _load(raw: str, dyr: str, stamp: tuple[float, float]) -> Case:
    net = build(read_raw(raw))
    pf = solve(net, tol=1e-10)
    recs = read_dyr(dyr)
    return Case(net, pf, dynamics(net, pf, recs, dyr))


def load_case(raw: str, dyr: str) -> Case:
    """The case of two files, read once a process (again when a file changes)."""
    for p in (raw, dyr):
        if not Path(p).is_file():
            raise ParameterError(f"plant.case: {p!r} is not a file (paths are relative to "
                                 "the scenario file)")
    return _load(raw, dyr, (Path(raw).stat().st_mtime, Path(dyr).stat().st_mtime))


def _names(text: str) -> list[str]:
    return [] if text.strip() in ("", "none") else [s.strip() for s in text.split(",")]


def _key(name: str) -> tuple[frozenset[str], str]:
    """A branch name's ends (either order) and circuit: "line 7-8:2" and "8-7:2" alike."""
    ends, _, ckt = name.split(" ", 1)[-1].partition(":")
    return frozenset(ends.split("-")), ckt


def _branch(net: Network, name: str, where: str) -> Branch:
    """The branch named ``name`` ("line 7-8:1", or "7-8:1" or "8-7:1" for any kind)."""
    hits = [b for b in net.branches if b.name == name or _key(b.name) == _key(name)]
    if len(hits) != 1:
        names = [b.name.split(" ", 1)[-1] for b in net.branches]
        ends = _key(name)[0]
        near = [n for n in names if ends & _key(n)[0]][:8] or names[:8]
        raise ParameterError(f"{where} = {name!r}: {'no' if not hits else 'more than one'} "
                             f"branch of that name in the case (near: {', '.join(near)})")
    return hits[0]


def _bus(net: Network, number: int, key: str, what: str, hint: str = "") -> int:
    """The index of the case's bus ``number`` named by ``key``; 0 or a bus not in service
    is an error naming the key."""
    if number == 0:
        raise ParameterError(f"{key} = 0: name {what} (a bus number of the case){hint}")
    try:
        return net.index(number)
    except CaseError:
        raise ParameterError(f"{key} = {number}: not a bus in service of the case") from None


class Layout(NamedTuple):
    """Where things are: the kept buses (M first), the branches at M with their far end's
    place in K and their side, the SSSC's branch (or None), the tripped branches."""

    m_bus: int  # bus index of M
    kept: list[int]  # bus indices of K, M first
    at_m: list[tuple[Branch, int, int]]  # (branch, far end's place in K, side +1 A / -1 B)
    sssc: Branch | None
    trip: list[Branch]


def layout(net: Network, scn: Scenario) -> Layout:
    """The kept buses K and the frame's branches from ``[plant.facts]`` and
    ``[plant.event]``; errors name the key."""
    facts = plant_group(scn, "facts")
    ev = plant_group(scn, "event")
    m = _bus(net, facts.bus, "plant.facts.bus", "the device bus M")
    sssc = None if facts.sssc == "none" else _branch(net, facts.sssc, "plant.facts.sssc")
    if sssc is not None:
        if m not in (sssc.f, sssc.t):
            raise ParameterError(f"plant.facts.sssc = {facts.sssc!r}: the SSSC's branch must "
                                 f"have one end at bus M = {facts.bus}")
        if sssc.ti != 1 or sssc.tj != 1:
            raise ParameterError(f"plant.facts.sssc = {facts.sssc!r} is a transformer; the "
                                 "SSSC goes in a line")
    at = [b for b in net.branches if m in (b.f, b.t)]
    if not at:
        raise ParameterError(f"plant.facts.bus = {facts.bus}: no branch ends there")
    side_a = [_branch(net, n, "plant.facts.side_a") for n in _names(facts.side_a)]
    if not side_a:
        if sssc is None:
            raise ParameterError("plant.facts.side_a = '': without an SSSC, name the "
                                 "branches at M whose flow is side A")
        ends = {sssc.f, sssc.t}
        side_a = [b for b in at if {b.f, b.t} == ends]
    for b in side_a:
        if b not in at:
            raise ParameterError(f"plant.facts.side_a: {b.name} does not end at bus M = "
                                 f"{facts.bus}")
    if len(side_a) == len(at):
        raise ParameterError("plant.facts.side_a names every branch at M: side B would be "
                             "empty")
    kept = [m]
    rows = []
    for b in at:
        far = b.t if b.f == m else b.f
        if far not in kept:
            kept.append(far)
        rows.append((b, kept.index(far), 1 if b in side_a else -1))
    trip = [_branch(net, n, "plant.event.trip") for n in _names(ev.trip)]
    if sssc is not None and sssc in trip:
        raise ParameterError(f"plant.event.trip opens the SSSC's branch {sssc.name}: trip "
                             "another")
    return Layout(m, kept, rows, sssc, trip)


def kept_buses(lay: Layout, loads: Loads) -> tuple[list[int], np.ndarray]:
    """U, the buses kept in the reduction (K, then the load buses L not in K), and each load
    bus's place in U (in the load table's order)."""
    kept = list(lay.kept) + [int(b) for b in loads.bus if int(b) not in lay.kept]
    return kept, np.array([kept.index(int(b)) for b in loads.bus], dtype=np.int64)


def _phase_matrices(case: Case, lay: Layout, scn: Scenario, kept: list[int]
                    ) -> tuple[np.ndarray, float]:
    """The network reduced onto (internal nodes, U) per phase, devices off; |Z_th,M|."""
    net, pf, mach = case.net, case.pf, case.mach
    ev = plant_group(scn, "event")
    ng = len(mach.bus)
    keep = np.array(kept)
    if scn.fault.enabled:
        fb = _bus(net, ev.bus, "plant.event.bus", "the faulted bus",
                  ", or set fault.enabled = false")
    tripped = frozenset(b.name for b in lay.trip)
    out = np.zeros((3, ng + len(keep), ng + len(keep)), complex)
    for phase in (BEFORE, DURING, AFTER):
        y = admittance(net, pf, mach, tripped if phase == AFTER else frozenset())
        if phase == DURING and scn.fault.enabled:
            y[fb, fb] += 1.0 / complex(ev.r_f, ev.x_f)
        try:  # the internal nodes and the buses, those outside K eliminated
            out[phase] = onto(y, mach, keep)
        except np.linalg.LinAlgError:
            raise CaseError(f"{net.case.path}: the network is singular in the "
                            f"{('pre-fault', 'fault-on', 'post-fault')[phase]} phase (a bus "
                            "left with no path to ground)") from None
    zth = _z_th(out[BEFORE], ng)
    return out, zth


def _z_th(a: np.ndarray, ng: int) -> float:
    """|Z_th| at M (K's first place) with the machines' EMFs shorted (their internal nodes
    grounded): the inverse of the kept buses' block at M."""
    return float(abs(np.linalg.inv(a[ng:, ng:])[0, 0]))


def _groups(net: Network, lay: Layout, mach: Dynamics, a_before: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """Inertia weights of the machines behind side A and behind side B (each summing to 1):
    a machine goes with the side whose far-end buses its terminal reaches without crossing
    M; one both reach (a meshed network) with the side electrically nearer (the smaller
    transfer impedance from its internal node to that side's far ends)."""
    y = net.ybus()
    keep = [i for i in range(net.n) if i != lay.m_bus]
    sub = abs(y[keep][:, keep])  # the pattern: which buses connect
    _, label = csgraph.connected_components(sub, directed=False)
    lab = {b: label[keep.index(b)] for b in keep}
    far = {+1: {lay.kept[k] for _, k, s in lay.at_m if s > 0},
           -1: {lay.kept[k] for _, k, s in lay.at_m if s < 0}}
    reach = {s: {lab[b] for b in far[s]} for s in far}
    ng = len(mach.bus)
    z = np.linalg.inv(a_before)  # internal nodes and K, devices off, pre-fault
    side = np.zeros(ng)
    for i, b in enumerate(mach.bus):
        ins = [s for s in (+1, -1) if b != lay.m_bus and lab[b] in reach[s]]
        if len(ins) == 1:
            side[i] = ins[0]
            continue
        dist = {}
        for s in (+1, -1):
            ks = [ng + lay.kept.index(f) for f in far[s]]
            dist[s] = min(abs(z[i, i] + z[k, k] - 2 * z[i, k]) for k in ks)
        side[i] = +1 if dist[+1] <= dist[-1] else -1
    if not (side > 0).any() or not (side < 0).any():
        raise ParameterError("plant.facts: every machine lies behind one side of bus M; the "
                             "frame's two sides need machines behind each (choose side_a "
                             "or another bus)")
    wa = np.where(side > 0, mach.M, 0.0)
    wb = np.where(side < 0, mach.M, 0.0)
    return wa / wa.sum(), wb / wb.sum()


# -- the compiled pieces -------------------------------------------------------------


@njit
def phase_at(t: float, t_on: float, t_off: float) -> int:
    """The network configuration at time t: 0 before the fault, 1 during, 2 after."""
    return 0 if t < t_on else 1 if t < t_off else 2


@njit
def kernel_angle(x: np.ndarray) -> float:
    """The swing monitor's angle: the largest rotor-angle difference between two machines
    (x: NX states a machine, :mod:`swingloop.pssenet.dynamic`'s rows end to end)."""
    n = x.shape[0] // NX
    lo = x[X_DELTA]
    hi = x[X_DELTA]
    for i in range(1, n):
        lo = min(lo, x[i * NX + X_DELTA])
        hi = max(hi, x[i * NX + X_DELTA])
    return hi - lo


@njit
def _configure(a0: np.ndarray, fb: np.ndarray, fy: np.ndarray, sc: np.ndarray,
               lpos: np.ndarray, phase: int, u: np.ndarray, net: np.ndarray) -> None:
    """One phase's configuration under the commands u into net, over the columns (E, I_L):
    rows 0..m-1 the machines' currents, then V_L (the load buses' voltages), then V_M, I_A
    (into M) and I_B (out of M); the module docstring's C = -xk."""
    ng, nk, nl = int(sc[S_M]), int(sc[S_K]), int(sc[S_NL])
    nc = ng + nl
    a = a0.copy()
    a[ng, ng] += complex(u[0], u[1]) / sc[S_ZTH]
    dy = 0j
    sn = int(sc[S_SSSC_N])
    if sn >= 0:
        r, x = sc[S_SSSC_R], sc[S_SSSC_X]
        dy = 1.0 / complex(r, x - u[2]) - 1.0 / complex(r, x)
        a[ng, ng] += dy
        a[ng + sn, ng + sn] += dy
        a[ng, ng + sn] -= dy
        a[ng + sn, ng] -= dy
    akk = np.empty((nk, nk), np.complex128)
    xk = np.zeros((nk, nc), np.complex128)
    for i in range(nk):
        for j in range(nk):
            akk[i, j] = a[ng + i, ng + j]
        for j in range(ng):
            xk[i, j] = a[ng + i, j]
    for k in range(nl):
        xk[lpos[k], ng + k] = -1.0
    solve_into(akk, xk)  # xk = A_UU^-1 [A_Ug, -P_L]: V_U = -xk [E; I_L]
    for i in range(ng):
        for j in range(nc):
            acc = a[i, j] if j < ng else 0j
            for k in range(nk):
                acc -= a[i, ng + k] * xk[k, j]
            net[i, j] = acc
    for k in range(nl):
        for j in range(nc):
            net[ng + k, j] = -xk[lpos[k], j]
    f = ng + nl  # the frame's rows
    for j in range(nc):
        net[f, j] = -xk[0, j]
        net[f + 1, j] = 0.0
        net[f + 2, j] = 0.0
    for b in range(fb.shape[0]):
        if fb[b, FB_ON + phase] == 0.0:
            continue
        ymm, ymn = fy[b, 0], fy[b, 1]
        if fb[b, FB_SSSC] != 0.0:
            ymm += dy
            ymn -= dy
        far = int(fb[b, FB_N])
        for j in range(nc):
            out_of_m = ymm * (-xk[0, j]) + ymn * (-xk[far, j])
            if fb[b, FB_SIDE] > 0:
                net[f + 1, j] -= out_of_m
            else:
                net[f + 2, j] += out_of_m


@njit
def kernel_network(pd: Any, u: np.ndarray, nets: np.ndarray, t: float, t_on: float,
                   t_off: float) -> None:
    """The configurations still ahead at grid time t under the command vector u."""
    a0, fb, fy, sc, lpos = pd[0], pd[1], pd[2], pd[3], pd[13]
    for phase in range(3):
        if (phase == BEFORE and t < t_on) or (phase == DURING and t < t_off) or phase == AFTER:
            _configure(a0[phase], fb, fy, sc, lpos, phase, u, nets[phase])


@njit
def _warm(sc: np.ndarray, nets: np.ndarray, ld: np.ndarray) -> int:
    """The load table ``ld`` (scratch) given the last solved load-bus voltages, kept in
    ``nets`` (each run's own copy); the number of load buses."""
    nl = int(sc[S_NL])
    r = int(sc[S_M]) + nl + 3
    for k in range(nl):
        ld[k, L_V] = nets[0, r, k]
    return nl


@njit
def kernel_outputs(pd: Any, nets: np.ndarray, x: np.ndarray, t: float, t_on: float,
                   t_off: float, out: np.ndarray) -> bool:
    """The outputs row at grid time t: the truth (delta_AB rad, omega_AB rad/s), the frame,
    the angle of V_M, the state; False when the load buses' voltages did not converge (the
    last solution is left as it was: an output changes no later step)."""
    sc, mc, G, ld = pd[3], pd[4], pd[6], pd[12]
    ng = int(sc[S_M])
    xm = x.reshape((ng, NX))
    net = nets[phase_at(t, t_on, t_off)]
    nl = _warm(sc, nets, ld)
    e = np.empty(ng, np.complex128)
    da = 0.0
    wa = 0.0
    for j in range(ng):
        e[j] = dynamic._emf(xm, G, j)
        da += (mc[0, j] - mc[1, j]) * xm[j, X_DELTA]
        wa += (mc[0, j] - mc[1, j]) * (xm[j, X_OMEGA] - 1.0)
    ok = True
    if nl > 0:
        ok = solve_voltages(net[:ng + nl], e, ld)
    f = ng + nl
    v = 0j
    ia = 0j
    ib = 0j
    for j in range(ng):
        v += net[f, j] * e[j]
        ia += net[f + 1, j] * e[j]
        ib += net[f + 2, j] * e[j]
    for k in range(nl):
        c = injection(ld, k, ld[k, L_V])
        v += net[f, ng + k] * c
        ia += net[f + 1, ng + k] * c
        ib += net[f + 2, ng + k] * c
    out[K_TRUTH] = da
    out[K_TRUTH + 1] = wa * sc[S_WB]
    frame = frame_from_phasors(v, ia, ib)
    for i in range(7):
        out[K_FRAME + i] = frame[i]
    out[K_TH] = math.atan2(v.imag, v.real)
    for i in range(ng):
        out[K_X + i] = xm[i, X_DELTA]
        out[K_X + ng + i] = xm[i, X_OMEGA]
    return ok


@njit
def kernel_advance(pd: Any, nets: np.ndarray, x: np.ndarray, t0: float, h: float,
                   t_on: float, t_off: float) -> bool:
    """Advance x (the machines' states) from grid time t0 by h, the step split at a
    switching instant inside it (each piece on the configuration at its middle); False when
    the load buses' voltages did not converge at a stage (the table then holds the failing
    iterate, :func:`swingloop.pssenet.loads.solve_voltages`)."""
    sc, work, G, Ex, T, zs, cwork, S, ld = (pd[3], pd[5], pd[6], pd[7], pd[8], pd[9],
                                            pd[10], pd[11], pd[12])
    ng = int(sc[S_M])
    xm = x.reshape((ng, NX))
    nl = _warm(sc, nets, ld)
    n, e0, e1, e2 = piece_ends(t0, h, t_on, t_off)
    lo = t0
    for i in range(n):
        hi = e0 if i == 0 else e1 if i == 1 else e2
        net = nets[phase_at(0.5 * (lo + hi), t_on, t_off)]
        if not dynamic.rk4_step(xm, net[:ng + nl], G, Ex, T, S, zs, sc[S_WB], hi - lo, work,
                                cwork, ld):
            return False
        lo = hi
    r = ng + nl + 3
    for k in range(nl):
        nets[0, r, k] = ld[k, L_V]
    return True


def _columns(mach: Dynamics) -> tuple[str, ...]:
    names = [n.replace(":", "_") for n in mach.name]
    return ("t", "delta_AB", "omega_AB", *FRAME_FIELDS, "theta_M",
            *(f"delta_{n}" for n in names), *(f"omega_{n}" for n in names), *STATUS_FIELDS)


class Output(NamedTuple):
    """The plant's outputs at one grid instant."""

    t: float
    x: list[float]  # (delta_1..m rad, omega_1..m pu)
    frame: LocalFrame
    fault: bool
    delta_ab: float  # the angle between side A's and side B's inertia centres, rad
    omega_ab: float  # its rate, rad/s
    theta_m: float  # the angle of V_M in the network frame, rad


TRUTH = truth_type("psse", "PsseState", (
    *MACHINE_TRUTH, ("p_a", float, "pu", "the flow into M from side A (P_A)")),
    "A PSS/E case's truth (recording and viewing only): every machine's angle from the "
    "inertia centre, named BUS:ID; line_angle is the angle between the inertia centres of "
    "the machines behind side A and behind side B.")


class PssePlant(PlantBase):
    """A PSS/E case's machines with an SMES at bus M and an SSSC in a branch at
    M (the module docstring has the model)."""

    name = "psse"
    TRUTH = TRUTH
    SECTIONS = SECTIONS
    SMALL_SIGNAL = "swingloop.pssenet.plant:small_signal"
    devices: tuple[str, ...] = ("smes", "sssc")
    angle_column = "delta_AB"

    def __init__(self, scn: Scenario, *, clear: float | None = None) -> None:
        facts = plant_group(scn, "facts")
        if facts.equivalent == "fit":
            raise ParameterError(
                "plant.facts.equivalent = 'fit': the controllers' tables are fitted when "
                "the scenario is loaded (by the swingloop commands, swingloop.api.scenario "
                "or swingloop.equivalent.settle), and this scenario was not")
        if facts.sssc == "none":
            self.devices = ("smes",)
        super().__init__(scn, clear)
        c = plant_group(scn, "case")
        if not (c.raw and c.dyr):
            raise ParameterError("plant.case: a psse plant needs both files (raw = ..., "
                                 "dyr = ..., relative to the scenario file)")
        self.case = case = load_case(c.raw, c.dyr)
        self.lay = lay = layout(case.net, scn)
        self.loads = loads = load_model(case.net, case.pf, c.loads, c.load_v_min)
        kept, lpos = kept_buses(lay, loads)
        mach = case.mach
        ng, nk, nl = len(mach.bus), len(kept), len(loads.bus)
        a0, self.z_th = _phase_matrices(case, lay, scn, kept)
        wa, wb = _groups(case.net, lay, mach, a0[BEFORE])
        self.weights = (wa, wb)
        fb = np.zeros((len(lay.at_m), N_FB))
        fy = np.zeros((len(lay.at_m), 2), complex)
        for i, (b, far, side) in enumerate(lay.at_m):
            yff, yft, ytf, ytt = b.two_port()
            fy[i] = (yff, yft) if b.f == lay.m_bus else (ytt, ytf)
            fb[i, FB_N], fb[i, FB_SIDE], fb[i, FB_SSSC] = far, side, float(b is lay.sssc)
            fb[i, FB_ON:FB_ON + 3] = 1.0
            if b in lay.trip:
                fb[i, FB_ON + AFTER] = 0.0
        sc = np.zeros(N_S)
        sc[S_M], sc[S_K], sc[S_ZTH], sc[S_WB], sc[S_NL] = ng, nk, self.z_th, mach.omega_b, nl
        sc[S_SSSC_N] = -1
        if lay.sssc is not None:
            s = lay.sssc
            far = s.t if s.f == lay.m_bus else s.f
            z = 1.0 / s.y
            sc[S_SSSC_N], sc[S_SSSC_R], sc[S_SSSC_X] = lay.kept.index(far), z.real, z.imag
            if "sssc" in scn.control.device_list and scn.sssc.u_max >= z.imag:
                raise ParameterError(f"[sssc] u_max = {scn.sssc.u_max!r} must be smaller "
                                     f"than the reactance of {s.name}, {z.imag:.4g} pu")
        mc = np.vstack([wa, wb])
        work, cwork = dynamic.scratch(ng)
        # pd[12]: the load table (its voltages scratch, the last solution kept in nets),
        # pd[13]: each load bus's place in U
        self.pd = (a0, fb, fy, sc, mc, work, mach.G, mach.Ex, mach.T, 1 / mach.y_source,
                   cwork, mach.S, loads.fresh(), lpos)
        self.ng = ng
        self.names = tuple(case.mach.name)
        self.x0 = mach.x0.ravel().copy()
        self.xa = self.x0.copy()
        # per phase: the machines' and load buses' rows, the frame's three, and (in the
        # first phase only) the load buses' voltages last solved, the power flow's at first
        self.nets = np.zeros((3, ng + nl + 4, ng + nl), complex)
        self.nets[0, ng + nl + 3, :nl] = loads.table[:, L_V]
        self._out = np.zeros(K_X + 2 * ng)
        self.csv_columns = _columns(mach)
        self._set_network()

    @staticmethod
    def columns(scn: Scenario) -> tuple[str, ...]:
        """The trajectory file's columns: t (s), the truth (delta_AB, the angle between the
        two sides' inertia centres, rad; omega_AB, its rate, rad/s), the frame (pu), the
        angle of V_M (rad, network frame), each machine's angle (rad) and speed (pu) named by
        bus and id, the commands (pu)."""
        c = plant_group(scn, "case")
        return _columns(load_case(c.raw, c.dyr).mach)

    @property
    def x(self) -> list[float]:
        return self.xa.tolist()

    @x.setter
    def x(self, value: Sequence[float]) -> None:
        self.xa[:] = value

    def _set_network(self) -> None:
        kernel_network(self.pd, np.array(self.u), self.nets, self.t, self.t_on, self.t_off)

    # -- the PlantModel protocol -------------------------------------------------------

    @property
    def angle(self) -> float:
        return float(kernel_angle(self.xa))

    def unsolved(self, t: float) -> CaseError:
        """The error of a network solution that did not converge at t (s): the case, the
        load bus at the lowest voltage of the failing iterate."""
        return dynamic.not_converged(self.case.net, self.loads, self.pd[12], t)

    def step(self) -> None:
        if not kernel_advance(self.pd, self.nets, self.xa, self.t, self.h, self.t_on,
                              self.t_off):
            raise self.unsolved(self.t)
        self.k += 1
        self.counters.steps += 1

    def output(self) -> Output:
        t = self.t
        if not kernel_outputs(self.pd, self.nets, self.xa, t, self.t_on, self.t_off,
                              self._out):
            raise self.unsolved(t)
        o = self._out.tolist()
        return Output(t, o[K_X:], LocalFrame(*o[K_FRAME:K_FRAME + 7]), self.fault_on(t),
                      o[K_TRUTH], o[K_TRUTH + 1], o[K_TH])

    @classmethod
    def kernel(cls, scn: Scenario, clear: float | None = None) -> PlantKernel:
        p = cls(scn, clear=clear)
        return PlantKernel(__name__, p.pd, p.nets.copy(), p.x0.copy(), p.t_on, p.t_off,
                           len(p._out), K_X + 2 * p.ng, p.angle, p.unsolved)

    @staticmethod
    def describe(scn: Scenario) -> Description:
        p = PssePlant(scn.replace(fault__enabled=False))
        f = p.output().frame
        ev = plant_group(scn, "event")
        facts = plant_group(scn, "facts")
        trip = ("self-clearing" if ev.trip == "none" else
                f"cleared by opening {', '.join(b.name for b in p.lay.trip)}")
        sb = p.case.net.sbase
        return Description(
            f.P_A, f"P_A = {f.P_A * sb:.1f} MW into bus {facts.bus} from side A "
                   f"({p.case.mach.kinds()})",
            f"3-phase fault at bus {ev.bus} through {ev.r_f:g} + j{ev.x_f:g} pu, {trip}; "
            "spread = the largest rotor-angle difference between two machines", "spread")

    @staticmethod
    def frame(out: Output) -> tuple[float, ...]:
        return out.frame

    @staticmethod
    def truth(out: Output) -> tuple[float, float]:
        return (out.delta_ab, out.omega_ab)

    @staticmethod
    def nominal_hz(scn: Scenario) -> float:
        c = plant_group(scn, "case")
        return load_case(c.raw, c.dyr).net.case.frequency

    @staticmethod
    def angle_m(out: Output) -> float:
        return out.theta_m

    def state(self, out: Output) -> dict[str, Any]:
        """The truth message's own fields (:data:`TRUTH`)."""
        m = self.ng
        return dict(machine_truth(self.names, out.x[:m], out.x[m:], self.case.mach.M),
                    p_a=out.frame.P_A, fault=bool(out.fault))

    @staticmethod
    def csv_row(out: Output, u: Sequence[float]) -> tuple[float, ...]:
        return (out.t, out.delta_ab, out.omega_ab, *out.frame, out.theta_m, *out.x, *u)


SWING = 0.5  # a mode whose rotor share (pssenet.dynamic.rotor_shares) is above this swings


def small_signal(scn: Scenario) -> tuple[list[Mode], Mode, str]:
    """The seam's small-signal entry: the machines' oscillatory modes at the power flow,
    the devices at rest (:func:`swingloop.pssenet.dynamic.rotor_shares`, checked against ANDES), by
    frequency, and the slowest swing mode tagged (most of its participation in the rotor
    angles and speeds: on a network of machines, the inter-area candidate; an exciter's or
    a governor's slow mode is not it)."""
    c = plant_group(scn, "case")
    case = load_case(c.raw, c.dyr)
    loads = load_model(case.net, case.pf, c.loads, c.load_v_min)
    mu, share, _ = dynamic.rotor_shares(case.net, case.pf, case.mach,
                                        loads=loads if len(loads.bus) else None)
    osc = mu.imag > OSCILLATORY
    rows = sorted(((Mode(complex(z), z.imag / (2 * math.pi), -z.real / abs(z)), float(r))
                   for z, r in zip(mu[osc], share[osc], strict=True)),
                  key=lambda m: m[0].freq_hz)
    swing = [m for m, r in rows if r > SWING]
    if not swing:
        raise CaseError(f"{case.net.case.path}: no oscillatory mode of the rotors")
    return [m for m, _ in rows], swing[0], "slowest swing mode"


__all__ = ["Output", "PssePlant", "load_case", "small_signal"]
