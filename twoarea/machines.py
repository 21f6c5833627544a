"""The two-area system's machines: derivatives, currents and RK4 (compiled, numba).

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
product, ``I = W E_net`` with ``W = (Z_T + z I_4)^-1`` computed once per configuration; the
salient two-axis stator solves a real 8 x 8 system per evaluation,
``(A + blockdiag(R_i Z_i R_i^T)) I = [R_i (e'd_i, e'q_i)]``, A the real form of Z_T.

Arrays: the state ``x`` is float64 (36,), row-major, ``x[4 r + i]`` row r of machine i; the
constants ``tc`` float64 (index names ``C_*`` below); a configuration ``net`` complex128
(11, 4): rows 0-3 W, rows 4-7 Z_T, rows 8-10 the bus-8 rows (``twoarea.network``).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from bus.jit import njit
from plant_node.linalg import solve_into

N_GEN = 4
STATES = ("delta", "omega", "eqp", "edp", "psi1d", "psi2q", "efd", "pv", "pr")
N_X = len(STATES) * N_GEN
ROWS = {"subtransient": (0, 1, 2, 3, 4, 5, 6, 7, 8), "two_axis": (0, 1, 2, 3, 6, 7, 8),
        "classical": (0, 1)}  # the rows each level integrates (exciter, governor on)
LEVELS = ("subtransient", "two_axis", "classical")
SUBTRANSIENT, TWO_AXIS, CLASSICAL = range(3)
# offsets of the rows in the flat state
D0, W0, EQ, ED, P1D, P2Q, EFD, PV, PR = (4 * r for r in range(len(STATES)))
# the configuration's rows: W (one-reactance stator), Z_T, then V_8, I_A, I_B
NET_W, NET_Z, NET_ROWS = 0, 4, 8
N_NET = 11

# the constants tc (machine base; per-machine entries at C_* + i)
(C_LEVEL, C_K, C_OMEGA_S, C_D, C_XD, C_XDP, C_XQ, C_XQP, C_XL, C_RA, C_TD0, C_TQ0, C_TD0PP,
 C_TQ0PP, C_GD1, C_GQ1, C_GD2, C_GQ2, C_KA, C_TA, C_EMIN, C_EMAX, C_INVR, C_T1, C_T3, C_HP,
 C_PMIN, C_PMAX, C_ZRE, C_ZIM, C_SALIENT, C_EXC, C_GOV) = range(33)
C_INV2H, C_EFD0, C_VREF, C_PREF, C_ZS, C_COI = 33, 37, 41, 45, 49, 53  # 4 entries each
N_TC = 57
# the workspaces (no allocation inside a step): wr float64, wc complex128, index names W*_
WR_SD, WR_CD, WR_ED, WR_EQ, WR_ID, WR_IQ, WR_PAG = (4 * i for i in range(7))
WR_K1, WR_K2, WR_K3, WR_K4, WR_Y = (28 + N_X * i for i in range(5))
WR_BIG = 28 + 5 * N_X  # the salient stator's 8 x 8 system and its right-hand side
WR_E = WR_BIG + 64
N_WR = WR_E + 8
WC_CUR, WC_VT, WC_EN = 0, 4, 8
N_WC = 12


def workspaces() -> tuple[np.ndarray, np.ndarray]:
    """(wr, wc): the scratch arrays the compiled pieces below write into."""
    return np.zeros(N_WR), np.zeros(N_WC, dtype=complex)


def constants(m: Any, ex: Any, gov: Any, k: float, f_nominal: float, h: Any,
              efd0: Any, v_ref: Any, p_ref: Any) -> np.ndarray:
    """``tc`` for the machines' data: ``k = S_base / S_n`` (machine-base impedance to the
    system base), ``h`` the four inertias, the operating point's references. ``C_ZS`` is the
    two-axis stator's impedance on the system base (``v_dq = e_dq - Z i_dq``, row-major),
    ``C_ZRE``/``C_ZIM`` the one-reactance stator's (``C_SALIENT`` 1 when there is none),
    ``C_COI`` the inertia-centre weights of each area."""
    lvl = m.level
    xq_p = m.xq_prime if lvl != "classical" else m.xd_prime
    x_s = {"subtransient": m.xd_pp, "classical": m.xd_prime}.get(lvl)
    dyn = lvl != "classical"
    h = np.asarray(h, dtype=float)
    tc = np.zeros(N_TC)
    tc[:C_INV2H] = [
        LEVELS.index(lvl), k, 2.0 * math.pi * f_nominal, m.D, m.x_d, m.xd_prime, m.x_q, xq_p,
        m.x_l, m.R_a, 1.0 / m.Td0_prime, 1.0 / m.Tq0_prime, 1.0 / m.Td0_pp, 1.0 / m.Tq0_pp,
        (m.xd_pp - m.x_l) / (m.xd_prime - m.x_l), (m.xd_pp - m.x_l) / (m.xq_prime - m.x_l),
        (m.xd_prime - m.xd_pp) / (m.xd_prime - m.x_l) ** 2,
        (m.xq_prime - m.xd_pp) / (m.xq_prime - m.x_l) ** 2, ex.K_A, 1.0 / ex.T_A, ex.E_min,
        ex.E_max, 1.0 / gov.R, 1.0 / gov.T_1, 1.0 / gov.T_3, gov.T_2 / gov.T_3, gov.P_min,
        gov.P_max, 0.0 if x_s is None else k * m.R_a, 0.0 if x_s is None else k * x_s,
        float(x_s is None), float(dyn and ex.enabled), float(dyn and gov.enabled)]
    tc[C_INV2H:C_INV2H + 4] = 0.5 / h
    tc[C_EFD0:C_EFD0 + 4] = efd0
    tc[C_VREF:C_VREF + 4] = v_ref
    tc[C_PREF:C_PREF + 4] = p_ref
    tc[C_ZS:C_ZS + 4] = (k * m.R_a, -k * xq_p, k * m.xd_prime, k * m.R_a)
    tc[C_COI:C_COI + 2] = h[:2] / h[:2].sum()
    tc[C_COI + 2:C_COI + 4] = h[2:] / h[2:].sum()
    return tc


@njit
def _salient(sd: np.ndarray, cd: np.ndarray, e_d: np.ndarray, e_q: np.ndarray,
             net: np.ndarray, tc: np.ndarray, cur: np.ndarray, wr: np.ndarray) -> None:
    """Currents of the two-axis stator: (A + blockdiag(R Z R^T)) I = [R e_dq]."""
    big = wr[WR_BIG:WR_BIG + 64].reshape((2 * N_GEN, 2 * N_GEN))
    for i in range(N_GEN):
        for j in range(N_GEN):
            z = net[NET_Z + i, j]
            big[2 * i, 2 * j], big[2 * i, 2 * j + 1] = z.real, -z.imag
            big[2 * i + 1, 2 * j], big[2 * i + 1, 2 * j + 1] = z.imag, z.real
    z00, z01, z10, z11 = tc[C_ZS], tc[C_ZS + 1], tc[C_ZS + 2], tc[C_ZS + 3]
    e = wr[WR_E:WR_E + 8].reshape((2 * N_GEN, 1))
    for i in range(N_GEN):
        s, c = sd[i], cd[i]  # R = [[s, c], [-c, s]]: [d, q] -> [Re, Im]
        a00, a01 = s * z00 + c * z10, s * z01 + c * z11  # R Z
        a10, a11 = -c * z00 + s * z10, -c * z01 + s * z11
        big[2 * i, 2 * i] += a00 * s + a01 * c  # (R Z) R^T
        big[2 * i, 2 * i + 1] += -a00 * c + a01 * s
        big[2 * i + 1, 2 * i] += a10 * s + a11 * c
        big[2 * i + 1, 2 * i + 1] += -a10 * c + a11 * s
        e[2 * i, 0] = e_d[i] * s + e_q[i] * c
        e[2 * i + 1, 0] = e_q[i] * s - e_d[i] * c
    solve_into(big, e)
    for i in range(N_GEN):
        cur[i] = complex(e[2 * i, 0], e[2 * i + 1, 0])


@njit
def solve_k(x: np.ndarray, net: np.ndarray, tc: np.ndarray, wr: np.ndarray,
            wc: np.ndarray) -> None:
    """Generator currents (``wc[WC_CUR:]``) and terminal voltages (``wc[WC_VT:]``), system
    base, network frame; the machine-base dq currents and air-gap powers (``wr[WR_ID:]``,
    ``wr[WR_IQ:]``, ``wr[WR_PAG:]``), for state x under configuration net."""
    sd, cd = wr[WR_SD:WR_SD + 4], wr[WR_CD:WR_CD + 4]
    e_d, e_q = wr[WR_ED:WR_ED + 4], wr[WR_EQ:WR_EQ + 4]
    i_d, i_q, p_ag = wr[WR_ID:WR_ID + 4], wr[WR_IQ:WR_IQ + 4], wr[WR_PAG:WR_PAG + 4]
    cur, v_t, en = wc[WC_CUR:WC_CUR + 4], wc[WC_VT:WC_VT + 4], wc[WC_EN:WC_EN + 4]
    a, b = tc[C_GQ1], tc[C_GD1]
    sub = tc[C_LEVEL] == SUBTRANSIENT
    for i in range(N_GEN):
        sd[i], cd[i] = math.sin(x[i]), math.cos(x[i])
        if sub:
            e_d[i] = a * x[ED + i] + (1.0 - a) * x[P2Q + i]
            e_q[i] = b * x[EQ + i] + (1.0 - b) * x[P1D + i]
        else:
            e_d[i], e_q[i] = x[ED + i], x[EQ + i]
    if tc[C_SALIENT] == 0.0:
        z = complex(tc[C_ZRE], tc[C_ZIM])  # one reactance: V_t = E_net - z I, in any frame
        for i in range(N_GEN):
            en[i] = complex(e_d[i] * sd[i] + e_q[i] * cd[i], e_q[i] * sd[i] - e_d[i] * cd[i])
        for i in range(N_GEN):
            w = net[NET_W + i]
            cur[i] = w[0] * en[0] + w[1] * en[1] + w[2] * en[2] + w[3] * en[3]
            v_t[i] = en[i] - z * cur[i]
    else:
        _salient(sd, cd, e_d, e_q, net, tc, cur, wr)
        for i in range(N_GEN):
            zr = net[NET_Z + i]
            v_t[i] = zr[0] * cur[0] + zr[1] * cur[1] + zr[2] * cur[2] + zr[3] * cur[3]
    k, r = tc[C_K], tc[C_RA] * tc[C_K]
    for i in range(N_GEN):
        re, im = cur[i].real, cur[i].imag
        v = v_t[i]
        i_d[i] = (sd[i] * re - cd[i] * im) * k
        i_q[i] = (cd[i] * re + sd[i] * im) * k
        p_ag[i] = (v.real * re + v.imag * im + r * (re * re + im * im)) * k


@njit
def _held(v: float, d: float, lo: float, hi: float) -> float:
    """d, or 0 while v is at a limit and d pushes outwards (no windup)."""
    if (v >= hi and d > 0.0) or (v <= lo and d < 0.0):
        return 0.0
    return d


@njit
def derivatives_k(x: np.ndarray, net: np.ndarray, tc: np.ndarray, dx: np.ndarray,
                  wr: np.ndarray, wc: np.ndarray) -> None:
    """dx/dt into dx (flat, like x); rows a level does not integrate are zero."""
    solve_k(x, net, tc, wr, wc)
    v_t = wc[WC_VT:WC_VT + 4]
    i_ds, i_qs, p_ag = wr[WR_ID:WR_ID + 4], wr[WR_IQ:WR_IQ + 4], wr[WR_PAG:WR_PAG + 4]
    dx[:] = 0.0
    hp, ws, dmp = tc[C_HP], tc[C_OMEGA_S], tc[C_D]
    for i in range(N_GEN):
        dw = x[W0 + i] - 1.0
        dx[D0 + i] = ws * dw
        pr = x[PR + i]
        dx[W0 + i] = (pr + hp * (x[PV + i] - pr) - p_ag[i] - dmp * dw) * tc[C_INV2H + i]
    level = tc[C_LEVEL]
    if level == CLASSICAL:
        return
    a_d, a_q = tc[C_XD] - tc[C_XDP], tc[C_XQ] - tc[C_XQP]
    t_d, t_q = tc[C_TD0], tc[C_TQ0]
    if level == SUBTRANSIENT:
        gd1, gd2, gq1, gq2 = tc[C_GD1], tc[C_GD2], tc[C_GQ1], tc[C_GQ2]
        b_d, b_q = tc[C_XDP] - tc[C_XL], tc[C_XQP] - tc[C_XL]
        t_dd, t_qq = tc[C_TD0PP], tc[C_TQ0PP]
        for i in range(N_GEN):
            eqp, edp, i_d, i_q = x[EQ + i], x[ED + i], i_ds[i], i_qs[i]
            p1, p2 = x[P1D + i], x[P2Q + i]
            dx[EQ + i] = (x[EFD + i] - eqp - a_d * (gd1 * i_d + gd2 * (eqp - p1))) * t_d
            dx[ED + i] = -(edp + a_q * (gq2 * (edp - p2) - gq1 * i_q)) * t_q
            dx[P1D + i] = (eqp - p1 - b_d * i_d) * t_dd
            dx[P2Q + i] = (edp - p2 + b_q * i_q) * t_qq
    else:
        for i in range(N_GEN):
            dx[EQ + i] = (x[EFD + i] - x[EQ + i] - a_d * i_ds[i]) * t_d
            dx[ED + i] = (a_q * i_qs[i] - x[ED + i]) * t_q
    if tc[C_EXC] != 0.0:
        for i in range(N_GEN):
            e = x[EFD + i]
            d = (tc[C_EFD0 + i] - e + tc[C_KA] * (tc[C_VREF + i] - abs(v_t[i]))) * tc[C_TA]
            dx[EFD + i] = _held(e, d, tc[C_EMIN], tc[C_EMAX])
    if tc[C_GOV] != 0.0:
        for i in range(N_GEN):
            pv = x[PV + i]
            d = (tc[C_PREF + i] - pv - (x[W0 + i] - 1.0) * tc[C_INVR]) * tc[C_T1]
            dx[PV + i] = _held(pv, d, tc[C_PMIN], tc[C_PMAX])
            dx[PR + i] = (pv - x[PR + i]) * tc[C_T3]


@njit
def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


@njit
def rk4_k(x: np.ndarray, net: np.ndarray, tc: np.ndarray, h: float, wr: np.ndarray,
          wc: np.ndarray) -> None:
    """One classical RK4 step of length h on x in place (limited states clipped after it)."""
    k1, k2 = wr[WR_K1:WR_K1 + N_X], wr[WR_K2:WR_K2 + N_X]
    k3, k4, y = wr[WR_K3:WR_K3 + N_X], wr[WR_K4:WR_K4 + N_X], wr[WR_Y:WR_Y + N_X]
    derivatives_k(x, net, tc, k1, wr, wc)
    hh = 0.5 * h
    for j in range(N_X):
        y[j] = x[j] + hh * k1[j]
    derivatives_k(y, net, tc, k2, wr, wc)
    for j in range(N_X):
        y[j] = x[j] + hh * k2[j]
    derivatives_k(y, net, tc, k3, wr, wc)
    for j in range(N_X):
        y[j] = x[j] + h * k3[j]
    derivatives_k(y, net, tc, k4, wr, wc)
    h6 = h / 6.0
    for j in range(N_X):
        x[j] = x[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    if tc[C_EXC] != 0.0:
        for i in range(N_GEN):
            x[EFD + i] = _clip(x[EFD + i], tc[C_EMIN], tc[C_EMAX])
    if tc[C_GOV] != 0.0:
        for i in range(N_GEN):
            x[PV + i] = _clip(x[PV + i], tc[C_PMIN], tc[C_PMAX])


def derivatives(x: Any, net: np.ndarray, tc: np.ndarray) -> np.ndarray:
    """:func:`derivatives_k` for Python callers (the linearisation, tests)."""
    dx = np.empty(N_X)
    derivatives_k(np.asarray(x, dtype=float), net, tc, dx, *workspaces())
    return dx


class Initial(NamedTuple):
    x0: np.ndarray  # (36,)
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
    return Initial(x.reshape(-1).copy(), efd0, np.abs(v_t), x[7].copy())
