"""Loads in the time domain: constant admittance (``loads = "z"``) or the RAW file's own
constant-power, constant-current and constant-admittance parts (``loads = "zip"``).

A load at bus k draws (pu on S_b, |V| in pu)

    S_k(|V|) = S_P + S_I |V| + conj(Y_Z) |V|^2          (network.py's load model)

and below ``v_min`` (``plant.case.load_v_min``) its constant-power and constant-current
parts are the constant admittances they are at v_min:

    S_k(|V|) = S_P |V|^2 / v_min^2 + S_I |V|^2 / v_min + conj(Y_Z) |V|^2,   |V| < v_min,

continuous at v_min (a load whose power-flow voltage is already below v_min is converted at
its power-flow voltage, so that it starts at rest). v_min = 0 never converts (ANDES 2.0's
time domain: its PQ model switches to an impedance outside [vmin, vmax] in the power flow
only).

``"z"``: every load is the admittance y_0 = conj(S_k(|V_0|)) / |V_0|^2 at its power-flow
voltage V_0, in the network reduced onto the machines (:mod:`swingloop.pssenet.reduction`).
``"zip"``: the same admittance y_0 stays in the network, and each bus carrying a
constant-power or constant-current part (the set L, and only those) is kept in the reduced
network with the current injection that corrects y_0 to the load's own characteristic,

    I_k(V_k) = (y_0,k - g_k(|V_k|)) V_k,    g_k(m) = conj(S_P)/max(m, v_min)^2
                                                     + conj(S_I)/max(m, v_min),

zero at the power flow. The network reduced onto the internal nodes and L,

    [I; I_L] = [A_gg A_gL; A_Lg A_LL] [E''; V_L]      (I_L injected into the network at L)

gives, with Z = A_LL^-1, the table the kernel reads (one complex matrix, machines then L):

    Y_n = [[Y_red, A_gL Z], [-Z A_Lg, Z]],   Y_red = A_gg - A_gL Z A_Lg,

so that V_L = -Z A_Lg E'' + Z I_L(V_L) is solved by Newton's method at every RK4 stage
(:func:`solve_voltages`, in real coordinates, from the last solution, a step halved until
the residual falls, and from two other starts where that fails; |dV| below ``TOL`` pu
within ``MAX_ITER`` iterations, else a failure the caller reports) and the machines'
currents are I = Y_red E'' + A_gL Z I_L(V_L). With no such bus (``"z"``, or a case whose
loads are all admittances) Y_n is Y_red and the kernel is the constant-admittance one,
operation for operation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant_node.linalg import solve_into
from swingloop.bus.errors import ParameterError
from swingloop.bus.jit import njit
from swingloop.pssenet.network import Network
from swingloop.pssenet.powerflow import PowerFlow

# the time-domain load models (``plant.case.loads``)
LOAD_MODELS = {"z": "every load a constant admittance at its power-flow voltage (ANDES's "
                    "default)",
               "zip": "the RAW file's constant-power, constant-current and "
                      "constant-admittance parts kept as PSS/E writes them"}
# the columns of a load table (complex, a row per bus of L)
L_Y0, L_SP, L_SI, L_V, L_VMIN = range(5)
N_L = 5
TOL = 1e-11  # pu: Newton's last voltage update below this is converged
MAX_ITER = 30  # Newton iterations before the network solution is reported as failed
HALVINGS = 10  # at most this many halvings of a Newton step that does not lower the residual


@dataclass(frozen=True)
class Loads:
    """The buses L kept in the reduced network (bus indices) and their load table (complex,
    (len(L), N_L): y_0, S_P, S_I, the voltage last solved (the power flow's at first) and
    the conversion voltage, pu)."""

    model: str
    v_min: float
    bus: np.ndarray
    table: np.ndarray

    def fresh(self) -> np.ndarray:
        """A copy of the table to run on (its voltages are the solver's warm start)."""
        return self.table.copy()


def load_model(net: Network, pf: PowerFlow, model: str, v_min: float) -> Loads:
    """The loads of ``net`` as ``model`` (:data:`LOAD_MODELS`) with the conversion voltage
    ``v_min`` (pu): for ``"zip"`` every bus with a constant-power or constant-current
    part. An unknown model is an error naming ``plant.case.loads``."""
    if model not in LOAD_MODELS:
        raise ParameterError(f"plant.case.loads = {model!r} is not one of "
                             f"{', '.join(LOAD_MODELS)}")
    if model == "z":
        keep = np.zeros(0, int)
    else:
        keep = np.flatnonzero((net.load_p != 0) | (net.load_i != 0))
    v0 = pf.V[keep]
    table = np.zeros((len(keep), N_L), complex)
    table[:, L_Y0] = np.conj(pf.s_load[keep]) / np.abs(v0) ** 2
    table[:, L_SP] = net.load_p[keep]
    table[:, L_SI] = net.load_i[keep]
    table[:, L_V] = v0
    table[:, L_VMIN] = np.minimum(v_min, np.abs(v0))
    return Loads(model, v_min, keep, table)


@njit
def _injection(ld, k, v):
    """(I_k, dI_k/dRe V, dI_k/dIm V) of load row k at its voltage v (complex, pu)."""
    m = abs(v)
    if not m >= 1e-100:  # no current makes a constant-power part's power at 0 V (or NaN)
        nan = complex(math.nan, math.nan)
        return nan, nan, nan
    vm = ld[k, L_VMIN].real
    sp, si = ld[k, L_SP].conjugate(), ld[k, L_SI].conjugate()
    if m > vm:
        g = sp / (m * m) + si / m
        dg = -2.0 * sp / (m * m * m) - si / (m * m)
    else:
        g = sp / (vm * vm) + si / vm
        dg = 0j
    y = ld[k, L_Y0] - g
    da = y - v * dg * (v.real / m) if m > vm else y
    db = 1j * y - v * dg * (v.imag / m) if m > vm else 1j * y
    return y * v, da, db


@njit
def injection(ld, k, v):
    """The correcting current I_k (complex, pu, into the network) of load row k at its
    voltage v."""
    return _injection(ld, k, v)[0]


@njit
def _top(acc, a):
    """max(acc, a) that keeps a NaN (Python's max drops one)."""
    return a if (a > acc or a != a) else acc


@njit
def _residual(Yn, w, ld, v, f, jac):
    """F = V - w - Z I(V) at the load buses' voltages v into f (real and imaginary parts
    interleaved, a column), its Jacobian dF/d(Re V, Im V) into jac; returns max |F_k|."""
    n = Yn.shape[0] - v.shape[0]
    nl = v.shape[0]
    cur = np.empty(nl, np.complex128)
    da = np.empty(nl, np.complex128)
    db = np.empty(nl, np.complex128)
    for k in range(nl):
        cur[k], da[k], db[k] = _injection(ld, k, v[k])
    worst = 0.0
    for r in range(nl):
        res = v[r] - w[r]
        for k in range(nl):
            z = Yn[n + r, n + k]
            res -= z * cur[k]
            ca, cb = z * da[k], z * db[k]
            jac[2 * r, 2 * k], jac[2 * r, 2 * k + 1] = -ca.real, -cb.real
            jac[2 * r + 1, 2 * k], jac[2 * r + 1, 2 * k + 1] = -ca.imag, -cb.imag
        jac[2 * r, 2 * r] += 1.0
        jac[2 * r + 1, 2 * r + 1] += 1.0
        f[2 * r, 0], f[2 * r + 1, 0] = res.real, res.imag
        worst = _top(worst, abs(res))
    return worst


@njit
def _newton(Yn, w, ld, v):
    """Newton's method on F(v) = 0 (:func:`_residual`) from v, in place, each step halved
    (up to HALVINGS times) until the residual falls; True when a full Newton step is below
    TOL within MAX_ITER steps."""
    nl = v.shape[0]
    jac = np.empty((2 * nl, 2 * nl))
    f = np.empty((2 * nl, 1))
    trial = np.empty(nl, np.complex128)
    d = np.empty(nl, np.complex128)
    norm = _residual(Yn, w, ld, v, f, jac)
    for _ in range(MAX_ITER):
        solve_into(jac, f)
        step = 0.0
        for k in range(nl):
            d[k] = complex(f[2 * k, 0], f[2 * k + 1, 0])
            step = _top(step, abs(d[k]))
        if not math.isfinite(step):
            return False
        lam = 1.0
        new = norm
        for _h in range(HALVINGS + 1):
            for k in range(nl):
                trial[k] = v[k] - lam * d[k]
            new = _residual(Yn, w, ld, trial, f, jac)
            if new < norm or step < TOL:
                break
            lam *= 0.5
        if not math.isfinite(new):
            return False
        v[:] = trial
        norm = new
        if step < TOL:
            return True
    return False


@njit
def solve_voltages(Yn, E, ld):
    """V_L (into ld[:, L_V]) for the EMFs E on the network table Yn (module docstring), by
    :func:`_newton` from the last solution, and where that fails (a step across a load's
    kink at v_min can stall it) again from w = -Z A_Lg E'', the voltages of the
    constant-admittance model, then from half of v_min at w's angles (every load an
    admittance there); False when none converges (ld then holds the first start's last
    iterate)."""
    n = E.shape[0]
    nl = Yn.shape[0] - n
    w = np.empty(nl, np.complex128)
    for k in range(nl):
        acc = 0j
        for j in range(n):
            acc += Yn[n + k, j] * E[j]
        w[k] = acc
    v = ld[:, L_V].copy()
    ok = _newton(Yn, w, ld, v)
    first = v.copy()
    if not ok:
        v[:] = w
        ok = _newton(Yn, w, ld, v)
    if not ok:  # from where every load is an admittance: its first step is that network's
        for k in range(nl):
            v[k] = 0.5 * ld[k, L_VMIN].real * w[k] / max(abs(w[k]), 1e-3)
        ok = _newton(Yn, w, ld, v)
    ld[:, L_V] = v if ok else first
    return ok


@njit
def network_currents(Yn, E, cur, ld):
    """The machines' currents cur = I (complex, one per machine) for their EMFs E on the
    network table Yn (Y_red where no load bus is kept); False when the load buses' voltages
    did not converge (:func:`solve_voltages`)."""
    n = E.shape[0]
    for i in range(n):
        acc = 0j
        for j in range(n):
            acc += Yn[i, j] * E[j]
        cur[i] = acc
    nl = Yn.shape[0] - n
    if nl == 0:
        return True
    ok = solve_voltages(Yn, E, ld)
    for k in range(nl):
        inj = injection(ld, k, ld[k, L_V])
        for i in range(n):
            cur[i] += Yn[i, n + k] * inj
    return ok


def reduce_with_loads(a: np.ndarray, ng: int) -> np.ndarray:
    """Y_n (module docstring) from A, the network reduced onto the internal nodes (the first
    ng rows) and L (the rest)."""
    z = np.linalg.inv(a[ng:, ng:])
    agl, alg = a[:ng, ng:], a[ng:, :ng]
    out = np.empty_like(a)
    out[:ng, :ng] = a[:ng, :ng] - agl @ z @ alg
    out[:ng, ng:] = agl @ z
    out[ng:, :ng] = -z @ alg
    out[ng:, ng:] = z
    return out
