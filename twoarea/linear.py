"""Small-signal analysis of the two-area plant: the state matrix at the pre-fault equilibrium
(central differences of ``twoarea.machines.derivatives``, the stepper's own right-hand side),
its eigenvalues and the inter-area mode.

The inter-area mode is the oscillatory eigenvalue whose right eigenvector swings the two
areas' rotor angles against each other: of the electromechanical modes (rotor angles and
speeds hold at least half of the participation ``|v_ik w_ki|``), the one with the largest
``|sum_area1 v_delta - sum_area2 v_delta|`` relative to ``sum |v_delta|``.
Damping ratio ``zeta = -Re(lambda) / |lambda|``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bus.scenario import Scenario
from plant_node.linear import Mode as SeamMode
from twoarea.machines import ROWS, derivatives
from twoarea.plant import TwoAreaPlant


def state_matrix(p: TwoAreaPlant, eps: float = 1e-6) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """A = df/dx at the plant's current state and pre-fault configuration; the states kept
    (row, machine) are those the level integrates."""
    keep = [(r, i) for r in ROWS[p.level] for i in range(4)
            if (r != 6 or p.exciter) and (r < 7 or p.governor)]
    n = len(keep)
    a = np.empty((n, n))
    net = p.nets[0]
    for j, (r, i) in enumerate(keep):
        xp, xm = list(p.x), list(p.x)
        xp[4 * r + i] += eps
        xm[4 * r + i] -= eps
        fp, fm = derivatives(xp, net, p.tc), derivatives(xm, net, p.tc)
        a[:, j] = [(fp[4 * rr + ii] - fm[4 * rr + ii]) / (2 * eps) for rr, ii in keep]
    return a, keep


class Mode(NamedTuple):
    eigenvalue: complex
    f_hz: float
    zeta: float


def modes(p: TwoAreaPlant) -> tuple[np.ndarray, Mode]:
    """All eigenvalues, and the inter-area mode."""
    a, keep = state_matrix(p)
    lam, right = np.linalg.eig(a)
    left = np.linalg.inv(right)
    part = np.abs(right * left.T)  # participation of state i in mode k: |v_ik w_ki|
    part /= part.sum(axis=0)
    mech = [j for j, (r, _) in enumerate(keep) if r <= 1]
    rows = [j for j, (r, _) in enumerate(keep) if r == 0]
    best, score = None, -1.0
    for k, z in enumerate(lam):
        if z.imag <= 1e-6 or part[mech, k].sum() < 0.5:
            continue
        v = right[rows, k]
        v = v / v[np.argmax(np.abs(v))]
        s = abs(v[:2].real.sum() - v[2:].real.sum()) / np.abs(v).sum()
        if s > score:
            best, score = z, s
    if best is None:
        raise ValueError("no electromechanical mode")
    return lam, Mode(complex(best), best.imag / (2 * math.pi), -best.real / abs(best))


def small_signal(scn: Scenario) -> tuple[list[SeamMode], SeamMode, str]:
    """The seam's small-signal entry (the plant class's SMALL_SIGNAL): every oscillatory mode
    by frequency, and the inter-area one."""
    lam, m = modes(TwoAreaPlant(scn))
    out = sorted((SeamMode(complex(z), z.imag / (2 * math.pi), -z.real / abs(z))
                  for z in lam if z.imag > 1e-6), key=lambda x: x.freq_hz)
    tagged = min(out, key=lambda x: abs(x.eigenvalue - m.eigenvalue))
    return out, tagged, "inter-area"
