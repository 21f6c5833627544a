"""Machine dynamics of a PSS/E case on the compiled core: GENROU, GENSAL and GENCLS machines with
their controls (:mod:`swingloop.pssenet.controls`: exciters, governors, stabilisers).

The network: constant-admittance loads, every machine a source behind its subtransient
impedance r_a + j x''_d (a GENCLS machine behind ZR + j ZX), Kron-reduced onto the
machines' internal nodes once per topology (:func:`swingloop.pssenet.reduction.spans`),
I = Y_red E''; with ``loads`` = :func:`swingloop.pssenet.loads.load_model` of ``"zip"`` the buses
with
constant-power or constant-current parts are kept too and their voltages solved at every
stage (:func:`swingloop.pssenet.loads.network_currents`; a stage whose solution does not converge
stops the run with a :class:`CaseError` naming the case, the time and the bus). The
equations, their parameters and their units are in docs/MODEL.md ("Machines, exciters,
governors and stabilisers of a PSS/E case", and "Loads"); in short, per machine (pu on
the system base, t in s):

GENROU (round rotor, PSS/E's model; quadratic saturation on the air-gap flux |psi''|)

    psi''_d = g_d1 e'_q + (1 - g_d1) psi_kd,     psi''_q = g_q1 e'_d + (1 - g_q1) psi_kq
    E''     = (psi''_d - j psi''_q) e^{j delta}          (the network frame)
    I_d + j I_q = j e^{-j delta} I                       (the machine's current, dq frame)
    T'_d0 de'_q/dt   = v_f - [e'_q + (x_d - x'_d)(g_d1 I_d - g_d2 psi_kd + g_d2 e'_q)
                              + S_e psi''_d]                      (the bracket: X_ad I_fd)
    T'_q0 de'_d/dt   = -[e'_d + (x_q - x'_q)(g_q2 e'_d - g_q2 psi_kq - g_q1 I_q)
                              + S_e g_qd psi''_q]
    T''_d0 dpsi_kd/dt = e'_q - psi_kd - (x'_d - x_l) I_d
    T''_q0 dpsi_kq/dt = e'_d - psi_kq + (x'_q - x_l) I_q

with g_d1 = (x''_d - x_l)/(x'_d - x_l), g_q1 = (x''_q - x_l)/(x'_q - x_l),
g_d2 = (x'_d - x''_d)/(x'_d - x_l)^2, g_q2 = (x'_q - x''_q)/(x'_q - x_l)^2,
g_qd = (x_q - x_l)/(x_d - x_l), S_e = B (|psi''| - A)^2 / |psi''| above A (else 0), A and
B fitted to S(1.0) and S(1.2); x''_q = x''_d (PSS/E's GENROU).

GENSAL (salient pole, PSS/E's model): the d axis as GENROU's but saturated on e'_q alone
(the bracket's S_e psi''_d becomes S(e'_q) e'_q, S(v) = B (v - A)^2 / v), and on the q axis
one subtransient circuit, psi''_q its state (stored where GENROU keeps psi_kq):

    T''_q0 dpsi''_q/dt = -psi''_q + (x_q - x''_q) I_q,

which is GENROU's q axis with x'_q = x_q unsaturated (a test holds the two together).

GENCLS: E'' = |E'| e^{j delta}, |E'| constant.

Both: d delta/dt = omega_b (omega - 1), M domega/dt = tau_m - tau_e - D (omega - 1),
tau_e = Re(E'' conj(I)) (no speed factor), M = 2 H MBASE / S_b; v_f and tau_m from the
machine's exciter and governor, held at their values at rest where it has none.

Every state starts at the equilibrium of the power flow: the machine's by Newton on its own
equations (:func:`_machine_equilibrium`), its controls' from the field voltage and torque
that needs (:data:`swingloop.pssenet.controls.SETUP`). Integration is explicit RK4 at a fixed step,
the network solved at every stage; a step that contains a switching instant is never taken
(the faults switch at grid instants).

Small signal (:func:`state_matrix`, :func:`modes`): A = df/dx of the same kernel at the
equilibrium on the pre-fault network, by central differences, over the states the models
use (a state whose row and column are both zero is a slot no model fills, and is left out).
"""

from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from swingloop.bus.errors import CaseError, ParameterError
from swingloop.bus.jit import njit
from swingloop.pssenet.blocks import sat
from swingloop.pssenet.controls import (
    E_CODE,
    NE,
    NS,
    NT,
    NX,
    S_CODE,
    SETUP,
    T_CODE,
    Rest,
    clamp,
    exciter,
    governor,
    saturation,
    stabiliser,
)
from swingloop.pssenet.declared import ANDES_WAIVES, check
from swingloop.pssenet.dyr import DyrRecord
from swingloop.pssenet.loads import L_V, MAX_ITER, N_L, Loads, network_currents
from swingloop.pssenet.network import Network
from swingloop.pssenet.powerflow import PowerFlow
from swingloop.pssenet.reduction import SLIP, Event, peak_from_coi, reduced, spans

# the state of one machine, a row of x: its own six, then its controls'
# (:mod:`swingloop.pssenet.controls`: X_E0.., X_G0.., X_S0.., NX in all)
X_DELTA, X_OMEGA, X_E1Q, X_E1D, X_KD, X_KQ = range(6)

# machine parameters, a row of G
(G_CODE, G_M, G_D, G_RA, G_XD, G_XQ, G_X1D, G_X1Q, G_X2, G_XL, G_TD1, G_TQ1, G_TD2,
 G_TQ2, G_SA, G_SB, G_EMAG, G_VF0, G_TM0, G_RATIO) = range(20)
NG = 20

# the models, as the kernel knows them: this table and pssenet.controls.SETUP are the
# whole registry
MACHINE_CODES = {"GENCLS": 0, "GENROU": 1, "GENSAL": 2}
# how a case is read (``convention`` of :func:`dynamics`): as PSS/E's model library and the
# IEEE standard have the models, or as ANDES 2.0 simulates them (asked for, never assumed;
# its differences: the first three each move a trajectory by more than 0.1 degree on one of
# ANDES's own cases; the fourth moves WECC's by 0.03 degree and its fast eigenvalues by 20 1/s)
CONVENTIONS = {
    "psse": "the models as PSS/E's library and IEEE 421.5 have them",
    "andes": "as ANDES 2.0 simulates them: EXDC2's regulator limits constant (not times "
             "V_T), IEEEG1's valve rate limits UO, UC taken on the system base (not "
             "MBASE), ESDC2A's transducer lag TR skipped, ESST3A's source voltage V_E "
             "from the terminal current on the system base (not MBASE), a stabiliser's "
             "accelerating-power input read as tau_m - tau_m0 on the system base (not "
             "P_m - P_e on MBASE), GENROU's X''_d allowed at or below X_l (PSS/E "
             "requires X_l < X''_d; ANDES's equations are the same algebra either way)",
}
KINDS = ("exciter", "governor", "stabiliser")  # a machine's controls, in models' order
SIMULATED = frozenset((*MACHINE_CODES, *SETUP))


@njit
def _emf(x, G, i):
    """E'' of machine i in the network frame."""
    d = x[i, X_DELTA]
    rot = complex(math.cos(d), math.sin(d))
    if G[i, G_CODE] == 0.0:
        return G[i, G_EMAG] * rot
    g_d1 = (G[i, G_X2] - G[i, G_XL]) / (G[i, G_X1D] - G[i, G_XL])
    g_q1 = (G[i, G_X2] - G[i, G_XL]) / (G[i, G_X1Q] - G[i, G_XL])
    psd = g_d1 * x[i, X_E1Q] + (1 - g_d1) * x[i, X_KD]
    if G[i, G_CODE] == 2.0:  # GENSAL: psi''_q is the state
        return complex(psd, -x[i, X_KQ]) * rot
    psq = g_q1 * x[i, X_E1D] + (1 - g_q1) * x[i, X_KQ]
    return complex(psd, -psq) * rot


@njit
def _fluxes(x, G, i, cur):
    """GENROU's (I_d, I_q, X_ad I_fd, X_aq I_1q) for its current cur (network frame);
    GENSAL's (I_d, I_q, X_ad I_fd, 0)."""
    d = x[i, X_DELTA]
    idq = 1j * complex(math.cos(d), -math.sin(d)) * cur
    Id, Iq = idq.real, idq.imag
    xd, xq, x1d, x1q, x2, xl = (G[i, G_XD], G[i, G_XQ], G[i, G_X1D], G[i, G_X1Q],
                                G[i, G_X2], G[i, G_XL])
    g_d1 = (x2 - xl) / (x1d - xl)
    g_q1 = (x2 - xl) / (x1q - xl)
    g_d2 = (x1d - x2) / (x1d - xl) ** 2
    g_q2 = (x1q - x2) / (x1q - xl) ** 2
    g_qd = (xq - xl) / (xd - xl)
    e1q, e1d, kd, kq = x[i, X_E1Q], x[i, X_E1D], x[i, X_KD], x[i, X_KQ]
    psd = g_d1 * e1q + (1 - g_d1) * kd
    if G[i, G_CODE] == 2.0:  # GENSAL: saturated on e'_q alone
        xad_ifd = (e1q + (xd - x1d) * (g_d1 * Id - g_d2 * kd + g_d2 * e1q)
                   + sat(e1q, G[i, G_SA], G[i, G_SB]) * e1q)
        return Id, Iq, xad_ifd, 0.0
    psq = g_q1 * e1d + (1 - g_q1) * kq
    se = sat(math.sqrt(psd * psd + psq * psq), G[i, G_SA], G[i, G_SB])
    xad_ifd = e1q + (xd - x1d) * (g_d1 * Id - g_d2 * kd + g_d2 * e1q) + se * psd
    xaq_i1q = e1d + (xq - x1q) * (g_q2 * e1d - g_q2 * kq - g_q1 * Iq) + se * g_qd * psq
    return Id, Iq, xad_ifd, xaq_i1q


@njit
def _machine_rates(x, G, i, cur, vf, tm, wb, dx):
    """The machine's own rates (delta, omega and the fluxes) for its current cur (network
    frame), field voltage vf and mechanical torque tm; returns tau_e."""
    E = _emf(x, G, i)
    te = (E * cur.conjugate()).real
    w = x[i, X_OMEGA]
    dx[i, X_DELTA] = wb * (w - 1.0)
    dx[i, X_OMEGA] = (tm - te - G[i, G_D] * (w - 1.0)) / G[i, G_M]
    if G[i, G_CODE] == 0.0:
        return te
    Id, Iq, xad_ifd, xaq_i1q = _fluxes(x, G, i, cur)
    xl = G[i, G_XL]
    dx[i, X_E1Q] = (vf - xad_ifd) / G[i, G_TD1]
    dx[i, X_KD] = (x[i, X_E1Q] - x[i, X_KD] - (G[i, G_X1D] - xl) * Id) / G[i, G_TD2]
    if G[i, G_CODE] == 2.0:  # GENSAL
        dx[i, X_KQ] = (-x[i, X_KQ] + (G[i, G_XQ] - G[i, G_X2]) * Iq) / G[i, G_TQ2]
        return te
    dx[i, X_E1D] = -xaq_i1q / G[i, G_TQ1]
    dx[i, X_KQ] = (x[i, X_E1D] - x[i, X_KQ] + (G[i, G_X1Q] - xl) * Iq) / G[i, G_TQ2]
    return te


@njit
def _controls(x, G, Ex, T, S, i, E, cur, zs, dx):
    """(field voltage, mechanical torque) of machine i from its controls (the machine's
    own values where it has none); sets the controls' rates."""
    vph = E - zs * cur
    vt = abs(vph)
    vf = G[i, G_VF0]
    tm = G[i, G_TM0] if T[i, T_CODE] == 0.0 else governor(x, T, i, dx)
    if Ex[i, E_CODE] != 0.0:
        vss = 0.0
        if S[i, S_CODE] != 0.0:
            vss = stabiliser(x, S, i, (E * cur.conjugate()).real, tm, vt,
                             math.atan2(vph.imag, vph.real), dx)
        xad = _fluxes(x, G, i, cur)[2]
        vf = exciter(x, Ex, i, vt, vph, cur * G[i, G_RATIO], xad, vss, dx)
    return vf, tm


@njit
def deriv(x, Yr, G, Ex, T, S, zs, wb, dx, E, cur, ld):
    """dx/dt of every machine with its controls on the network Yr (Y_red, or the table Y_n
    with the load buses of ``ld``: :mod:`swingloop.pssenet.loads`); E and cur (complex, one per
    machine) are scratch for the EMFs and the currents. False when the load buses' voltages
    did not converge (dx is then that of the last iterate)."""
    n = x.shape[0]
    for i in range(n):
        E[i] = _emf(x, G, i)
    ok = network_currents(Yr, E, cur, ld)
    for i in range(n):
        vf, tm = _controls(x, G, Ex, T, S, i, E[i], cur[i], zs[i], dx)
        _machine_rates(x, G, i, cur[i], vf, tm, wb, dx)
    return ok


@njit
def rk4_step(x, Yr, G, Ex, T, S, zs, wb, h, work, cwork, ld):
    """One RK4 step of h from x (n, NX) in place on the network Yr; ``work`` (6, n, NX)
    and ``cwork`` (2, n) complex are scratch, ``ld`` the load table (no rows: every load
    an admittance in Yr). The limited states are clipped to their limits after the step (at
    the terminal voltage of the last stage). False when a stage's network solution did not
    converge."""
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    E, cur = cwork[0], cwork[1]
    ok = deriv(x, Yr, G, Ex, T, S, zs, wb, k1, E, cur, ld)
    xt[:] = x + 0.5 * h * k1
    ok &= deriv(xt, Yr, G, Ex, T, S, zs, wb, k2, E, cur, ld)
    xt[:] = x + 0.5 * h * k2
    ok &= deriv(xt, Yr, G, Ex, T, S, zs, wb, k3, E, cur, ld)
    xt[:] = x + h * k3
    ok &= deriv(xt, Yr, G, Ex, T, S, zs, wb, k4, E, cur, ld)
    x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    for i in range(x.shape[0]):
        clamp(x, Ex, T, i, abs(E[i] - zs[i] * cur[i]))
    return ok


def scratch(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The (work, cwork) buffers of :func:`rk4_step` for n machines (the rates of the
    states a machine's models lack stay zero)."""
    return np.zeros((6, n, NX)), np.zeros((2, n), np.complex128)


@njit
def rk4_span(x, Yr, G, Ex, T, S, zs, wb, h, steps, out, k0, work, cwork, ld):
    """``steps`` RK4 steps of h from x in place; out[k0 + s] = the rotor angles after
    step s. Returns the steps taken: fewer than ``steps`` when a network solution did not
    converge (the step that failed is not counted)."""
    for s in range(steps):
        if not rk4_step(x, Yr, G, Ex, T, S, zs, wb, h, work, cwork, ld):
            return s
        for i in range(x.shape[0]):
            out[k0 + s, i] = x[i, X_DELTA]
    return steps


@dataclass
class Dynamics:
    """The machines of a case with their controls, on the system base, at the equilibrium
    of the power flow."""

    bus: np.ndarray  # int, each machine's terminal bus index
    name: list[str]  # "BUS:ID"
    models: list[tuple[str, str, str, str]]  # (machine, exciter, governor, stabiliser)
    y_source: np.ndarray  # complex 1/(r_a + j x''_d)
    G: np.ndarray  # (n, NG)
    Ex: np.ndarray  # (n, NE)
    T: np.ndarray  # (n, NT)
    S: np.ndarray  # (n, NS)
    x0: np.ndarray  # (n, NX), the equilibrium
    omega_b: float

    @property
    def M(self) -> np.ndarray:
        return self.G[:, G_M]

    def kinds(self) -> str:
        """"4 machines (GENROU 4; EXDC2 4; TGOV1 4)": how many, of which models."""
        counts: list[dict[str, int]] = [{} for _ in range(1 + len(KINDS))]
        for row in self.models:
            for c, m in zip(counts, row, strict=True):
                if m != "none":
                    c[m] = c.get(m, 0) + 1
        return f"{len(self.models)} machines (" + "; ".join(
            ", ".join(f"{m} {n}" for m, n in sorted(c.items())) for c in counts if c) + ")"


def _machine_equilibrium(G: np.ndarray, i: int, v: complex, cur: complex,
                         wb: float, where: str) -> tuple[list[int], np.ndarray]:
    """The machine's flux states at rest (their columns, their values) and its field voltage
    (the last value), for terminal voltage v and current cur (network frame): Newton on the
    machine's own equations, E''(x) = v + (r_a + j x''_d) cur and every flux rate zero
    (GENSAL has no e'_d)."""
    ra, xq, x2 = G[i, G_RA], G[i, G_XQ], G[i, G_X2]
    salient = G[i, G_CODE] == 2.0
    cols = [X_DELTA, X_E1Q, X_KD, X_KQ] if salient else [X_DELTA, X_E1Q, X_E1D, X_KD, X_KQ]
    rates = cols[1:]
    eq = v + complex(ra, xq) * cur  # the q axis, unsaturated
    d0 = math.atan2(eq.imag, eq.real)
    target = v + complex(ra, x2) * cur
    x = np.zeros((len(G), NX))
    dx = np.zeros((len(G), NX))

    def residual(z: np.ndarray) -> np.ndarray:
        x[i, cols] = z[:-1]
        x[i, X_OMEGA] = 1.0
        _machine_rates(x, G, i, cur, z[-1], 0.0, wb, dx)
        e = _emf(x, G, i) - target
        return np.array([e.real, e.imag, *dx[i, rates]])

    rot = 1j * complex(math.cos(d0), -math.sin(d0))
    idq, vdq = rot * cur, rot * v
    Id, Iq = idq.real, idq.imag
    e1q0 = vdq.imag + ra * Iq + G[i, G_X1D] * Id
    kd0 = e1q0 - (G[i, G_X1D] - G[i, G_XL]) * Id
    vf0 = e1q0 + (G[i, G_XD] - G[i, G_X1D]) * Id
    if salient:
        guess = np.array([d0, e1q0, kd0, (xq - x2) * Iq, vf0])
    else:
        e1d0 = (xq - G[i, G_X1Q]) * Iq
        guess = np.array([d0, e1q0, e1d0, kd0, e1d0 + (G[i, G_X1Q] - G[i, G_XL]) * Iq, vf0])
    z, info, ok, msg = scipy.optimize.fsolve(residual, guess, xtol=1e-13, full_output=True)
    if ok != 1 or np.max(np.abs(residual(z))) > 1e-9:
        raise CaseError(f"{where}: no equilibrium of its model at the power flow ({msg})")
    return cols, z


def dynamics(net: Network, pf: PowerFlow, dyr: list[DyrRecord], dyr_path: str = "DYR", *,
             convention: str = "psse") -> Dynamics:
    """Every generator in service with its machine, exciter, governor and stabiliser
    records; a generator without a machine model, or with a model swingloop does not
    simulate, is an error naming it (no silent substitution); so is a constant out of its
    declared range (:mod:`swingloop.pssenet.declared`), named with ``dyr_path`` and its line.
    ``convention``: one of :data:`CONVENTIONS`."""
    if convention not in CONVENTIONS:
        raise CaseError(f"convention = {convention!r} is not one of "
                        f"{', '.join(CONVENTIONS)}")
    sb, wb = net.sbase, 2 * math.pi * net.case.frequency
    by_kind: dict[str, dict[tuple[int, str], DyrRecord]] = {}
    for r in dyr:
        by_kind.setdefault(r.kind, {})[(r.bus, r.id)] = r
    by_gen = {(n, i): (p, q) for n, i, p, q in pf.gen_pq()}
    n = len(net.gens)
    tables = {"Ex": np.zeros((n, NE)), "T": np.zeros((n, NT)), "S": np.zeros((n, NS))}
    G = np.zeros((n, NG))
    x0 = np.zeros((n, NX))
    bus, name, models, ys = [], [], [], []
    for i, g in enumerate(net.gens):
        key = (g["number"], g["id"])
        where = f"{net.case.path}:{g['line']}: generator {g['number']}:{g['id']}"
        rec = by_kind.get("machine", {}).get(key)
        if rec is None:
            other = by_kind.get("unknown", {}).get(key)
            raise CaseError(f"{where} has no machine model in the DYR file" + (
                "" if other is None else f" swingloop knows (its {other.model}, line "
                f"{other.line}, is none of {', '.join(MACHINE_CODES)})"))
        if rec.model not in MACHINE_CODES:
            raise CaseError(f"{where} is {rec.model} (line {rec.line}); swingloop simulates "
                            f"{', '.join(MACHINE_CODES)}")
        ctl = [by_kind.get(kind, {}).get(key) for kind in KINDS]
        for r in ctl:
            if r is not None and r.model not in SIMULATED:
                raise CaseError(f"{where}: its {r.kind} {r.model} (line {r.line}) is not "
                                f"one swingloop simulates ({', '.join(sorted(SIMULATED))})")
        if rec.model == "GENCLS" and (ctl[0] or ctl[2]):
            r = ctl[0] or ctl[2]
            raise CaseError(f"{where} is GENCLS, whose field is constant: its {r.kind} "
                            f"{r.model} (line {r.line}) has nothing to act on")
        if ctl[2] is not None and ctl[0] is None:
            raise CaseError(f"{where}: its stabiliser {ctl[2].model} (line {ctl[2].line}) "
                            "has no exciter to act through")
        for r in (rec, *ctl):
            if r is not None:
                check(dyr_path, r, waive=ANDES_WAIVES if convention == "andes" else None)
        ratio = sb / g["mbase"]  # an impedance on MBASE times this is on S_b
        p, q = by_gen[key]
        k = g["bus"]
        v = complex(pf.V[k])
        cur = np.conj(complex(p, q) / sb / v)
        zs = _set_machine(G, x0, i, rec, g, v, cur, ratio, wb, where)
        x0i = x0.copy()
        te = G[i, G_TM0] = _machine_rates(x0i, G, i, cur, G[i, G_VF0], 0.0, wb,
                                          np.zeros_like(x0))
        xad = _fluxes(x0i, G, i, cur)[2] if G[i, G_CODE] else 0.0
        rest = Rest(vf=G[i, G_VF0], tm=te, vt=abs(v), v=v, cur_m=cur * ratio, xad=xad,
                    te=te, ratio=ratio, andes=convention == "andes", wb=wb)
        # the stabiliser first: its output at rest is what the exciter's V_ref offsets
        for r in (ctl[2], ctl[0], ctl[1]):
            if r is None:
                continue
            table, code, setup = SETUP[r.model]
            tables[table][i, 0] = code
            setup(tables[table], x0, i, r, rest, f"{dyr_path}:{r.line}: {r.model} of "
                                                 f"machine {r.bus}:{r.id}")
            if r is ctl[2]:
                rest = rest._replace(vss=stabiliser(x0, tables["S"], i, te, te, abs(v),
                                                    cmath.phase(v),
                                                    np.zeros_like(x0)))
        bus.append(k)
        name.append(f"{g['number']}:{g['id']}")
        models.append((rec.model, *(r.model if r else "none" for r in ctl)))
        ys.append(1 / zs)
    return Dynamics(bus=np.array(bus, int), name=name, models=models,
                    y_source=np.array(ys), G=G, Ex=tables["Ex"], T=tables["T"],
                    S=tables["S"], x0=x0, omega_b=wb)


def _set_machine(G: np.ndarray, x0: np.ndarray, i: int, rec: DyrRecord, g: dict, v: complex,
                 cur: complex, ratio: float, wb: float, where: str) -> complex:
    """Machine i's row of G and its state at rest; returns its source impedance."""
    pp = rec.params or {}
    G[i, G_M] = 2 * pp["H"] / ratio
    G[i, G_D] = pp["D"] / ratio
    G[i, G_RATIO] = ratio
    x0[i, X_OMEGA] = 1.0
    if rec.model == "GENCLS":
        zs = g["zsource"] * ratio
        if abs(zs) == 0:
            raise CaseError(f"{where}: ZR + jZX = 0; a classical machine needs x'd > 0")
        e = v + zs * cur
        G[i, G_EMAG] = abs(e)
        x0[i, X_DELTA] = math.atan2(e.imag, e.real)
        return zs
    G[i, G_CODE] = MACHINE_CODES[rec.model]
    G[i, G_RA] = g["zsource"].real * ratio
    salient = rec.model == "GENSAL"  # no q-axis transient circuit: x'_q = x_q, no T'_q0
    for col, key in ((G_XD, "Xd"), (G_XQ, "Xq"), (G_X1D, "Xd_p"),
                     (G_X1Q, "Xq" if salient else "Xq_p"), (G_X2, "Xd_pp"), (G_XL, "Xl")):
        G[i, col] = pp[key] * ratio
    for col, key in ((G_TD1, "Tdo_p"), (G_TQ1, "Tdo_p" if salient else "Tqo_p"),
                     (G_TD2, "Tdo_pp"), (G_TQ2, "Tqo_pp")):
        G[i, col] = pp[key]
    s12 = pp["S1_2"] if pp["S1_2"] != 0 else 1.0
    G[i, G_SA], G[i, G_SB] = saturation(where, "S(1.0) = S1_0, S(1.2) = S1_2", 1.0,
                                        pp["S1_0"], 1.2, s12)
    cols, z = _machine_equilibrium(G, i, v, cur, wb, where)
    x0[i, cols] = z[:-1]
    G[i, G_VF0] = z[-1]
    return complex(G[i, G_RA], G[i, G_X2])


def _table(loads: Loads | None) -> np.ndarray:
    """The load table to run on: a fresh copy, or no rows (every load an admittance)."""
    return loads.fresh() if loads is not None else np.zeros((0, N_L), np.complex128)


def not_converged(net: Network, loads: Loads, ld: np.ndarray, t: float) -> CaseError:
    """The error of a network solution that did not converge at t (s), naming the case and
    the load bus at the lowest voltage of the last iterate."""
    v = np.abs(ld[:, L_V])
    k = int(np.nanargmin(np.where(np.isfinite(v), v, np.nan))) if np.isfinite(v).any() else 0
    return CaseError(f"{net.case.path}: loads = {loads.model!r}: the network solution did "
                     f"not converge at t = {t:.4f} s (Newton on the load buses' voltages from "
                     f"three starts, {MAX_ITER} steps each; lowest |V| {v[k]:.3g} pu at bus "
                     f"{net.numbers[loads.bus[k]]}): raise load_v_min (now "
                     f"{loads.v_min:g} pu) so that constant-power and constant-current "
                     "parts turn into admittances sooner")


def trajectory(net: Network, pf: PowerFlow, dyn: Dynamics, event: Event, *,
               duration: float, h: float = 1e-3,
               loads: Loads | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(t, delta): the rotor angles (rad, a column per machine) at every grid instant;
    ``loads`` (:func:`swingloop.pssenet.loads.load_model`; None: every load an admittance)."""
    plan = spans(net, event, functools.partial(reduced, net, pf, dyn, loads=loads),
                 duration=duration, h=h)
    x = dyn.x0.copy()
    out = np.empty((plan[-1][1] + 1, len(dyn.bus)))
    out[0] = x[:, X_DELTA]
    zs = 1 / dyn.y_source
    work, cwork = scratch(len(dyn.bus))
    ld = _table(loads)
    k = 0
    for Yr, k_stop in plan:
        if k_stop > k:
            done = rk4_span(x, Yr, dyn.G, dyn.Ex, dyn.T, dyn.S, zs, dyn.omega_b, h,
                            k_stop - k, out, k + 1, work, cwork, ld)
            if done < k_stop - k and loads is not None:
                raise not_converged(net, loads, ld, (k + done) * h)
        k = k_stop
    return np.arange(len(out)) * h, out


def state_matrix(net: Network, pf: PowerFlow, dyn: Dynamics, *, eps: float = 1e-6,
                 loads: Loads | None = None) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """A = df/dx (1/s) at the equilibrium on the pre-fault network, and the states it spans
    as (machine, column of the state row), by differences of :func:`deriv` with step
    ``eps`` (with ``loads``, :func:`trajectory`'s, the load buses' voltages solved in
    each difference, from the power flow's, so that a state no model reads moves nothing).
    For GENCLS machines it is the classical linearisation,
    d(Delta delta)/dt = omega_b Delta omega,
    M d(Delta omega)/dt = -sum_j K_ij Delta delta_j - D Delta omega, with the synchronising
    coefficients K_ij = dP_e,i/d delta_j. One eigenvalue is 0 (the angle reference).

    The limits are linearised as free: where a model rests exactly at one of its limits (a
    governor's valve at its stop, say), an entry's two one-sided differences disagree, the
    limited side's being zero; the entry is then the one-sided difference (second order) of
    the side where the model still moves, the larger. Elsewhere the difference is central
    (entries good to about 1e-9 relative)."""
    Yr = reduced(net, pf, dyn, loads=loads)
    zs = 1 / dyn.y_source
    n = len(dyn.bus)
    _, cwork = scratch(n)
    E, cur = cwork[0], cwork[1]
    start = _table(loads)
    ld = start.copy()

    def f(k: int, step: float) -> np.ndarray:
        x = dyn.x0.copy()
        x.flat[k] += step
        dx = np.zeros_like(x)
        ld[:] = start  # every difference from the same start: a state no model reads
        if not deriv(x, Yr, dyn.G, dyn.Ex, dyn.T, dyn.S, zs, dyn.omega_b, dx, E, cur, ld):
            raise not_converged(net, loads, ld, 0.0)
        return dx.ravel()

    f0 = f(0, 0.0)
    full = np.zeros((n * NX, n * NX))
    for k in range(n * NX):
        up, down = f(k, eps), f(k, -eps)
        fwd, bwd = (up - f0) / eps, (f0 - down) / eps
        full[:, k] = (up - down) / (2 * eps)
        kink = np.abs(fwd - bwd) > 1e-4 * (1.0 + np.abs(fwd + bwd))
        if kink.any():
            fwd2 = (4 * up - f(k, 2 * eps) - 3 * f0) / (2 * eps)
            bwd2 = (3 * f0 - 4 * down + f(k, -2 * eps)) / (2 * eps)
            full[kink, k] = np.where(np.abs(fwd2) >= np.abs(bwd2), fwd2, bwd2)[kink]
    used = np.flatnonzero(np.any(full != 0, axis=0) | np.any(full != 0, axis=1))
    return full[np.ix_(used, used)], [(int(k) // NX, int(k) % NX) for k in used]


def modes(net: Network, pf: PowerFlow, dyn: Dynamics, *,
          loads: Loads | None = None) -> np.ndarray:
    """The eigenvalues (1/s, complex) of :func:`state_matrix`, sorted by frequency then by
    real part."""
    mu = np.linalg.eigvals(state_matrix(net, pf, dyn, loads=loads)[0])
    return mu[np.lexsort((mu.real, mu.imag))]


def rotor_shares(net: Network, pf: PowerFlow, dyn: Dynamics, *, loads: Loads | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(eigenvalues as :func:`modes` sorts them, each one's rotor share, the machine with
    the largest rotor part in it): the participation factors p_ki = |v_ki w_ik| of the
    states (right and left eigenvectors), summed over the rotor angles and speeds and over
    every state; a share near 1 is a swing (electromechanical) mode."""
    A, keep = state_matrix(net, pf, dyn, loads=loads)
    mu, right = np.linalg.eig(A)
    part = np.abs(right * np.linalg.inv(right).T)  # column k: the states' part in mode k
    rotor = np.array([c in (X_DELTA, X_OMEGA) for _, c in keep])
    machine = np.array([m for m, _ in keep])
    total = part.sum(axis=0)
    share = part[rotor].sum(axis=0) / np.where(total > 0, total, 1.0)
    top = np.array([machine[rotor][np.argmax(part[rotor, k])] for k in range(len(mu))])
    order = np.lexsort((mu.real, mu.imag))
    return mu[order], share[order], top[order]


@dataclass
class Cct:
    """A critical clearing time search: ``cct`` the longest fault (s, on the grid of h)
    after which synchronism holds; ``None`` when it holds at ``longest`` too, or when it is
    lost even with the fault cleared at once (``lost_at_once``: the trip alone loses it);
    ``runs`` the trajectories it took."""

    cct: float | None
    longest: float
    h: float
    runs: int
    lost_at_once: bool = False


def cct(net: Network, pf: PowerFlow, mach: Dynamics, event: Event, *, duration: float,
        h: float = 1e-3, longest: float = 1.0, loads: Loads | None = None) -> Cct:
    """Bisection on the fault's length in steps of h, from 0 to ``longest`` (s), the
    event's branches opened at clearing and ``duration`` simulated each run (synchronism
    assumed lost for every longer fault once it is lost for one). The fault starts at the
    grid instant nearest ``event.t_fault``."""
    k_on = round(event.t_fault / h)
    if not (math.isfinite(longest) and h <= longest and (k_on + round(longest / h)) * h
            <= duration + 1e-9):
        raise ParameterError(f"longest = {longest!r} s: the longest fault tried must be at "
                             f"least one step ({h:g} s) and end within the duration "
                             f"({duration:g} s, the fault at {k_on * h:g} s)")
    span = round(longest / h)

    def lost(k: int) -> bool:
        ev = Event(event.bus, k_on * h, (k_on + k) * h, event.trip, event.z_fault)
        _, delta = trajectory(net, pf, mach, ev, duration=duration, h=h, loads=loads)
        return peak_from_coi(delta, mach.M)[0] > SLIP

    if lost(0):  # the trip alone (or nothing at all) loses synchronism
        return Cct(None, longest, h, 1, lost_at_once=True)
    if not lost(span):
        return Cct(None, longest, h, 2)
    lo, hi, runs = 0, span, 2  # lo holds, hi loses
    while hi - lo > 1:
        mid = (lo + hi) // 2
        runs += 1
        if lost(mid):
            hi = mid
        else:
            lo = mid
    return Cct(lo * h, longest, h, runs)
