"""Newton-Raphson power flow in polar coordinates (our own, after Tinney and Hart, 1967).

Unknowns: the angle of every bus but the swing bus, the magnitude of every load bus. The
mismatch at bus i is

    F_i = V_i conj(sum_k Y_ik V_k) - (S_gen,i - S_P,i - S_I,i |V_i|)

(the constant-admittance part of the loads is in Y), P at every non-swing bus and Q at load
buses. The Jacobian comes from dS/dθ = j diag(V) conj(diag(I) - Y diag(V)) and
dS/d|V| = diag(V) conj(Y diag(V/|V|)) + conj(diag(I)) diag(V/|V|), plus the constant-current
load's d/d|V|. Iterate until max |F| < ``tol`` (pu on SBASE; 1e-8 pu is 1 W on 100 MVA).

Reactive limits are not enforced (a PV bus stays PV), as in ANDES's default; the result
lists every generator outside its QT/QB.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from swingloop.bus.errors import CaseError
from swingloop.pssenet.network import Network


@dataclass
class PowerFlow:
    """A solved power flow: complex bus voltages and what follows from them."""

    net: Network
    V: np.ndarray  # complex, pu, in Network bus order
    iterations: int
    mismatch: float  # max |F| at the end, pu
    s_gen: np.ndarray  # complex generation per bus, pu (swing P and PV Q from the solution)
    s_load: np.ndarray  # complex load per bus at the solved voltage, pu (shunts excluded)
    s_shunt: np.ndarray  # complex power drawn by the shunts (and Z loads), pu

    def gen_pq(self) -> list[tuple[int, str, float, float]]:
        """(bus number, id, P MW, Q Mvar) per generator in service. Where a bus has several,
        each keeps the case's own PG and QG and an equal part of what the bus's solved
        P (at the swing bus) and Q differ from their sum: the split the case was solved
        with, and the one ANDES makes (how a bus's power divides among its machines is a
        convention the power flow does not fix)."""
        sb = self.net.sbase
        out = []
        by_bus: dict[int, list[dict]] = {}
        for g in self.net.gens:
            by_bus.setdefault(g["bus"], []).append(g)
        for k, gs in by_bus.items():
            p = _shared(self.s_gen[k].real, np.array([g["pg"] for g in gs]))
            q = _shared(self.s_gen[k].imag, np.array([g["qg"] for g in gs]))
            for g, pk, qk in zip(gs, p, q, strict=True):
                out.append((g["number"], g["id"], pk * sb, qk * sb))
        return out

    def q_violations(self) -> list[str]:
        """Generators whose reactive power is outside QT/QB."""
        bad = []
        limits = {(g["number"], g["id"]): g for g in self.net.gens}
        for number, gid, _, q in self.gen_pq():
            g = limits[(number, gid)]
            sb = self.net.sbase
            if q > g["qmax"] * sb + 1e-6 or q < g["qmin"] * sb - 1e-6:
                bad.append(f"generator {number}:{gid} Q = {q:.1f} Mvar outside "
                           f"[{g['qmin'] * sb:.1f}, {g['qmax'] * sb:.1f}]")
        return bad


def _mismatch(Y: sp.csr_matrix, V: np.ndarray, net: Network) -> tuple[np.ndarray, np.ndarray]:
    I = Y @ V  # noqa: E741 (the current, as in the equations)
    s_spec = net.p_gen - net.load_p - net.load_i * np.abs(V)
    return V * np.conj(I) - s_spec, I


def solve(net: Network, *, tol: float = 1e-8, max_iter: int = 30,
          flat: bool = False) -> PowerFlow:
    """The power flow of ``net``, from the stored voltages (``flat``: from 1 pu, 0 rad, the
    set points at generator buses). Raises :class:`CaseError` naming the worst bus when it
    does not converge."""
    Y = net.ybus()
    vm = np.where(np.isnan(net.v_set), 1.0 if flat else net.v0, net.v_set)
    va = np.zeros(net.n) if flat else net.a0.copy()
    swing = int(np.flatnonzero(net.kind == 3)[0])
    va[swing] = net.a0[swing]
    pvpq = np.flatnonzero(net.kind != 3)
    pq = np.flatnonzero(net.kind == 1)
    npv = len(pvpq)
    V = vm * np.exp(1j * va)
    for it in range(max_iter + 1):
        F, I = _mismatch(Y, V, net)  # noqa: E741 (the bus currents)
        f = np.concatenate([F.real[pvpq], F.imag[pq]])
        worst = float(np.max(np.abs(f))) if len(f) else 0.0
        if worst < tol:
            return _result(net, Y, V, it, worst)
        if it == max_iter:
            break
        Vn = V / np.abs(V)
        dS_da = 1j * sp.diags(V) @ (sp.diags(I) - Y @ sp.diags(V)).conj()
        dS_dm = (sp.diags(V) @ (Y @ sp.diags(Vn)).conj() + sp.diags(np.conj(I) * Vn)
                 + sp.diags(net.load_i))
        J = sp.vstack([sp.hstack([dS_da.real[pvpq][:, pvpq], dS_dm.real[pvpq][:, pq]]),
                       sp.hstack([dS_da.imag[pq][:, pvpq], dS_dm.imag[pq][:, pq]])]).tocsc()
        try:
            dx = spla.spsolve(J, -f)
        except RuntimeError as e:
            raise CaseError(f"{net.case.path}: the power flow's Jacobian is singular "
                            f"({e})") from None
        if not np.all(np.isfinite(dx)):
            raise CaseError(f"{net.case.path}: the power flow's Jacobian is singular")
        va[pvpq] += dx[:npv]
        vm[pq] += dx[npv:]
        V = vm * np.exp(1j * va)
    F, _ = _mismatch(Y, V, net)
    # the worst bus by what is scheduled there: P and Q at load buses, P at PV buses
    err = np.where(net.kind == 1, np.abs(F), np.abs(F.real)) * (net.kind != 3)
    k = int(np.argmax(err))
    raise CaseError(f"{net.case.path}: the power flow did not converge in {max_iter} "
                    f"iterations (worst mismatch {err[k] * net.sbase:.3g} MVA at bus "
                    f"{net.numbers[k]})")


def _result(net: Network, Y: sp.csr_matrix, V: np.ndarray, it: int,
            worst: float) -> PowerFlow:
    s_inj = V * np.conj(Y @ V)
    s_shunt = np.abs(V) ** 2 * np.conj(net.shunt)
    s_load = net.load_p + net.load_i * np.abs(V)
    # the injection at the buses is through Y (with the shunts); generation = net + load
    s_gen = s_inj + s_load
    s_gen[net.kind == 1] = 0.0
    return PowerFlow(net=net, V=V, iterations=it, mismatch=worst, s_gen=s_gen,
                     s_load=s_load, s_shunt=s_shunt)


def _shared(total: float, scheduled: np.ndarray) -> np.ndarray:
    """``scheduled`` plus an equal part of what ``total`` differs from its sum."""
    return scheduled + (total - scheduled.sum()) / len(scheduled)
