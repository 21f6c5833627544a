"""The network seen from the machine terminal, with SMES, SSSC and the fault (compiled).

Topology (docs/MODEL.md)::

    E' --x'd-- T --X_t-- S --xa-- M --xb-- V_inf        SMES shunt Y_s at M

The SSSC is modelled as a series reactance over the whole line: section reactances are
scaled by ``1 - u/(x_A + x_B)`` so the line reactance is ``x_A + x_B - u`` and bus M never
becomes singular for ``u < x_A + x_B``. The SMES is ``Y_s = (u_P + j u_Q)/|Z_th,M|``
with ``|Z_th,M|`` the pre-fault Thevenin impedance magnitude at M (without devices).
A bolted fault at S grounds S: the machine sees ``j X_t`` to ground and no source.

Arrays: the network constants ``nc`` (index names ``X_T`` ... ``Z_THM``) and a Thevenin
row ``th`` (``V_RE`` ... ``FAULT``) per network configuration; the plant keeps two rows,
``th[0]`` with the fault off and ``th[1]`` with it on.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from measurement.local import frame_from_phasors
from swingloop.bus.jit import njit

# the network constants nc (per unit)
X_T, X_A, X_B, V_INF, Z_THM = range(5)
N_NC = 5
# a Thevenin row: what the terminal sees (V_t = V_th + Z_th I, I out of the machine), the
# open-circuit voltage at M and the impedance at M towards the infinite bus (SMES
# included), the compensated section reactances, the SMES admittance, the fault flag
V_RE, V_IM, R, X, VM0_RE, VM0_IM, ZM_RE, ZM_IM, XA, XB, YS_RE, YS_IM, FAULT = range(13)
N_TH = 13


def network_constants(net: Any, xd_prime: float) -> np.ndarray:
    """``nc`` from NetworkParams and the machine's x'd; |Z_th,M| pre-fault without devices is
    (x'd + X_t + x_A) x_B / (x'd + X_t + x_A + x_B)."""
    xa_tot = xd_prime + net.X_t + net.x_A
    return np.array([net.X_t, net.x_A, net.x_B, net.V_inf,
                     xa_tot * net.x_B / (xa_tot + net.x_B)])


@njit
def thevenin(nc: np.ndarray, u_P: float, u_Q: float, u_s: float, fault: bool,
             out: np.ndarray) -> None:
    """The Thevenin row for device commands (u_P, u_Q, u_s) and the fault state, into out."""
    scale = 1.0 - u_s / (nc[X_A] + nc[X_B])
    xa, xb = nc[X_A] * scale, nc[X_B] * scale
    y_s = (u_P + 1j * u_Q) / nc[Z_THM]
    z_b = 1j * xb
    den = 1.0 + y_s * z_b
    z_m = z_b / den
    v_m0 = nc[V_INF] / den
    if fault:
        z_th = 1j * nc[X_T]
        v_th = 0j
    else:
        z_th = z_m + 1j * (xa + nc[X_T])
        v_th = v_m0
    out[V_RE], out[V_IM], out[R], out[X] = v_th.real, v_th.imag, z_th.real, z_th.imag
    out[VM0_RE], out[VM0_IM], out[ZM_RE], out[ZM_IM] = v_m0.real, v_m0.imag, z_m.real, z_m.imag
    out[XA], out[XB], out[YS_RE], out[YS_IM] = xa, xb, y_s.real, y_s.imag
    out[FAULT] = 1.0 if fault else 0.0


@njit
def networks(nc: np.ndarray, u: np.ndarray, th: np.ndarray) -> None:
    """Both rows of ``th`` (fault off, on) for the command vector u = (u_P, u_Q, u_s)."""
    thevenin(nc, u[0], u[1], u[2], False, th[0])
    thevenin(nc, u[0], u[1], u[2], True, th[1])


@njit
def bus_m_frame(th: np.ndarray, current: complex
                ) -> tuple[tuple[float, float, float, float, float, float, float], complex,
                           complex]:
    """Measurement frame at bus M given the machine current (network frame, complex), the
    SMES complex power absorbed (P + jQ), and the bus-M voltage phasor V_M (network frame:
    the infinite bus at angle 0)."""
    v_m0 = th[VM0_RE] + 1j * th[VM0_IM]
    z_m = th[ZM_RE] + 1j * th[ZM_IM]
    if th[FAULT] != 0.0:
        i_a = -v_m0 / (1j * th[XA] + z_m)  # S grounded: M feeds the fault through xa
    else:
        i_a = current
    v_m = v_m0 + z_m * i_a
    i_s = (th[YS_RE] + 1j * th[YS_IM]) * v_m
    i_b = i_a - i_s
    return frame_from_phasors(v_m, i_a, i_b), v_m * i_s.conjugate(), v_m
