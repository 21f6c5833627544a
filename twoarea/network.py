"""The network as the machines see it, for one configuration (fault, trip, device commands),
built in compiled code (numba) whenever the commands in force change.

Everything but the generators is linear: loads (constant admittance from the power flow),
capacitors, the fault ``y_f = 1 / (r_f + j x_f)`` at its bus, the SMES admittance at bus 8
and the SSSC's series reactance in circuit 7-8b. With ``Y`` that network's admittance
matrix and ``Z = Y^-1``, the generator currents ``I`` (injected at buses 1-4) give every
bus voltage, ``V = Z[:, gen] I``, so the terminal voltages are ``V_T = Z_T I`` and each bus-8
quantity is a row times ``I``::

    V_8 = z_8 I,    I_A = sum_(7-8 circuits) y_s (V_7 - V_8) - j b/2 V_8   (into bus 8)
                    I_B = sum_(8-9 circuits) y_s (V_8 - V_9) + j b/2 V_8   (out of bus 8)

SMES: ``Y_s = (u_P + j u_Q) / |Z_th,8|`` with ``|Z_th,8|`` the pre-fault Thevenin impedance
at bus 8 (generators behind R_a + j x'd, no devices), the single-machine model's definition.
SSSC: circuit 7-8b's reactance is ``x - u_s`` (capacitive compensation ``0 <= u_s < x``),
lumped into its series branch.

The compiled form: the branches as the float64 table ``bt`` (rows ``f, t, r, x, b``), the
static part as ``nd`` (index names ``N_*``: the tripped branch's row or -1, the SSSC's row,
the fault bus, ``|Z_th,8|``, ``y_f``, the one-reactance stator's impedance), the pre-fault
admittance matrix ``y_base`` (loads included); a configuration is written into a complex
(11, 4) array (``twoarea.machines``: W, Z_T, the bus-8 rows).
"""

from __future__ import annotations

import math

import numpy as np

from bus.jit import njit
from plant_node.linalg import solve_into
from twoarea.grid import BUS_7, BUS_8, BUS_9, GEN_BUS, N_BUS, Branch
from twoarea.machines import N_GEN, N_NET, NET_ROWS, NET_W, NET_Z

SSSC_CIRCUIT = "7-8b"
# the static network data nd
N_TRIP, N_SSSC, N_FAULT_BUS, N_ZTH8, N_YF_RE, N_YF_IM, N_ZG_RE, N_ZG_IM, N_SALIENT = range(9)
N_ND = 9
BEFORE, DURING, AFTER = range(3)  # the fault's phases
assert GEN_BUS == tuple(range(N_GEN))  # generators at buses 1-4: Z[:, gen] = Z[:, :4]


def branch_table(brs: tuple[Branch, ...]) -> np.ndarray:
    return np.array([(b.f, b.t, b.r, b.x, b.b) for b in brs], dtype=float)


def network_data(brs: tuple[Branch, ...], *, tripped: str | None, fault_bus: int,
                 z_th8: float, y_f: complex, z_gen: complex | None) -> np.ndarray:
    names = [b.name for b in brs]
    zg = 0j if z_gen is None else z_gen
    return np.array([names.index(tripped) if tripped is not None else -1,
                     names.index(SSSC_CIRCUIT), fault_bus, z_th8, y_f.real, y_f.imag,
                     zg.real, zg.imag, float(z_gen is None)])


@njit
def _stamp(y: np.ndarray, f: int, t: int, ys: complex, sign: float) -> None:
    y[f, f] += sign * ys
    y[t, t] += sign * ys
    y[f, t] -= sign * ys
    y[t, f] -= sign * ys


@njit
def admittance_k(y_base: np.ndarray, bt: np.ndarray, nd: np.ndarray, phase: int,
                 u_p: float, u_q: float, u_s: float) -> np.ndarray:
    """The admittance matrix of the configuration (loads included, generators not)."""
    y = y_base.copy()
    trip = int(nd[N_TRIP]) if phase == AFTER else -1
    sssc = int(nd[N_SSSC])
    for b in range(bt.shape[0]):
        if b == trip or (b == sssc and u_s != 0.0):
            f, t, r, x, bsh = int(bt[b, 0]), int(bt[b, 1]), bt[b, 2], bt[b, 3], bt[b, 4]
            _stamp(y, f, t, 1.0 / complex(r, x), -1.0)
            if b == trip:
                y[f, f] -= 0.5j * bsh
                y[t, t] -= 0.5j * bsh
                continue
            _stamp(y, f, t, 1.0 / complex(r, x - u_s), 1.0)
    if phase == DURING:
        fb = int(nd[N_FAULT_BUS])
        y[fb, fb] += complex(nd[N_YF_RE], nd[N_YF_IM])
    z8 = nd[N_ZTH8]
    y[BUS_8, BUS_8] += complex(u_p / z8, u_q / z8)
    return y


@njit
def configure_k(y_base: np.ndarray, bt: np.ndarray, nd: np.ndarray, phase: int, u_p: float,
                u_q: float, u_s: float, net: np.ndarray) -> None:
    """The configuration (phase BEFORE, DURING or AFTER the fault; commands u) into net."""
    y = admittance_k(y_base, bt, nd, phase, u_p, u_q, u_s)
    z = np.zeros((y.shape[0], N_GEN), dtype=np.complex128)  # Z[:, gen] = Y^-1 [I_4; 0]:
    for i in range(N_GEN):  # bus voltages per unit generator current
        z[i, i] = 1.0
    solve_into(y, z)
    trip = int(nd[N_TRIP]) if phase == AFTER else -1
    sssc = int(nd[N_SSSC])
    for i in range(N_GEN):
        for j in range(N_GEN):
            net[NET_Z + i, j] = z[i, j]
    for j in range(N_GEN):
        net[NET_ROWS, j] = z[BUS_8, j]
        net[NET_ROWS + 1, j] = 0.0
        net[NET_ROWS + 2, j] = 0.0
    for b in range(bt.shape[0]):
        if b == trip:
            continue
        f, t, r, x, bsh = int(bt[b, 0]), int(bt[b, 1]), bt[b, 2], bt[b, 3], bt[b, 4]
        ys = 1.0 / complex(r, x - (u_s if b == sssc else 0.0))
        if f == BUS_7 and t == BUS_8:
            for j in range(N_GEN):
                net[NET_ROWS + 1, j] += ys * (z[BUS_7, j] - z[BUS_8, j]) - 0.5j * bsh * z[BUS_8, j]
        elif f == BUS_8 and t == BUS_9:
            for j in range(N_GEN):
                net[NET_ROWS + 2, j] += ys * (z[BUS_8, j] - z[BUS_9, j]) + 0.5j * bsh * z[BUS_8, j]
    if nd[N_SALIENT] == 0.0:
        zg = complex(nd[N_ZG_RE], nd[N_ZG_IM])
        m = np.empty((N_GEN, N_GEN), dtype=np.complex128)
        w = np.zeros((N_GEN, N_GEN), dtype=np.complex128)
        for i in range(N_GEN):
            w[i, i] = 1.0
            for j in range(N_GEN):
                m[i, j] = z[i, j] + (zg if i == j else 0.0)
        solve_into(m, w)
        for i in range(N_GEN):
            for j in range(N_GEN):
                net[NET_W + i, j] = w[i, j]


@njit
def networks_k(y_base: np.ndarray, bt: np.ndarray, nd: np.ndarray, u: np.ndarray, t: float,
               t_on: float, t_off: float, nets: np.ndarray) -> None:
    """The configurations still ahead at grid time t under the commands u (u_P, u_Q, u_s)
    into ``nets[phase]``: before the fault while it has not come, during it while it has not
    cleared, after it (the pre-fault network again when nothing trips)."""
    tripped = nd[N_TRIP] >= 0
    for phase in range(3):  # one call site of the configuration
        if phase == BEFORE:
            need = t < t_on or not tripped
        elif phase == DURING:
            need = t < t_off and t_on < math.inf
        else:
            need = tripped
        if need:
            configure_k(y_base, bt, nd, phase, u[0], u[1], u[2], nets[phase])
    if not tripped:
        for i in range(N_NET):
            for j in range(N_GEN):
                nets[AFTER, i, j] = nets[BEFORE, i, j]


def thevenin_8(y_base: np.ndarray, y_gen: np.ndarray) -> float:
    """|Z_th| at bus 8 before the fault: generators behind their transient impedance."""
    y = y_base.copy()
    for i, yg in zip(GEN_BUS, y_gen, strict=True):
        y[i, i] += yg
    return float(abs(np.linalg.inv(y)[BUS_8, BUS_8]))


def empty_nets() -> np.ndarray:
    return np.zeros((3, N_NET, N_GEN), dtype=complex)


__all__ = ["N_BUS", "SSSC_CIRCUIT", "branch_table", "configure_k", "empty_nets",
           "network_data", "networks_k", "thevenin_8"]
