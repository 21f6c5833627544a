"""The network a PSS/E case's machines see, and the events' topologies (the machines
themselves, classical or detailed, are :mod:`swingloop.pssenet.dynamic`'s).

Each machine i is a source behind its impedance (r_a + j x''_d; a GENCLS machine's ZR + jZX
of the RAW generator record), on the system base S_b. Loads are constant admittances at their
power-flow voltage (Y = conj(S)/|V|^2, the time-domain default of ANDES and PSS/E's
conversion); with ``loads = "zip"`` the buses carrying constant-power or constant-current
parts are kept in the reduction and solved with their nonlinear injections
(:mod:`swingloop.pssenet.loads`). The network is Kron-reduced onto the internal nodes once per
topology:

    Y_red = Y_gg - Y_gb Y_bb^-1 Y_bg,   I = Y_red E,

pre-fault, fault-on (a shunt 1/(r_f + j x_f) at the faulted bus) and post-fault (the named
branches out), switching at grid instants (:func:`spans`).

Synchronism is lost when a machine's angle from the inertia centre,
delta_i - sum_j M_j delta_j / sum_j M_j, passes pi (``SLIP``) within the simulated span
(:func:`peak_from_coi`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from swingloop.bus.errors import CaseError
from swingloop.pssenet.loads import Loads, reduce_with_loads
from swingloop.pssenet.network import Network
from swingloop.pssenet.powerflow import PowerFlow

SLIP = math.pi  # rad: a machine this far from the inertia centre has lost synchronism
# rad/s: an eigenvalue with a larger imaginary part is a swing mode's (a period under two hours;
# the double zero of undamped machines splits by about 1e-5 under the differences)
OSCILLATORY = 1e-3


class Sources(Protocol):
    """What the network reduction needs of a case's machines
    (:class:`swingloop.pssenet.dynamic.Dynamics`, or the plant's): each one's terminal bus index
    and source
    admittance 1 / (r_a + j x) on the system base."""

    bus: np.ndarray
    y_source: np.ndarray


def admittance(net: Network, pf: PowerFlow, mach: Sources,
               out_of_service: frozenset[str] = frozenset()) -> np.ndarray:
    """The dense bus admittance matrix the machines see: the branches in service, the
    loads as admittances at their power-flow voltage, each machine's source admittance to
    ground at its terminal (its EMF shorted)."""
    Y = net.ybus(out_of_service).toarray()
    Y[np.diag_indices(net.n)] += np.conj(pf.s_load) / np.abs(pf.V) ** 2
    for k, y in zip(mach.bus, mach.y_source, strict=True):
        Y[k, k] += y
    return Y


def reduced(net: Network, pf: PowerFlow, mach: Sources, *,
            out_of_service: frozenset[str] = frozenset(),
            fault: tuple[int, complex] | None = None,
            loads: Loads | None = None) -> np.ndarray:
    """Y_red onto the internal nodes (complex, machines x machines) for one topology:
    ``out_of_service`` branch names, ``fault`` = (bus index, fault impedance); with
    ``loads`` keeping buses L (``loads = "zip"``), the table Y_n over the internal nodes and
    L instead (:mod:`swingloop.pssenet.loads`)."""
    Y = admittance(net, pf, mach, out_of_service)
    if fault is not None:
        Y[fault[0], fault[0]] += 1 / fault[1]
    try:
        if loads is not None and len(loads.bus):
            return reduce_with_loads(onto(Y, mach, loads.bus), len(mach.bus))
        Ygb = np.zeros((len(mach.bus), net.n), complex)
        Ygb[np.arange(len(mach.bus)), mach.bus] = -mach.y_source
        Ygg = np.diag(mach.y_source)
        return Ygg - Ygb @ np.linalg.solve(Y, Ygb.T)
    except np.linalg.LinAlgError:
        raise CaseError(f"{net.case.path}: the network is singular with "
                        f"{', '.join(sorted(out_of_service)) or 'no branch'} out (a bus left "
                        "with no path to ground)") from None


def onto(Y: np.ndarray, mach: Sources, keep: np.ndarray) -> np.ndarray:
    """The bus admittance Y with the machines' internal nodes, reduced onto those nodes
    (first) and the buses ``keep``."""
    ng, n = len(mach.bus), len(Y)
    full = np.zeros((ng + n, ng + n), complex)
    full[:ng, :ng] = np.diag(mach.y_source)
    full[ng:, ng:] = Y
    full[np.arange(ng), ng + mach.bus] = -mach.y_source
    full[ng + mach.bus, np.arange(ng)] = -mach.y_source
    r = np.concatenate([np.arange(ng), ng + keep])
    e = np.setdiff1d(np.arange(ng + n), r)
    return full[np.ix_(r, r)] - full[np.ix_(r, e)] @ np.linalg.solve(full[np.ix_(e, e)],
                                                                     full[np.ix_(e, r)])


@dataclass
class Event:
    """A bus fault from ``t_fault`` to ``t_clear`` (s), the ``trip`` branches opened at
    ``t_clear``; the fault impedance r_f + j x_f in pu (ANDES's default 1e-4 j)."""

    bus: int  # the case's bus number
    t_fault: float
    t_clear: float
    trip: tuple[str, ...] = ()
    z_fault: complex = 1e-4j


def spans(net: Network, event: Event, reduce: Callable[..., np.ndarray], *,
          duration: float, h: float) -> list[tuple[np.ndarray, int]]:
    """The event as (Y_red, the grid step it holds until): pre-fault until the fault,
    fault-on until clearing, post-fault (the tripped branches out) until ``duration``;
    ``reduce(out_of_service=..., fault=...)`` Kron-reduces one topology. Errors name a
    tripped branch the case does not have, and times out of order."""
    names = {br.name for br in net.branches}
    for b in event.trip:
        if b not in names:
            ends = set(b.split(" ", 1)[-1].split(":")[0].split("-"))
            close = sorted(n for n in names
                           if ends <= set(n.split(" ", 1)[1].split(":")[0].split("-")))[:3]
            raise CaseError(f"{net.case.path}: no branch {b!r} in service"
                            + (f" (near: {', '.join(close)})" if close else ""))
    k_on, k_off, k_end = (round(x / h) for x in (event.t_fault, event.t_clear, duration))
    if not 0 <= k_on <= k_off <= k_end:
        raise CaseError(f"the event's times {event.t_fault}, {event.t_clear} must lie in "
                        f"[0, duration = {duration}] in order")
    tops = [reduce(), reduce(fault=(net.index(event.bus), event.z_fault)),
            reduce(out_of_service=frozenset(event.trip))]
    return [(np.ascontiguousarray(Yr), k) for Yr, k in zip(tops, (k_on, k_off, k_end),
                                                           strict=True)]


def relative_to_coi(delta: np.ndarray, M: np.ndarray) -> np.ndarray:
    """The angles against the centre of inertia, sum M_i delta_i / sum M_i."""
    return delta - (delta @ M / M.sum())[:, None]


def peak_from_coi(delta: np.ndarray, M: np.ndarray) -> tuple[float, int]:
    """(the largest |angle from the inertia centre| over the run, rad; its machine's
    column)."""
    rel = np.abs(relative_to_coi(delta, M))
    j = int(np.argmax(np.max(rel, axis=0)))
    return float(np.max(rel[:, j])), j


def oscillatory(mu: np.ndarray) -> np.ndarray:
    """The eigenvalues of the oscillatory modes, one of each conjugate pair (Im > 0)."""
    return mu[mu.imag > OSCILLATORY]
