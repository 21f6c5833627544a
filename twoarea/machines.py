"""The two-area system's machines: derivatives, currents and RK4, on Python floats.

Four generators (G1, G2 in area 1; G3, G4 in area 2); nine states per machine,
``delta, omega, e'q, e'd, psi1d, psi2q, e_fd, p_v, p_r`` (p_v valve, p_r reheater).
Machine base; the network frame phasor of a dq quantity is
``(d + j q) exp(j (delta - pi/2))``. Every level has::

    d delta/dt = omega_s (omega - 1)
    2H d omega/dt = p_m - p_ag - D (omega - 1),   p_ag = Re(V_t conj I) + R_a |I|^2

- ``subtransient`` (GENROU without saturation, ANDES's equations), stator behind
  ``R_a + j x''`` with ``psi''d = g_d1 e'q + (1 - g_d1) psi1d``,
  ``psi''q = g_q1 e'd + (1 - g_q1) psi2q``, ``v_d = psi''q - R_a i_d + x'' i_q``,
  ``v_q = psi''d - R_a i_q - x'' i_d``, ``g_d1 = (x'' - x_l)/(x'd - x_l)``,
  ``g_d2 = (x'd - x'')/(x'd - x_l)^2`` (q alike)::

      T'd0  de'q/dt  = e_fd - e'q - (x_d - x'd)(g_d1 i_d - g_d2 psi1d + g_d2 e'q)
      T'q0  de'd/dt  = -e'd - (x_q - x'q)(g_q2 e'd - g_q2 psi2q - g_q1 i_q)
      T''d0 dpsi1d/dt = -psi1d + e'q - (x'd - x_l) i_d
      T''q0 dpsi2q/dt = -psi2q + e'd + (x'q - x_l) i_q

- ``two_axis``: the single-machine model's level, ``v_d = e'd - R_a i_d + x'q i_q``,
  ``v_q = e'q - R_a i_q - x'd i_d``, ``T'd0 de'q/dt = -e'q - (x_d - x'd) i_d + e_fd``,
  ``T'q0 de'd/dt = -e'd + (x_q - x'q) i_q``;
- ``classical``: constant ``|E'|`` behind ``R_a + j x'd``, constant ``p_m`` (GENCLS).

Exciter and governor (subtransient and two_axis; held at their limits without windup)::

    T_A de_fd/dt = -e_fd + e_fd0 + K_A (V_ref - |V_t|)
    T_1 dp_v/dt  = -p_v + P_ref - (omega - 1) / R,   T_3 dp_r/dt = p_v - p_r
    p_m = p_r + (T_2 / T_3)(p_v - p_r)

(ANDES's SEXS with T_A = T_B and TGOV1; without them e_fd and p_m stay constant.)

The network (``twoarea.network``) is linear with ``V_T = Z_T I``. A stator with one
reactance on both axes (subtransient, classical) gives the currents from one complex 4 x 4
product, ``I = (Z_T + z I_4)^-1 E_net`` computed once per configuration; the salient
two-axis stator solves a real 8 x 8 system per evaluation,
``(A + blockdiag(R_i Z_i R_i^T)) I = [R_i (e'd_i, e'q_i)]``.

The state is one flat list, row-major: ``x[4 r + i]`` is row r of machine i (rows above),
so RK4 is a comprehension over 36 floats and a step costs about 0.1 ms in CPython (numpy on
arrays of four would cost several times that in call overhead).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from twoarea.ops import ScalarOps

N_GEN = 4
STATES = ("delta", "omega", "eqp", "edp", "psi1d", "psi2q", "efd", "pv", "pr")
N_X = len(STATES) * N_GEN
ROWS = {"subtransient": (0, 1, 2, 3, 4, 5, 6, 7, 8), "two_axis": (0, 1, 2, 3, 6, 7, 8),
        "classical": (0, 1)}  # the rows each level integrates (exciter, governor on)
G = range(N_GEN)
# offsets of the rows in the flat state
D0, W0, EQ, ED, P1D, P2Q, EFD, PV, PR = (4 * r for r in range(len(STATES)))


class Constants(NamedTuple):
    """Machine, exciter and governor data on the machine base (per-machine lists)."""

    level: str
    k: float  # S_base / S_n: machine-base impedance -> system base, system current -> machine
    omega_s: float
    inv_2H: tuple[float, ...]
    D: float
    x_d: float
    xd_p: float
    x_q: float
    xq_p: float  # = xd_p at the classical level
    x_l: float
    R_a: float
    inv_Td0: float
    inv_Tq0: float
    inv_Td0pp: float
    inv_Tq0pp: float
    gd1: float
    gq1: float
    gd2: float
    gq2: float
    K_A: float
    inv_TA: float
    E_min: float
    E_max: float
    inv_R: float
    inv_T1: float
    inv_T3: float
    hp: float  # T_2 / T_3
    P_min: float
    P_max: float
    efd0: tuple[float, ...]
    V_ref: tuple[float, ...]
    P_ref: tuple[float, ...]
    Z: np.ndarray  # (2, 2) two-axis stator impedance, system base: v_dq = e_dq - Z i_dq
    z_gen: complex | None  # one-reactance stator impedance, system base (None: salient)
    exciter: bool
    governor: bool


def constants(m: Any, ex: Any, gov: Any, k: float, f_nominal: float, h: Any,
              efd0: Any, v_ref: Any, p_ref: Any) -> Constants:
    lvl = m.level
    xq_p = m.xq_prime if lvl != "classical" else m.xd_prime
    x_s = {"subtransient": m.xd_pp, "classical": m.xd_prime}.get(lvl)
    dyn = lvl != "classical"
    tup = lambda a: tuple(float(v) for v in a)  # noqa: E731
    return Constants(
        lvl, k, 2.0 * math.pi * f_nominal, tup(0.5 / np.asarray(h)), m.D, m.x_d, m.xd_prime,
        m.x_q, xq_p, m.x_l, m.R_a, 1.0 / m.Td0_prime, 1.0 / m.Tq0_prime, 1.0 / m.Td0_pp,
        1.0 / m.Tq0_pp, (m.xd_pp - m.x_l) / (m.xd_prime - m.x_l),
        (m.xd_pp - m.x_l) / (m.xq_prime - m.x_l),
        (m.xd_prime - m.xd_pp) / (m.xd_prime - m.x_l) ** 2,
        (m.xq_prime - m.xd_pp) / (m.xq_prime - m.x_l) ** 2, ex.K_A, 1.0 / ex.T_A, ex.E_min,
        ex.E_max, 1.0 / gov.R, 1.0 / gov.T_1, 1.0 / gov.T_3, gov.T_2 / gov.T_3, gov.P_min,
        gov.P_max, tup(efd0), tup(v_ref), tup(p_ref),
        k * np.array([[m.R_a, -xq_p], [m.xd_prime, m.R_a]]),
        None if x_s is None else k * complex(m.R_a, x_s), dyn and ex.enabled,
        dyn and gov.enabled)


class Network(NamedTuple):
    """A network configuration as the machines need it (complex entries as lists)."""

    Z_T: list[list[complex]]  # V_T = Z_T I
    W: list[list[complex]] | None  # I = W E_net for a one-reactance stator
    A: np.ndarray  # (8, 8) real form of Z_T, for the salient stator


class Solution(NamedTuple):
    """The algebraic part at one state (per-machine lists)."""

    I: list[complex]  # noqa: E741 - generator currents, system base, network frame
    V_T: list[complex]  # terminal voltages
    i_d: list[float]  # machine-base dq currents
    i_q: list[float]
    p_ag: list[float]  # air-gap power, machine base


# indices of the 2x2 diagonal blocks of the 8 x 8 system, for a (4, 2, 2) array of blocks
_BR = np.array([2 * i + a for i in G for a in (0, 0, 1, 1)])
_BC = np.array([2 * i + b for i in G for b in (0, 1, 0, 1)])


def _salient(sd: list[float], cd: list[float], e_d: list[float], e_q: list[float],
             net: Network, c: Constants) -> list[complex]:
    """Currents of the two-axis stator: (A + blockdiag(R Z R^T)) I = [R e_dq]."""
    s, co = np.array(sd), np.array(cd)
    rot = np.empty((N_GEN, 2, 2))  # [d, q] -> [Re, Im]
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1] = s, co, -co, s
    big = net.A.copy()
    big[_BR, _BC] += (rot @ c.Z @ rot.transpose(0, 2, 1)).reshape(-1)
    e = np.empty(2 * N_GEN)
    e[0::2] = np.array(e_d) * s + np.array(e_q) * co
    e[1::2] = np.array(e_q) * s - np.array(e_d) * co
    sol = np.linalg.solve(big, e)
    return [complex(sol[2 * i], sol[2 * i + 1]) for i in G]


def solve(x: list[Any], net: Network, c: Constants, ops: Any = ScalarOps) -> Solution:
    """Generator currents and terminal quantities for state x under network net (floats,
    or with ``ops = ArrayOps`` arrays over lanes, the network's W entries per lane too)."""
    sin, cos = ops.sin, ops.cos
    sd = [sin(x[0]), sin(x[1]), sin(x[2]), sin(x[3])]
    cd = [cos(x[0]), cos(x[1]), cos(x[2]), cos(x[3])]
    if c.level == "subtransient":
        a, b = c.gq1, c.gd1
        e_d = [a * x[ED + i] + (1.0 - a) * x[P2Q + i] for i in G]
        e_q = [b * x[EQ + i] + (1.0 - b) * x[P1D + i] for i in G]
    else:
        e_d, e_q = x[ED:ED + 4], x[EQ:EQ + 4]
    if net.W is not None:
        cplx = ops.cplx
        en = [cplx(e_d[i] * sd[i] + e_q[i] * cd[i], e_q[i] * sd[i] - e_d[i] * cd[i])
              for i in G]
        e0, e1, e2, e3 = en
        cur = [w[0] * e0 + w[1] * e1 + w[2] * e2 + w[3] * e3 for w in net.W]
        z = c.z_gen  # one reactance: V_t = E_net - z I, in any frame
        v_t = [e - z * i for e, i in zip(en, cur, strict=True)]
    else:
        cur = _salient(sd, cd, e_d, e_q, net, c)
        i0, i1, i2, i3 = cur
        v_t = [z[0] * i0 + z[1] * i1 + z[2] * i2 + z[3] * i3 for z in net.Z_T]
    k, r = c.k, c.R_a * c.k
    i_d, i_q, p_ag = [], [], []
    for i in G:
        ii, v = cur[i], v_t[i]
        re, im = ii.real, ii.imag
        i_d.append((sd[i] * re - cd[i] * im) * k)
        i_q.append((cd[i] * re + sd[i] * im) * k)
        p_ag.append((v.real * re + v.imag * im + r * (re * re + im * im)) * k)
    return Solution(cur, v_t, i_d, i_q, p_ag)


def derivatives(x: list[Any], net: Network, c: Constants, s: Solution | None = None,
                ops: Any = ScalarOps) -> list[Any]:
    """dx/dt (flat, like x); rows a level does not integrate are zero. ``s``: the solution
    at x when the caller has it already."""
    if s is None:
        s = solve(x, net, c, ops)
    dx = [0.0] * N_X
    hp, ws, dmp, inv2h, p_ag = c.hp, c.omega_s, c.D, c.inv_2H, s.p_ag
    for i in G:
        dw = x[W0 + i] - 1.0
        dx[D0 + i] = ws * dw
        pr = x[PR + i]
        dx[W0 + i] = (pr + hp * (x[PV + i] - pr) - p_ag[i] - dmp * dw) * inv2h[i]
    if c.level == "classical":
        return dx
    a_d, a_q = c.x_d - c.xd_p, c.x_q - c.xq_p
    i_ds, i_qs = s.i_d, s.i_q
    if c.level == "subtransient":
        gd1, gd2, gq1, gq2 = c.gd1, c.gd2, c.gq1, c.gq2
        b_d, b_q = c.xd_p - c.x_l, c.xq_p - c.x_l
        t_d, t_q, t_dd, t_qq = c.inv_Td0, c.inv_Tq0, c.inv_Td0pp, c.inv_Tq0pp
        for i in G:
            eqp, edp, i_d, i_q = x[EQ + i], x[ED + i], i_ds[i], i_qs[i]
            p1, p2 = x[P1D + i], x[P2Q + i]
            dx[EQ + i] = (x[EFD + i] - eqp - a_d * (gd1 * i_d + gd2 * (eqp - p1))) * t_d
            dx[ED + i] = -(edp + a_q * (gq2 * (edp - p2) - gq1 * i_q)) * t_q
            dx[P1D + i] = (eqp - p1 - b_d * i_d) * t_dd
            dx[P2Q + i] = (edp - p2 + b_q * i_q) * t_qq
    else:
        t_d, t_q = c.inv_Td0, c.inv_Tq0
        for i in G:
            dx[EQ + i] = (x[EFD + i] - x[EQ + i] - a_d * i_ds[i]) * t_d
            dx[ED + i] = (a_q * i_qs[i] - x[ED + i]) * t_q
    if c.exciter:
        e_max, e_min, k_a, t_a, v_t = c.E_max, c.E_min, c.K_A, c.inv_TA, s.V_T
        efd0, v_ref = c.efd0, c.V_ref
        for i in G:  # held at a limit while pushing outwards: d (1 - held), floats or arrays
            e = x[EFD + i]
            d = (efd0[i] - e + k_a * (v_ref[i] - abs(v_t[i]))) * t_a
            dx[EFD + i] = d * (1.0 - (((e >= e_max) & (d > 0)) | ((e <= e_min) & (d < 0))))
    if c.governor:
        p_max, p_min, inv_r, t_1, t_3, p_ref = (c.P_max, c.P_min, c.inv_R, c.inv_T1, c.inv_T3,
                                                c.P_ref)
        for i in G:
            pv = x[PV + i]
            d = (p_ref[i] - pv - (x[W0 + i] - 1.0) * inv_r) * t_1
            dx[PV + i] = d * (1.0 - (((pv >= p_max) & (d > 0)) | ((pv <= p_min) & (d < 0))))
            dx[PR + i] = (pv - x[PR + i]) * t_3
    return dx


def rk4(x: list[Any], net: Network, c: Constants, h: Any, s: Solution | None = None,
        ops: Any = ScalarOps) -> list[Any]:
    """One classical RK4 step of length h (limited states clipped after it); ``s`` the
    solution at x under net, when known."""
    k1 = derivatives(x, net, c, s, ops)
    hh = 0.5 * h
    k2 = derivatives([a + hh * b for a, b in zip(x, k1, strict=True)], net, c, None, ops)
    k3 = derivatives([a + hh * b for a, b in zip(x, k2, strict=True)], net, c, None, ops)
    k4 = derivatives([a + h * b for a, b in zip(x, k3, strict=True)], net, c, None, ops)
    h6 = h / 6.0
    out = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
           for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)]
    if c.exciter:
        for i in G:
            out[EFD + i] = ops.clip(out[EFD + i], c.E_min, c.E_max)
    if c.governor:
        for i in G:
            out[PV + i] = ops.clip(out[PV + i], c.P_min, c.P_max)
    return out


class Initial(NamedTuple):
    x0: list[float]
    efd0: np.ndarray
    V_t: np.ndarray  # |V_t| from the power flow
    P_m: np.ndarray  # machine base


def initial_state(s_gen: np.ndarray, v_t: np.ndarray, m: Any, k: float) -> Initial:
    """The equilibrium of each machine at its power-flow terminal conditions."""
    i_m = (s_gen / v_t).conj() * k  # machine-base current
    x_q = m.x_q if m.level != "classical" else m.xd_prime
    e_q = v_t + complex(m.R_a, x_q) * i_m
    delta = np.angle(e_q)
    rot = np.exp(-1j * (delta - np.pi / 2))
    i_dq, v_dq = i_m * rot, v_t * rot
    i_d, i_q, v_d, v_q = i_dq.real, i_dq.imag, v_dq.real, v_dq.imag
    x = np.zeros((len(STATES), N_GEN))
    x[0], x[1] = delta, 1.0
    if m.level == "classical":
        x[2] = np.abs(e_q)
        efd0 = x[2].copy()
    else:
        x[2] = v_q + m.R_a * i_q + m.xd_prime * i_d
        x[3] = v_d + m.R_a * i_d - m.xq_prime * i_q
        efd0 = x[2] + (m.x_d - m.xd_prime) * i_d
        if m.level == "subtransient":
            x[4] = x[2] - (m.xd_prime - m.x_l) * i_d
            x[5] = x[3] + (m.xq_prime - m.x_l) * i_q
    x[6] = efd0
    x[7] = x[8] = s_gen.real * k + m.R_a * np.abs(i_m) ** 2
    return Initial([float(v) for v in x.reshape(-1)], efd0, np.abs(v_t), x[7].copy())
