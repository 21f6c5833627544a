"""A machine's controls in a PSS/E case: exciters (EXDC2, IEEEX1, ESDC2A, EXST1, ESST3A,
SEXS), governors (TGOV1, IEEEG1) and stabilisers (IEEEST, ST2CUT), compiled, and each
one's state at rest at the power flow. The equations, with their units, are in docs/MODEL.md
("Machines, exciters, governors and stabilisers of a PSS/E case"); each model is a few
:mod:`swingloop.pssenet.blocks`.

Layout. A machine's state row (:mod:`swingloop.pssenet.dynamic`) has, after the machine's own six,
five exciter states from ``X_E0``, six governor states from ``X_G0``, seven stabiliser
states from ``X_S0`` and the two of the stabiliser's bus-frequency transducer from ``X_F0``
(used when an input is the bus frequency); a model uses the first of them it needs. A
model's parameters are a row of its kind's table (``Ex``, ``T``, ``S``): column 0 the
model's code, column 1 + k the k-th value of its DYR record (ICONs, then CONs, in PSS/E's
order; powers, droops and gains converted to the system base where the docs say), and from
column ``DERIVED`` what the model derives at rest (its reference, its saturation
coefficients, ...).

The tables below (the codes, and for each model the function that sets it at rest) are
the whole registry: a new model is a code, a kernel branch and a set-up function.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from swingloop.bus.errors import CaseError
from swingloop.bus.jit import njit
from swingloop.pssenet.blocks import (
    TINY,
    clip,
    held,
    lag,
    lag_limited,
    lead_lag,
    quad_sat,
    sat_times,
    second_order,
    washout,
)
from swingloop.pssenet.dyr import LAYOUTS, DyrRecord

# a machine's state row after its own six (X_OMEGA its speed): the controls' states
X_OMEGA = 1
X_E0, X_G0, X_S0, X_F0 = 6, 11, 17, 24
NX = 26
X_FL, X_FW = X_F0, X_F0 + 1  # the bus-frequency transducer: angle lag, washout
X_VS, X_LL, X_VR, X_VP, X_W = range(X_E0, X_E0 + 5)  # sensed V, lead-lag, V_R, V_P/V_M, feedback
X_PV, X_GLL = X_G0, X_G0 + 1  # TGOV1: valve, reheater lead-lag
X_GL, X_GV, X_G4, X_G5, X_G6, X_G7 = range(X_G0, X_G0 + 6)  # IEEEG1: lead-lag, valve, lags

DERIVED = 24  # the first derived column of a parameter row
NE = NT = NS = DERIVED + 8

EXCITERS = {"EXDC2": 1, "IEEEX1": 2, "EXST1": 3, "ESST3A": 4, "ESDC2A": 5, "SEXS": 6}
GOVERNORS = {"TGOV1": 1, "IEEEG1": 2}
STABILISERS = {"IEEEST": 1, "ST2CUT": 2}
# a stabiliser's input codes (ICS) swingloop simulates: speed deviation, bus frequency
# deviation, electrical power and accelerating power on the machine base, terminal voltage
# (0: none, ST2CUT's second input)
SIGNALS = {0: "none", 1: "speed deviation", 2: "bus frequency deviation",
           3: "electrical power", 4: "accelerating power", 5: "bus voltage"}
# the bus-frequency transducer (PSS/E leaves the measurement to the program; these are
# ANDES's BusFreq defaults): the terminal angle's deviation through a lag T_F, then
# f - 1 = s / (omega_b (1 + s T_W)) of it
FREQ_TF = 0.02  # s
FREQ_TW = 0.1  # s


def _c(model: str, name: str) -> int:
    """The column of ``name`` in ``model``'s parameter row."""
    _, icons, cons = LAYOUTS[model]
    return 1 + [*icons, *cons].index(name)


CODE = 0
# DC exciters (EXDC2, IEEEX1 and ESDC2A share their layout)
(E_TR, E_KA, E_TA, E_TB, E_TC, E_VRMAX, E_VRMIN, E_KE, E_TE, E_KF, E_TF) = (
    _c("EXDC2", k) for k in ("TR", "KA", "TA", "TB", "TC", "VRMAX", "VRMIN", "KE", "TE",
                             "KF", "TF1"))
(S1_TR, S1_VIMAX, S1_VIMIN, S1_TC, S1_TB, S1_KA, S1_TA, S1_VRMAX, S1_VRMIN, S1_KC, S1_KF,
 S1_TF) = (_c("EXST1", k) for k in LAYOUTS["EXST1"][2])
(S3_TR, S3_VIMAX, S3_VIMIN, S3_KM, S3_TC, S3_TB, S3_KA, S3_TA, S3_VRMAX, S3_VRMIN, S3_KG,
 S3_KP, S3_KI, S3_VBMAX, S3_KC, S3_XL, S3_VGMAX, S3_THETAP, S3_TM, S3_VMMAX, S3_VMMIN) = (
    _c("ESST3A", k) for k in LAYOUTS["ESST3A"][2])
SX_TATB, SX_TB, SX_K, SX_TE, SX_EMIN, SX_EMAX = (_c("SEXS", k) for k in LAYOUTS["SEXS"][2])
# derived columns of an exciter row
E_VREF, E_SA, E_SB, E_VTLIM, E_SPEED, E_KPC_RE, E_KPC_IM = range(DERIVED, DERIVED + 7)
E_CODE = CODE
# governors
T_R, T_T1, T_VMAX, T_VMIN, T_T2, T_T3, T_DT = (_c("TGOV1", k) for k in LAYOUTS["TGOV1"][2])
(G1_K, G1_T1, G1_T2, G1_T3, G1_UO, G1_UC, G1_PMAX, G1_PMIN, G1_T4, G1_K1, G1_K2, G1_T5,
 G1_K3, G1_K4, G1_T6, G1_K5, G1_K6, G1_T7, G1_K7, G1_K8) = (
    _c("IEEEG1", k) for k in LAYOUTS["IEEEG1"][2])
T_PREF = DERIVED
T_CODE = CODE
# stabilisers
(P1_IC, P1_IB, P1_A1, P1_A2, P1_A3, P1_A4, P1_A5, P1_A6, P1_T1, P1_T2, P1_T3, P1_T4, P1_T5,
 P1_T6, P1_KS, P1_LSMAX, P1_LSMIN, P1_VCU, P1_VCL) = (
    _c("IEEEST", k) for k in (*LAYOUTS["IEEEST"][1], *LAYOUTS["IEEEST"][2]))
(P2_ICS1, P2_IB1, P2_ICS2, P2_IB2, P2_K1, P2_K2, P2_T1, P2_T2, P2_T3, P2_T4, P2_T5, P2_T6,
 P2_T7, P2_T8, P2_T9, P2_T10, P2_LSMAX, P2_LSMIN, P2_VCU, P2_VCL) = (
    _c("ST2CUT", k) for k in (*LAYOUTS["ST2CUT"][1], *LAYOUTS["ST2CUT"][2]))
# derived: S_b / MBASE (the electrical power on the machine's base); the terminal angle at
# rest (rad), omega_b (rad/s), whether an input is the bus frequency; the "andes" convention
# (1: accelerating power read as tau_m - tau_m0 on the system base) and tau_m0
S_RATIO, S_THETA0, S_WB, S_FREQ, S_ANDES, S_TM0 = range(DERIVED, DERIVED + 6)
S_CODE = CODE

# what tells the DC exciters apart: the regulator's limits times V_T (IEEE type DC2: PSS/E's
# EXDC2 and ESDC2A; type DC1's, IEEEX1's, are constant), and the field voltage times the
# speed (as ANDES has EXDC2)
DC_EXCITERS = {"EXDC2": {E_VTLIM: 1.0, E_SPEED: 1.0}, "IEEEX1": {E_VTLIM: 0.0, E_SPEED: 0.0},
               "ESDC2A": {E_VTLIM: 1.0, E_SPEED: 0.0}}
NO_LIMIT = 999.0  # ESDC2A's V_RMAX = 0 read as no upper limit (as ANDES reads it)


# -- the compiled models ---------------------------------------------------------------


@njit
def _fex(i_n):
    """The rectifier regulation of a static exciter, by its loading I_N (IEEE 421.5)."""
    if i_n <= 0.0:
        return 1.0
    if i_n <= 0.433:
        return 1.0 - 0.577 * i_n
    if i_n <= 0.75:
        return math.sqrt(0.75 - i_n * i_n)
    if i_n <= 1.0:
        return 1.732 * (1.0 - i_n)
    return 0.0


@njit
def _dc(x, Ex, i, vt, vss, dx):
    """EXDC2, IEEEX1 and ESDC2A: the field voltage; sets the rates."""
    vs, dx[i, X_VS] = lag(vt, x[i, X_VS], 1.0, Ex[i, E_TR])
    vp = x[i, X_VP]
    vw, dx[i, X_W] = washout(vp, x[i, X_W], Ex[i, E_KF], Ex[i, E_TF])
    vll, dx[i, X_LL] = lead_lag(Ex[i, E_VREF] - vs - vw + vss, x[i, X_LL], Ex[i, E_TC],
                                Ex[i, E_TB])
    hi, lo = Ex[i, E_VRMAX], Ex[i, E_VRMIN]
    if Ex[i, E_VTLIM] != 0.0:
        hi, lo = hi * vt, lo * vt
    vr, dx[i, X_VR] = lag_limited(vll, x[i, X_VR], Ex[i, E_KA], Ex[i, E_TA], lo, hi)
    dx[i, X_VP] = (vr - Ex[i, E_KE] * vp - sat_times(vp, Ex[i, E_SA], Ex[i, E_SB])) / Ex[i, E_TE]
    return x[i, X_OMEGA] * vp if Ex[i, E_SPEED] != 0.0 else vp


@njit
def _exst1(x, Ex, i, vt, vss, xad, dx):
    """EXST1 (static, bus-fed): the field voltage; sets the rates. The rate feedback is
    taken from the field voltage, which the regulator's state V_R gives through the
    output limits V_RMIN - K_C I_fd, V_RMAX - K_C I_fd."""
    vs, dx[i, X_VS] = lag(vt, x[i, X_VS], 1.0, Ex[i, S1_TR])
    lo = Ex[i, S1_VRMIN] - Ex[i, S1_KC] * xad
    hi = Ex[i, S1_VRMAX] - Ex[i, S1_KC] * xad
    ta = Ex[i, S1_TA]
    if ta >= TINY:
        efd = clip(x[i, X_VR], lo, hi)
        vw, dx[i, X_W] = washout(efd, x[i, X_W], Ex[i, S1_KF], Ex[i, S1_TF])
    else:
        vw = 0.0  # K_F = 0 where T_A = 0 (the set-up checks it)
    vl = clip(Ex[i, E_VREF] - vs - vw + vss, Ex[i, S1_VIMIN], Ex[i, S1_VIMAX])
    vll, dx[i, X_LL] = lead_lag(vl, x[i, X_LL], Ex[i, S1_TC], Ex[i, S1_TB])
    vr, dx[i, X_VR] = lag(vll, x[i, X_VR], Ex[i, S1_KA], ta)
    return efd if ta >= TINY else clip(vr, lo, hi)


@njit
def _st3_ve(Ex, i, vph, cur_m):
    """ESST3A's source voltage V_E = |K_P e^{j theta_P} V_T + j (K_I + K_P e^{j theta_P}
    X_L) I_T| (phasors; I_T on the machine's base)."""
    kpc = complex(Ex[i, E_KPC_RE], Ex[i, E_KPC_IM])
    return abs(kpc * vph + 1j * (Ex[i, S3_KI] + kpc * Ex[i, S3_XL]) * cur_m)


@njit
def _st3_vb(Ex, i, vph, cur_m, xad):
    """ESST3A's available field voltage V_B = min(V_E F_EX(K_C I_fd / V_E), V_BMAX)."""
    ve = _st3_ve(Ex, i, vph, cur_m)
    i_n = Ex[i, S3_KC] * xad / ve if ve > 0.0 else 1.0
    return min(ve * _fex(i_n), Ex[i, S3_VBMAX])


@njit
def _esst3a(x, Ex, i, vt, vph, cur_m, xad, vss, dx):
    """ESST3A (static, compound source): the field voltage V_B V_M; sets the rates."""
    vs, dx[i, X_VS] = lag(vt, x[i, X_VS], 1.0, Ex[i, S3_TR])
    vil = clip(Ex[i, E_VREF] - vs + vss, Ex[i, S3_VIMIN], Ex[i, S3_VIMAX])
    va, dx[i, X_LL] = lead_lag(vil, x[i, X_LL], Ex[i, S3_TC], Ex[i, S3_TB])
    vr, dx[i, X_VR] = lag_limited(va, x[i, X_VR], Ex[i, S3_KA], Ex[i, S3_TA],
                                  Ex[i, S3_VRMIN], Ex[i, S3_VRMAX])
    lo, hi = Ex[i, S3_VMMIN], Ex[i, S3_VMMAX]
    vm = clip(x[i, X_VP], lo, hi)
    vout = _st3_vb(Ex, i, vph, cur_m, xad) * vm
    vg = min(Ex[i, S3_KG] * vout, Ex[i, S3_VGMAX])
    dx[i, X_VP] = held(vm, (Ex[i, S3_KM] * (vr - vg) - vm) / Ex[i, S3_TM], lo, hi)
    return vout


@njit
def _sexs(x, Ex, i, vt, vss, dx):
    """SEXS (simplified): the field voltage; sets the rates."""
    tb = Ex[i, SX_TB]
    vll, dx[i, X_LL] = lead_lag(Ex[i, E_VREF] - vt + vss, x[i, X_LL], Ex[i, SX_TATB] * tb, tb)
    efd, dx[i, X_VR] = lag_limited(vll, x[i, X_VR], Ex[i, SX_K], Ex[i, SX_TE],
                                   Ex[i, SX_EMIN], Ex[i, SX_EMAX])
    return efd


@njit
def exciter(x, Ex, i, vt, vph, cur_m, xad, vss, dx):
    """The field voltage of machine i's exciter (terminal voltage vt, its phasor vph, the
    current cur_m on the machine's base, the field current xad = X_ad I_fd, the
    stabiliser's signal vss); sets the exciter's rates."""
    code = Ex[i, CODE]
    if code == 3.0:
        return _exst1(x, Ex, i, vt, vss, xad, dx)
    if code == 4.0:
        return _esst3a(x, Ex, i, vt, vph, cur_m, xad, vss, dx)
    if code == 6.0:
        return _sexs(x, Ex, i, vt, vss, dx)
    return _dc(x, Ex, i, vt, vss, dx)


@njit
def governor(x, T, i, dx):
    """The mechanical torque of machine i's governor; sets its rates."""
    wd = x[i, X_OMEGA] - 1.0
    if T[i, CODE] == 1.0:  # TGOV1
        pv, dx[i, X_PV] = lag_limited(T[i, T_PREF] - wd / T[i, T_R], x[i, X_PV], 1.0,
                                      T[i, T_T1], T[i, T_VMIN], T[i, T_VMAX])
        y, dx[i, X_GLL] = lead_lag(pv, x[i, X_GLL], T[i, T_T2], T[i, T_T3])
        return y - T[i, T_DT] * wd
    # IEEEG1: speed error through K (1 + s T2)/(1 + s T1), the valve rate-limited and
    # limited, four lags of steam volumes, the shaft's fractions K1, K3, K5, K7
    ll, dx[i, X_GL] = lead_lag(-wd, x[i, X_GL], T[i, G1_T2], T[i, G1_T1])
    lo, hi = T[i, G1_PMIN], T[i, G1_PMAX]
    valve = clip(x[i, X_GV], lo, hi)
    rate = clip((T[i, G1_K] * ll + T[i, T_PREF] - valve) / T[i, G1_T3], T[i, G1_UC],
                T[i, G1_UO])
    dx[i, X_GV] = held(valve, rate, lo, hi)
    y4, dx[i, X_G4] = lag(valve, x[i, X_G4], 1.0, T[i, G1_T4])
    y5, dx[i, X_G5] = lag(y4, x[i, X_G5], 1.0, T[i, G1_T5])
    y6, dx[i, X_G6] = lag(y5, x[i, X_G6], 1.0, T[i, G1_T6])
    y7, dx[i, X_G7] = lag(y6, x[i, X_G7], 1.0, T[i, G1_T7])
    return T[i, G1_K1] * y4 + T[i, G1_K3] * y5 + T[i, G1_K5] * y6 + T[i, G1_K7] * y7


@njit
def _signal(code, x, i, te_m, pa, df, vt):
    """Input ``code`` of machine i's stabiliser: the speed deviation (pu), the bus
    frequency deviation df (pu), the electrical power te_m and the accelerating power pa
    (pu on MBASE), the terminal voltage vt (pu); 0 for none."""
    if code == 1.0:
        return x[i, X_OMEGA] - 1.0
    if code == 2.0:
        return df
    if code == 3.0:
        return te_m
    if code == 4.0:
        return pa
    if code == 5.0:
        return vt
    return 0.0


@njit
def _bus_frequency(x, S, i, theta, dx):
    """f - 1 at machine i's terminal bus (pu), from its voltage angle theta (rad): the
    deviation from the angle at rest through a lag T_F (its state x_L), then a washout
    x_L / (omega_b T_W) - x_W / (omega_b T_W) (state x_W); the angle read continuous
    (unwrapped against x_L); sets both rates."""
    xl, xw = x[i, X_FL], x[i, X_FW]
    d = theta - S[i, S_THETA0] - xl
    d -= 2.0 * math.pi * math.floor((d + math.pi) / (2.0 * math.pi))
    dx[i, X_FL] = d / FREQ_TF
    dx[i, X_FW] = (xl - xw) / FREQ_TW
    return (xl - xw) / (FREQ_TW * S[i, S_WB])


@njit
def _washout_or_lag(u, xs, k, t):
    """k s / (1 + s t), or 1 / (1 + s t) where k is zero (PSS/E's stabilisers)."""
    if k < TINY:
        return lag(u, xs, 1.0, t)
    return washout(u, xs, k, t)


@njit
def _cut_off(v, vt, vcu, vcl):
    """The stabiliser's output, none while the terminal voltage is above V_CU or below
    V_CL (each where positive)."""
    if (vcu > 0.0 and vt > vcu) or (vcl > 0.0 and vt < vcl):
        return 0.0
    return v


@njit
def stabiliser(x, S, i, te, tm, vt, theta, dx):
    """The signal machine i's stabiliser adds at its exciter's summing point (te, tm the
    electrical and mechanical torques on the system base, vt and theta the terminal
    voltage's magnitude and angle); sets its rates."""
    s0 = X_S0
    te_m = te * S[i, S_RATIO]
    pa = tm - S[i, S_TM0] if S[i, S_ANDES] != 0.0 else (tm - te) * S[i, S_RATIO]
    df = _bus_frequency(x, S, i, theta, dx) if S[i, S_FREQ] != 0.0 else 0.0
    if S[i, CODE] == 1.0:  # IEEEST
        u = _signal(S[i, P1_IC], x, i, te_m, pa, df, vt)
        f1, dx[i, s0], dx[i, s0 + 1] = second_order(u, x[i, s0], x[i, s0 + 1], 1.0, 0.0, 0.0,
                                                    S[i, P1_A1], S[i, P1_A2])
        # (1 + A5 s + A6 s^2) / (1 + A3 s + A4 s^2)
        f2, dx[i, s0 + 2], dx[i, s0 + 3] = second_order(
            f1, x[i, s0 + 2], x[i, s0 + 3], 1.0, S[i, P1_A5], S[i, P1_A6], S[i, P1_A3],
            S[i, P1_A4])
        y1, dx[i, s0 + 4] = lead_lag(f2, x[i, s0 + 4], S[i, P1_T1], S[i, P1_T2])
        y2, dx[i, s0 + 5] = lead_lag(y1, x[i, s0 + 5], S[i, P1_T3], S[i, P1_T4])
        w, dx[i, s0 + 6] = _washout_or_lag(S[i, P1_KS] * y2, x[i, s0 + 6], S[i, P1_T5],
                                           S[i, P1_T6])
        return _cut_off(clip(w, S[i, P1_LSMIN], S[i, P1_LSMAX]), vt, S[i, P1_VCU],
                        S[i, P1_VCL])
    # ST2CUT: two inputs, each through K / (1 + s T), a washout and three lead-lags
    y1, dx[i, s0] = lag(_signal(S[i, P2_ICS1], x, i, te_m, pa, df, vt), x[i, s0],
                        S[i, P2_K1], S[i, P2_T1])
    y2, dx[i, s0 + 1] = lag(_signal(S[i, P2_ICS2], x, i, te_m, pa, df, vt), x[i, s0 + 1],
                            S[i, P2_K2], S[i, P2_T2])
    w, dx[i, s0 + 2] = _washout_or_lag(y1 + y2, x[i, s0 + 2], S[i, P2_T3], S[i, P2_T4])
    a, dx[i, s0 + 3] = lead_lag(w, x[i, s0 + 3], S[i, P2_T5], S[i, P2_T6])
    b, dx[i, s0 + 4] = lead_lag(a, x[i, s0 + 4], S[i, P2_T7], S[i, P2_T8])
    c, dx[i, s0 + 5] = lead_lag(b, x[i, s0 + 5], S[i, P2_T9], S[i, P2_T10])
    return _cut_off(clip(c, S[i, P2_LSMIN], S[i, P2_LSMAX]), vt, S[i, P2_VCU], S[i, P2_VCL])


@njit
def clamp(x, Ex, T, i, vt):
    """Hold machine i's limited states (anti-windup) within their limits after a step."""
    code = Ex[i, CODE]
    if code == 1.0 or code == 2.0 or code == 5.0:
        if Ex[i, E_TA] >= TINY:
            hi, lo = Ex[i, E_VRMAX], Ex[i, E_VRMIN]
            if Ex[i, E_VTLIM] != 0.0:
                hi, lo = hi * vt, lo * vt
            x[i, X_VR] = clip(x[i, X_VR], lo, hi)
    elif code == 6.0:
        if Ex[i, SX_TE] >= TINY:
            x[i, X_VR] = clip(x[i, X_VR], Ex[i, SX_EMIN], Ex[i, SX_EMAX])
    elif code == 4.0:
        if Ex[i, S3_TA] >= TINY:
            x[i, X_VR] = clip(x[i, X_VR], Ex[i, S3_VRMIN], Ex[i, S3_VRMAX])
        x[i, X_VP] = clip(x[i, X_VP], Ex[i, S3_VMMIN], Ex[i, S3_VMMAX])
    if T[i, CODE] == 1.0:
        if T[i, T_T1] >= TINY:
            x[i, X_PV] = clip(x[i, X_PV], T[i, T_VMIN], T[i, T_VMAX])
    elif T[i, CODE] == 2.0:
        x[i, X_GV] = clip(x[i, X_GV], T[i, G1_PMIN], T[i, G1_PMAX])


# -- at rest at the power flow -----------------------------------------------------------


class Rest(NamedTuple):
    """What a machine's controls see at the power flow: field voltage and torque its
    machine needs, the terminal voltage (magnitude and phasor), the current on the
    machine's base, the field current X_ad I_fd, the electrical torque (system base) and
    S_b / MBASE; the convention the case is read by; the stabiliser's output at rest."""

    vf: float
    tm: float
    vt: float
    v: complex
    cur_m: complex
    xad: float
    te: float
    ratio: float
    andes: bool  # the "andes" convention (pssenet.dynamic.CONVENTIONS)
    wb: float  # omega_b, rad/s
    vss: float = 0.0  # the stabiliser's signal at rest (set up first), which V_ref offsets


def saturation(where: str, what: str, e1: float, s1: float, e2: float, s2: float
               ) -> tuple[float, float]:
    """quad_sat's (A, B), refusing a curve that starts at A <= 0 (S(v) = B (v - A)^2 / v
    would then grow without bound as v nears 0; a machine's air-gap saturation)."""
    A, B = quad_sat(e1, s1, e2, s2)
    if B > 0 and A <= 0:
        raise CaseError(f"{where}: the saturation curve through {what} starts at A = "
                        f"{A:.4g} <= 0 (S(v) unbounded near v = 0)")
    return A, B


def _values(row: np.ndarray, i: int, r: DyrRecord) -> dict[str, float]:
    p = r.params or {}
    row[i, 1:1 + len(r.values)] = r.values
    return p


def _outside(where: str, what: str, v: float, lo: float, hi: float) -> None:
    if not lo - 1e-9 <= v <= hi + 1e-9:
        raise CaseError(f"{where}: at the power flow {what} = {v:.6g} lies outside its "
                        f"limits [{lo:g}, {hi:g}]: the case does not start at rest")


def _set_dc(Ex, x0, i, r, rest, where) -> None:
    p = dict(_values(Ex, i, r))
    if r.model == "ESDC2A" and p["VRMAX"] == 0:
        p["VRMAX"] = Ex[i, E_VRMAX] = NO_LIMIT
    if r.model == "ESDC2A" and rest.andes:
        Ex[i, E_TR] = 0.0  # its transducer lag skipped
    Ex[i, E_SA], Ex[i, E_SB] = quad_sat(p["E1"], p["SE1"], p["E2"], p["SE2"])
    for col, v in DC_EXCITERS[r.model].items():
        Ex[i, col] = v
    if r.model == "EXDC2" and rest.andes:
        Ex[i, E_VTLIM] = 0.0  # its regulator's limits constant
    vp = rest.vf  # omega = 1 at rest
    vr = p["KE"] * vp + sat_times(vp, Ex[i, E_SA], Ex[i, E_SB])
    scale = rest.vt if Ex[i, E_VTLIM] else 1.0
    _outside(where, "V_R", vr, p["VRMIN"] * scale, p["VRMAX"] * scale)
    vll = vr / p["KA"]
    x0[i, X_VS], x0[i, X_LL], x0[i, X_VR], x0[i, X_VP], x0[i, X_W] = rest.vt, vll, vr, vp, vp
    Ex[i, E_VREF] = rest.vt + vll - rest.vss


def _set_exst1(Ex, x0, i, r, rest, where) -> None:
    p = _values(Ex, i, r)
    if p["TA"] < TINY and p["KF"] != 0.0:
        raise CaseError(f"{where}: TA = 0 with KF = {p['KF']:g} makes an algebraic loop "
                        "swingloop does not solve: give TA > 0")
    _outside(where, "E_FD", rest.vf, p["VRMIN"] - p["KC"] * rest.xad,
             p["VRMAX"] - p["KC"] * rest.xad)
    vl = rest.vf / p["KA"]
    _outside(where, "the regulator's input", vl, p["VIMIN"], p["VIMAX"])
    x0[i, X_VS], x0[i, X_LL], x0[i, X_VR], x0[i, X_W] = rest.vt, vl, rest.vf, rest.vf
    Ex[i, E_VREF] = rest.vt + vl - rest.vss


def _set_esst3a(Ex, x0, i, r, rest, where) -> None:
    p = _values(Ex, i, r)
    if rest.andes:  # V_E from the terminal current on the system base, as ANDES has it
        Ex[i, S3_KI] /= rest.ratio
        Ex[i, S3_XL] /= rest.ratio
    kpc = p["KP"] * cmath.exp(1j * math.radians(p["THETAP"]))
    Ex[i, E_KPC_RE], Ex[i, E_KPC_IM] = kpc.real, kpc.imag
    vb = _st3_vb(Ex, i, rest.v, rest.cur_m, rest.xad)
    if vb <= 0:
        raise CaseError(f"{where}: at the power flow the rectifier gives no field voltage "
                        f"(V_B = {vb:.4g})")
    vm = rest.vf / vb
    _outside(where, "V_M", vm, p["VMMIN"], p["VMMAX"])
    vr = vm / p["KM"] + min(p["KG"] * rest.vf, p["VGMAX"])
    _outside(where, "V_R", vr, p["VRMIN"], p["VRMAX"])
    va = vr / p["KA"]
    _outside(where, "the regulator's input", va, p["VIMIN"], p["VIMAX"])
    x0[i, X_VS], x0[i, X_LL], x0[i, X_VR], x0[i, X_VP] = rest.vt, va, vr, vm
    Ex[i, E_VREF] = rest.vt + va - rest.vss


def _set_sexs(Ex, x0, i, r, rest, where) -> None:
    p = _values(Ex, i, r)
    _outside(where, "E_FD", rest.vf, p["EMIN"], p["EMAX"])
    vi = rest.vf / p["K"]
    x0[i, X_LL], x0[i, X_VR] = vi, rest.vf
    Ex[i, E_VREF] = rest.vt + vi - rest.vss


def _set_tgov1(T, x0, i, r, rest, where) -> None:
    _values(T, i, r)
    T[i, T_R] *= rest.ratio  # a droop on MBASE times S_b / MBASE is on S_b
    for col in (T_VMAX, T_VMIN, T_DT):
        T[i, col] /= rest.ratio
    _outside(where, "the valve", rest.tm, T[i, T_VMIN], T[i, T_VMAX])
    T[i, T_PREF] = rest.tm
    x0[i, X_PV] = x0[i, X_GLL] = rest.tm


def _set_ieeeg1(T, x0, i, r, rest, where) -> None:
    p = _values(T, i, r)
    if p["JBUS"] != 0 or p["M"] != 0 or any(p[k] != 0 for k in ("K2", "K4", "K6", "K8")):
        raise CaseError(f"{where}: a second shaft (JBUS, M, K2, K4, K6, K8 not 0) is not "
                        "simulated")
    share = p["K1"] + p["K3"] + p["K5"] + p["K7"]
    if share <= 0:
        raise CaseError(f"{where}: K1 + K3 + K5 + K7 = 0 gives the shaft no power")
    for col in (G1_K, G1_PMAX, G1_PMIN) + (() if rest.andes else (G1_UO, G1_UC)):
        T[i, col] /= rest.ratio  # powers on MBASE, and K in power per unit speed
    valve = rest.tm / share
    _outside(where, "the valve", valve, T[i, G1_PMIN], T[i, G1_PMAX])
    T[i, T_PREF] = valve
    x0[i, X_GL] = 0.0
    x0[i, X_GV:X_G7 + 1] = valve


def _signal_at_rest(code: float, rest: Rest, where: str, key: str) -> float:
    if code not in SIGNALS:
        raise CaseError(f"{where}: input signal {key} = {code:g} is not simulated (the "
                        f"simulated ones: " + ", ".join(f"{k} {v}" for k, v in SIGNALS.items())
                        + ")")
    return {0: 0.0, 1: 0.0, 2: 0.0, 3: rest.te * rest.ratio, 4: 0.0, 5: rest.vt}[int(code)]


def _set_signals(S, x0, i, rest, codes: tuple[float, ...]) -> None:
    """What a stabiliser's inputs derive at rest: the machine base, the terminal angle,
    omega_b and the transducer (when an input is the bus frequency, its states at 0),
    the reading of the accelerating power."""
    S[i, S_RATIO] = rest.ratio
    S[i, S_THETA0] = cmath.phase(rest.v)
    S[i, S_WB] = rest.wb
    S[i, S_FREQ] = float(2.0 in codes)
    S[i, S_ANDES] = float(rest.andes)
    S[i, S_TM0] = rest.tm
    x0[i, X_FL] = x0[i, X_FW] = 0.0


def _proper(where: str, names: tuple[str, str, str], b1: float, b2: float, a1: float,
            a2: float) -> None:
    if (a2 < TINY and b2 != 0) or (a1 < TINY and a2 < TINY and b1 != 0):
        raise CaseError(f"{where}: the filter with numerator {names[0]}, {names[1]} over "
                        f"{names[2]} is improper (more zeros than poles)")


def _derivative_only(where: str, k: str, t: str, p: dict[str, float]) -> None:
    if p[t] < TINY and p[k] >= TINY:
        raise CaseError(f"{where}: {k} = {p[k]:g} with {t} = 0 makes its washout a pure "
                        f"derivative, which swingloop does not simulate: give {t} > 0")


def _set_ieeest(S, x0, i, r, rest, where) -> None:
    p = _values(S, i, r)
    _set_signals(S, x0, i, rest, (p["IC"],))
    if p["IB"] != 0:
        raise CaseError(f"{where}: a remote bus IB = {p['IB']:g} is not simulated")
    _derivative_only(where, "T5", "T6", p)
    _proper(where, ("A5", "A6", "A3, A4"), p["A5"], p["A6"], p["A3"], p["A4"])
    u = _signal_at_rest(p["IC"], rest, where, "IC")
    s0 = X_S0
    x0[i, s0] = x0[i, s0 + 2] = x0[i, s0 + 4] = x0[i, s0 + 5] = u
    x0[i, s0 + 6] = p["KS"] * u


def _set_st2cut(S, x0, i, r, rest, where) -> None:
    p = _values(S, i, r)
    _set_signals(S, x0, i, rest, (p["ICS1"], p["ICS2"]))
    if p["IB1"] != 0 or p["IB2"] != 0:
        raise CaseError(f"{where}: a remote bus (IB1, IB2 not 0) is not simulated")
    _derivative_only(where, "T3", "T4", p)
    u1 = p["K1"] * _signal_at_rest(p["ICS1"], rest, where, "ICS1")
    u2 = p["K2"] * _signal_at_rest(p["ICS2"], rest, where, "ICS2")
    s0 = X_S0
    x0[i, s0], x0[i, s0 + 1], x0[i, s0 + 2] = u1, u2, u1 + u2
    # the lead-lags rest at their input: 0 after a washout, u1 + u2 after a lag (T3 = 0)
    x0[i, s0 + 3:s0 + 6] = (u1 + u2) if p["T3"] < TINY else 0.0


Setter = Callable[[np.ndarray, np.ndarray, int, DyrRecord, Rest, str], None]
# model -> (its kind's table: "Ex", "T" or "S"; its code; the function that sets it at rest)
SETUP: dict[str, tuple[str, int, Setter]] = {
    "EXDC2": ("Ex", EXCITERS["EXDC2"], _set_dc),
    "IEEEX1": ("Ex", EXCITERS["IEEEX1"], _set_dc),
    "ESDC2A": ("Ex", EXCITERS["ESDC2A"], _set_dc),
    "EXST1": ("Ex", EXCITERS["EXST1"], _set_exst1),
    "ESST3A": ("Ex", EXCITERS["ESST3A"], _set_esst3a),
    "SEXS": ("Ex", EXCITERS["SEXS"], _set_sexs),
    "TGOV1": ("T", GOVERNORS["TGOV1"], _set_tgov1),
    "IEEEG1": ("T", GOVERNORS["IEEEG1"], _set_ieeeg1),
    "IEEEST": ("S", STABILISERS["IEEEST"], _set_ieeest),
    "ST2CUT": ("S", STABILISERS["ST2CUT"], _set_st2cut),
}
