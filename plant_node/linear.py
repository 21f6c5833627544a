"""Small-signal analysis: the Jacobian at the pre-fault equilibrium and its modes."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from plant_node.machine import derivatives, machine_constants
from plant_node.network import N_TH, network_constants, thevenin
from plant_node.plant import operating_point
from swingloop.bus.scenario import Scenario


class Mode(NamedTuple):
    eigenvalue: complex
    freq_hz: float
    damping_ratio: float


def jacobian(scn: Scenario, eps: float = 1e-7) -> np.ndarray:
    """Central-difference Jacobian of the 6th-order model at the operating point (no devices)."""
    op = operating_point(scn)
    nc = network_constants(scn.network, scn.machine.xd_prime)
    mc = machine_constants(scn, op.efd0, op.p0)
    th = np.zeros(N_TH)
    thevenin(nc, 0.0, 0.0, 0.0, False, th)
    x0 = np.array(op.x0, dtype=float)
    a = np.empty((6, 6))
    for j in range(6):
        dx = np.zeros(6)
        dx[j] = eps
        fp = np.array(derivatives(tuple(x0 + dx), th, mc))
        fm = np.array(derivatives(tuple(x0 - dx), th, mc))
        a[:, j] = (fp - fm) / (2 * eps)
    return a


def modes(scn: Scenario) -> list[Mode]:
    """Every oscillatory mode (positive imaginary part), sorted by frequency."""
    eig = np.linalg.eigvals(jacobian(scn))
    out = [Mode(complex(lam), lam.imag / (2 * np.pi), -lam.real / abs(lam))
           for lam in eig if lam.imag > 1e-9]
    return sorted(out, key=lambda m: m.freq_hz)


def small_signal(scn: Scenario) -> tuple[list[Mode], Mode, str]:
    """The seam's small-signal entry (the plant class's SMALL_SIGNAL)."""
    return modes(scn), electromechanical_mode(scn), "electromechanical"


def electromechanical_mode(scn: Scenario) -> Mode:
    """The rotor-angle mode: the oscillatory eigenvector with the largest delta participation."""
    a = jacobian(scn)
    eig, vec = np.linalg.eig(a)
    best, score = None, -1.0
    for i, lam in enumerate(eig):
        if lam.imag <= 1e-9:
            continue
        v = vec[:, i] / np.linalg.norm(vec[:, i])
        part = abs(v[0]) + abs(v[1])
        if part > score:
            best, score = lam, part
    if best is None:
        raise ValueError("the linearised system has no oscillatory mode")
    return Mode(complex(best), best.imag / (2 * np.pi), -best.real / abs(best))
