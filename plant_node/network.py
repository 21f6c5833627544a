"""The network seen from the machine terminal, with SMES, SSSC and the fault.

Pure maths on Python scalars or numpy arrays (the ``ops`` argument picks the functions), so
the single-trajectory path of the realtime node and the batched path of the studies are one
implementation.

Topology (docs/MODEL.md)::

    E' --x'd-- T --X_t-- S --xa-- M --xb-- V_inf        SMES shunt Y_s at M

The SSSC is modelled as a series reactance over the whole line: section reactances are
scaled by ``1 - u/(x_A + x_B)`` so the line reactance is ``x_A + x_B - u`` and bus M never
becomes singular for ``u < x_A + x_B``. The SMES is ``Y_s = (u_P + j u_Q)/|Z_th,M|``
with ``|Z_th,M|`` the pre-fault Thevenin impedance magnitude at M (without devices).
A bolted fault at S grounds S: the machine sees ``j X_t`` to ground and no source.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from measurement.local import LocalFrame, frame_from_phasors


class ScalarOps:
    """Scalar maths for one trajectory (fast on Python floats)."""

    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    sqrt = staticmethod(math.sqrt)
    atan2 = staticmethod(math.atan2)
    cplx = complex  # re + j im

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        return a if cond else b

    @staticmethod
    def clip(x: float, lo: float, hi: float) -> float:
        return lo if x < lo else hi if x > hi else x


class ArrayOps:
    """Array maths for a batch of trajectories (one numpy pass)."""

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)
    atan2 = staticmethod(np.arctan2)
    where = staticmethod(np.where)
    clip = staticmethod(np.clip)

    @staticmethod
    def cplx(re: Any, im: Any) -> Any:
        return re + 1j * im


class NetworkConstants(NamedTuple):
    """Network data in the form the solver uses (per unit)."""

    X_t: float
    x_A: float
    x_B: float
    V_inf: float
    z_thm: float  # |Z_th,M| pre-fault, no devices: (x'd + X_t + x_A) x_B / (x'd + X_t + x_A + x_B)


def network_constants(net: Any, xd_prime: float) -> NetworkConstants:
    """Build from NetworkParams and the machine's x'd."""
    xa_tot = xd_prime + net.X_t + net.x_A
    return NetworkConstants(net.X_t, net.x_A, net.x_B, net.V_inf,
                            xa_tot * net.x_B / (xa_tot + net.x_B))


class Thevenin(NamedTuple):
    """What the terminal sees (V_t = V_th + Z_th I, I out of the machine) and bus-M data."""

    V_re: Any  # Thevenin source, network frame (infinite bus at angle 0)
    V_im: Any
    R: Any
    X: Any
    V_M0: Any  # open-circuit voltage at M (complex)
    Z_M: Any  # Thevenin impedance at M looking to the infinite bus, SMES included (complex)
    xa: Any  # section S-M reactance after SSSC compensation
    xb: Any
    Y_s: Any  # SMES admittance (complex)
    fault: Any  # bool or bool array


def thevenin(nc: NetworkConstants, u_P: Any, u_Q: Any, u_s: Any, fault: Any,
             ops: Any = ScalarOps) -> Thevenin:
    """Thevenin equivalent at the terminal for device commands and fault state."""
    scale = 1.0 - u_s / (nc.x_A + nc.x_B)
    xa, xb = nc.x_A * scale, nc.x_B * scale
    y_s = (u_P + 1j * u_Q) / nc.z_thm
    z_b = 1j * xb
    den = 1.0 + y_s * z_b
    z_m = z_b / den
    v_m0 = nc.V_inf / den
    z_th = ops.where(fault, 1j * nc.X_t, z_m + 1j * (xa + nc.X_t))
    v_th = ops.where(fault, 0j, v_m0)
    return Thevenin(v_th.real, v_th.imag, z_th.real, z_th.imag, v_m0, z_m, xa, xb, y_s, fault)


def bus_m_frame(th: Thevenin, current: Any, ops: Any = ScalarOps) -> tuple[LocalFrame, Any]:
    """Measurement frame at bus M given the machine current (network frame, complex).

    Returns the frame and the SMES complex power absorbed (P + jQ).
    """
    i_a_fault = -th.V_M0 / (1j * th.xa + th.Z_M)  # S grounded: M feeds the fault through xa
    i_a = ops.where(th.fault, i_a_fault, current)
    v_m = th.V_M0 + th.Z_M * i_a
    i_s = th.Y_s * v_m
    i_b = i_a - i_s
    return frame_from_phasors(v_m, i_a, i_b), v_m * i_s.conjugate()
