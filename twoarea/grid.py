"""The two-area network: buses, branches, the bus admittance matrix and the power flow.

Kundur's numbering (docs/TWOAREA.md)::

    G1-1--5--6--7==8==9--10--11-3-G3        == two circuits, 7-8 a/b and 8-9 a/b
    G2-2-----6         10------4-G4        loads and capacitors at 7 and 9

Every quantity is per unit on ``grid.S_base`` (100 MVA) and the bus's rated voltage. A
branch is a pi section ``(r + j x, b)``: series admittance ``y = 1 / (r + j x)``, ``j b / 2``
at each end; a transformer is a branch with ``b = 0``. The power flow is Newton-Raphson in
polar form with G1 the slack (V_1 at angle 0), G2-G4 PV buses and constant-power loads::

    S_i = V_i conj(sum_j Y_ij V_j),   mismatch  S_i - S_spec,i

(Jacobian as in MATPOWER's dSbus_dV). The loads become constant admittances
``y_L = (P_L - j Q_L) / |V|^2`` for the dynamics, as ANDES's default does.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bus.errors import ParameterError
from twoarea.params import GridParams

N_BUS = 11
GEN_BUS = (0, 1, 2, 3)  # buses 1-4 (0-based indices)
BUS_7, BUS_8, BUS_9 = 6, 7, 8
AREA = (1, 1, 2, 2)  # area of G1..G4


class Branch(NamedTuple):
    name: str
    f: int  # 0-based bus indices
    t: int
    r: float
    x: float
    b: float


def branches(g: GridParams, s_n: float) -> tuple[Branch, ...]:
    """Every branch of the network, on the system base (transformers from their rating)."""
    xt = g.x_tr * g.S_base / s_n
    out = [Branch(f"T{a}-{b}", a - 1, b - 1, 0.0, xt, 0.0)
           for a, b in ((1, 5), (2, 6), (3, 11), (4, 10))]
    for name, a, b, km in (("5-6", 5, 6, g.len_56), ("6-7", 6, 7, g.len_67),
                           ("7-8a", 7, 8, g.len_78), ("7-8b", 7, 8, g.len_78),
                           ("8-9a", 8, 9, g.len_89), ("8-9b", 8, 9, g.len_89),
                           ("9-10", 9, 10, g.len_910), ("10-11", 10, 11, g.len_1011)):
        out.append(Branch(name, a - 1, b - 1, g.r_km * km, g.x_km * km, g.b_km * km))
    return tuple(out)


def ybus(brs: tuple[Branch, ...], g: GridParams) -> np.ndarray:
    """Bus admittance matrix with the branches and the capacitor banks."""
    y = np.zeros((N_BUS, N_BUS), dtype=complex)
    for br in brs:
        ys = 1.0 / complex(br.r, br.x)
        y[br.f, br.f] += ys + 0.5j * br.b
        y[br.t, br.t] += ys + 0.5j * br.b
        y[br.f, br.t] -= ys
        y[br.t, br.f] -= ys
    y[BUS_7, BUS_7] += 1j * g.Q_C7 / g.S_base
    y[BUS_9, BUS_9] += 1j * g.Q_C9 / g.S_base
    return y


def loads(g: GridParams) -> np.ndarray:
    """Complex load power at each bus (pu, consumed)."""
    s = np.zeros(N_BUS, dtype=complex)
    s[BUS_7] = complex(g.P_L7, g.Q_L7) / g.S_base
    s[BUS_9] = complex(g.P_L9, g.Q_L9) / g.S_base
    return s


class PowerFlow(NamedTuple):
    V: np.ndarray  # complex bus voltages
    S_gen: np.ndarray  # complex generation at G1..G4 (pu)
    S_load: np.ndarray  # complex load at each bus (pu)


def power_flow(g: GridParams, brs: tuple[Branch, ...], *, tol: float = 1e-12,
               max_iter: int = 30) -> PowerFlow:
    """Newton-Raphson power flow; raises ParameterError when it does not converge."""
    y = ybus(brs, g)
    s_load = loads(g)
    vm = np.ones(N_BUS)
    va = np.zeros(N_BUS)
    vset = (g.V_1, g.V_2, g.V_3, g.V_4)
    for i, v in zip(GEN_BUS, vset, strict=True):
        vm[i] = v
    p_gen = np.zeros(N_BUS)
    p_gen[1], p_gen[2], p_gen[3] = g.P_2 / g.S_base, g.P_3 / g.S_base, g.P_4 / g.S_base
    pv, pq = [1, 2, 3], [i for i in range(N_BUS) if i not in GEN_BUS]
    non_slack = pv + pq
    for _ in range(max_iter):
        v = vm * np.exp(1j * va)
        i_inj = y @ v
        s = v * i_inj.conj()
        mis = s - (p_gen - s_load)
        f = np.concatenate([mis.real[non_slack], mis.imag[pq]])
        if np.max(np.abs(f)) < tol:
            break
        d_vm = np.diag(v) @ np.conj(y @ np.diag(v / vm)) + np.diag(i_inj.conj() * v / vm)
        d_va = 1j * np.diag(v) @ np.conj(np.diag(i_inj) - y @ np.diag(v))
        jac = np.block([[d_va.real[np.ix_(non_slack, non_slack)], d_vm.real[np.ix_(non_slack, pq)]],
                        [d_va.imag[np.ix_(pq, non_slack)], d_vm.imag[np.ix_(pq, pq)]]])
        dx = np.linalg.solve(jac, -f)
        va[non_slack] += dx[:len(non_slack)]
        vm[pq] += dx[len(non_slack):]
    else:
        raise ParameterError(f"[plant.grid] the power flow did not converge in {max_iter} "
                             f"iterations (largest mismatch {np.max(np.abs(f)):.3g} pu): the "
                             "dispatch or the loads have no solution")
    v = vm * np.exp(1j * va)
    s = v * (y @ v).conj() + s_load
    return PowerFlow(v, s[list(GEN_BUS)], s_load)


def tie_flow(g: GridParams, brs: tuple[Branch, ...], v: np.ndarray) -> float:
    """Active power out of bus 7 into the 7-8 circuits (pu), at bus voltages v."""
    p = 0.0
    for br in brs:
        if br.f == BUS_7 and br.t == BUS_8:
            i = (v[BUS_7] - v[BUS_8]) / complex(br.r, br.x) + 0.5j * br.b * v[BUS_7]
            p += float((v[BUS_7] * i.conjugate()).real)
    return p
