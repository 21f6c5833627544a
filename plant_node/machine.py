"""Two-axis synchronous machine with AVR (ceiling) and governor: the "6th-order model"
(compiled).

States ``x = (delta, omega, eqp, edp, efd, pm)``: rotor angle (rad, relative to the infinite
bus), speed (pu), transient EMFs e'q and e'd (pu), field voltage (pu), mechanical power (pu).
Inside the compiled pieces a state is a 6-tuple of floats (no allocation); the machine
constants are the array ``mc`` (index names below).

Stator (r_a = 0): ``v_d = e'd + x'q i_q``, ``v_q = e'q - x'd i_d``; network frame phasor
``(d + j q) exp(j (delta - pi/2))``. With the terminal Thevenin ``V_t = V_th + Z_th I`` and
``V_th exp(-j (delta - pi/2)) = a + j b``, ``Z_th = R + j X``, the currents solve exactly::

    [ R        -(X + x'q) ] [i_d]   [e'd - a]
    [ X + x'd   R         ] [i_q] = [e'q - b]

The AVR and governor limits are non-windup: the state is held at the limit while the
derivative pushes outwards.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from plant_node.network import V_IM, V_RE, R, X
from swingloop.bus.jit import njit

STATE_NAMES = ("delta", "omega", "eqp", "edp", "efd", "pm")
# the machine constants mc: machine, AVR and governor data plus the operating point's
# references (AVR set point e_fd0, voltage reference V_t0, governor load reference P_0)
(OMEGA_S, INV_2H, D, X_D, XD_P, X_Q, XQ_P, INV_TD0, INV_TQ0, K_E, INV_TE, E_MIN, E_MAX,
 K_G, INV_TG, P_MIN, P_MAX, EFD0, V_REF, P_REF) = range(20)
N_MC = 20


def machine_constants(scn: Any, efd0: float, p_ref: float) -> np.ndarray:
    """``mc`` for a scenario and its operating point."""
    m, a, g = scn.machine, scn.avr, scn.governor
    return np.array([
        m.omega_s, 0.5 / m.H, m.D, m.x_d, m.xd_prime, m.x_q, m.xq_prime,
        1.0 / m.Td0_prime, 1.0 / m.Tq0_prime, a.K_e, 1.0 / a.T_e, a.E_min, a.E_max,
        g.K_g, 1.0 / g.T_g, g.P_min, g.P_max, efd0, scn.network.V_t0, p_ref], dtype=float)


@njit
def clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


@njit
def stator(x: Any, th: np.ndarray, mc: np.ndarray
           ) -> tuple[float, float, float, float, float, float, float, float]:
    """Currents and terminal quantities: (i_d, i_q, v_d, v_q, V_t, P_e, sin d, cos d)."""
    delta, eqp, edp = x[0], x[2], x[3]
    sd, cd = math.sin(delta), math.cos(delta)
    # rotate V_th by -(delta - pi/2): multiply by (sin d + j cos d)
    a = th[V_RE] * sd - th[V_IM] * cd
    b = th[V_IM] * sd + th[V_RE] * cd
    xq_t = th[X] + mc[XQ_P]
    xd_t = th[X] + mc[XD_P]
    det = th[R] * th[R] + xq_t * xd_t
    r1, r2 = edp - a, eqp - b
    i_d = (th[R] * r1 + xq_t * r2) / det
    i_q = (th[R] * r2 - xd_t * r1) / det
    v_d = edp + mc[XQ_P] * i_q
    v_q = eqp - mc[XD_P] * i_d
    v_t = math.sqrt(v_d * v_d + v_q * v_q)
    p_e = v_d * i_d + v_q * i_q
    return i_d, i_q, v_d, v_q, v_t, p_e, sd, cd


@njit
def derivatives(x: Any, th: np.ndarray, mc: np.ndarray
                ) -> tuple[float, float, float, float, float, float]:
    """dx/dt of the 6th-order model for a fixed network configuration ``th``."""
    omega, eqp, edp, efd, pm = x[1], x[2], x[3], x[4], x[5]
    i_d, i_q, _, _, v_t, p_e, _, _ = stator(x, th, mc)
    dw = omega - 1.0
    efd_c = clip(efd, mc[E_MIN], mc[E_MAX])
    pm_c = clip(pm, mc[P_MIN], mc[P_MAX])
    d_delta = mc[OMEGA_S] * dw
    d_omega = (pm_c - p_e - mc[D] * dw) * mc[INV_2H]
    d_eqp = (-eqp - (mc[X_D] - mc[XD_P]) * i_d + efd_c) * mc[INV_TD0]
    d_edp = (-edp + (mc[X_Q] - mc[XQ_P]) * i_q) * mc[INV_TQ0]
    d_efd = (-efd + mc[EFD0] + mc[K_E] * (mc[V_REF] - v_t)) * mc[INV_TE]
    if (efd >= mc[E_MAX] and d_efd > 0) or (efd <= mc[E_MIN] and d_efd < 0):
        d_efd = 0.0 * d_efd
    d_pm = (-pm + mc[P_REF] - mc[K_G] * dw) * mc[INV_TG]
    if (pm >= mc[P_MAX] and d_pm > 0) or (pm <= mc[P_MIN] and d_pm < 0):
        d_pm = 0.0 * d_pm
    return d_delta, d_omega, d_eqp, d_edp, d_efd, d_pm


@njit
def emf_angle(x: Any) -> float:
    """Angle of the transient EMF E' (network frame): the line's sending-end angle."""
    return x[0] - math.atan2(x[3], x[2])
