"""Two-axis synchronous machine with AVR (ceiling) and governor: the "6th-order model".

States ``x = (delta, omega, eqp, edp, efd, pm)``: rotor angle (rad, relative to the infinite
bus), speed (pu), transient EMFs e'q and e'd (pu), field voltage (pu), mechanical power (pu).
Pure functions on floats or numpy arrays; ``ops`` selects scalar or array maths.

Stator (r_a = 0): ``v_d = e'd + x'q i_q``, ``v_q = e'q - x'd i_d``; network frame phasor
``(d + j q) exp(j (delta - pi/2))``. With the terminal Thevenin ``V_t = V_th + Z_th I`` and
``V_th exp(-j (delta - pi/2)) = a + j b``, ``Z_th = R + j X``, the currents solve exactly::

    [ R        -(X + x'q) ] [i_d]   [e'd - a]
    [ X + x'd   R         ] [i_q] = [e'q - b]

The AVR and governor limits are non-windup: the state is held at the limit while the
derivative pushes outwards.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from plant_node.network import Thevenin

State = tuple[Any, Any, Any, Any, Any, Any]
STATE_NAMES = ("delta", "omega", "eqp", "edp", "efd", "pm")


class MachineConstants(NamedTuple):
    """Machine, AVR and governor data plus the operating-point references."""

    omega_s: float
    inv_2H: float
    D: float
    x_d: float
    xd_p: float
    x_q: float
    xq_p: float
    inv_Td0: float
    inv_Tq0: float
    K_e: float
    inv_Te: float
    E_min: float
    E_max: float
    K_g: float
    inv_Tg: float
    P_min: float
    P_max: float
    efd0: Any  # AVR set point e_fd0 (float, or array over a batch of operating points)
    V_ref: Any  # AVR voltage reference V_t0
    P_ref: Any  # governor load reference P_0


def machine_constants(scn: Any, efd0: Any, p_ref: Any) -> MachineConstants:
    m, a, g = scn.machine, scn.avr, scn.governor
    return MachineConstants(
        m.omega_s, 0.5 / m.H, m.D, m.x_d, m.xd_prime, m.x_q, m.xq_prime,
        1.0 / m.Td0_prime, 1.0 / m.Tq0_prime, a.K_e, 1.0 / a.T_e, a.E_min, a.E_max,
        g.K_g, 1.0 / g.T_g, g.P_min, g.P_max, efd0, scn.network.V_t0, p_ref)


def stator(x: State, th: Thevenin, mc: MachineConstants, ops: Any) -> tuple[Any, ...]:
    """Currents and terminal quantities: (i_d, i_q, v_d, v_q, V_t, P_e, sin d, cos d)."""
    delta, _, eqp, edp = x[0], x[1], x[2], x[3]
    sd, cd = ops.sin(delta), ops.cos(delta)
    # rotate V_th by -(delta - pi/2): multiply by (sin d + j cos d)
    a = th.V_re * sd - th.V_im * cd
    b = th.V_im * sd + th.V_re * cd
    xq_t = th.X + mc.xq_p
    xd_t = th.X + mc.xd_p
    det = th.R * th.R + xq_t * xd_t
    r1, r2 = edp - a, eqp - b
    i_d = (th.R * r1 + xq_t * r2) / det
    i_q = (th.R * r2 - xd_t * r1) / det
    v_d = edp + mc.xq_p * i_q
    v_q = eqp - mc.xd_p * i_d
    v_t = ops.sqrt(v_d * v_d + v_q * v_q)
    p_e = v_d * i_d + v_q * i_q
    return i_d, i_q, v_d, v_q, v_t, p_e, sd, cd


def derivatives(x: State, th: Thevenin, mc: MachineConstants, ops: Any) -> State:
    """dx/dt of the 6th-order model for a fixed network configuration."""
    _, omega, eqp, edp, efd, pm = x
    i_d, i_q, _, _, v_t, p_e, _, _ = stator(x, th, mc, ops)
    dw = omega - 1.0
    efd_c = ops.clip(efd, mc.E_min, mc.E_max)
    pm_c = ops.clip(pm, mc.P_min, mc.P_max)
    d_delta = mc.omega_s * dw
    d_omega = (pm_c - p_e - mc.D * dw) * mc.inv_2H
    d_eqp = (-eqp - (mc.x_d - mc.xd_p) * i_d + efd_c) * mc.inv_Td0
    d_edp = (-edp + (mc.x_q - mc.xq_p) * i_q) * mc.inv_Tq0
    d_efd = (-efd + mc.efd0 + mc.K_e * (mc.V_ref - v_t)) * mc.inv_Te
    d_efd = ops.where(((efd >= mc.E_max) & (d_efd > 0)) | ((efd <= mc.E_min) & (d_efd < 0)),
                      0.0 * d_efd, d_efd)
    d_pm = (-pm + mc.P_ref - mc.K_g * dw) * mc.inv_Tg
    d_pm = ops.where(((pm >= mc.P_max) & (d_pm > 0)) | ((pm <= mc.P_min) & (d_pm < 0)),
                     0.0 * d_pm, d_pm)
    return d_delta, d_omega, d_eqp, d_edp, d_efd, d_pm


def emf_angle(x: State, ops: Any) -> Any:
    """Angle of the transient EMF E' (network frame): the line's sending-end angle."""
    return x[0] - ops.atan2(x[3], x[2])
