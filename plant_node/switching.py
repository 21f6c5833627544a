"""Where a step of a switched plant splits: the fault's instants inside a step.

A plant whose network switches at ``t_on`` (the fault) and ``t_off`` (its clearing)
integrates a step ``[t0, t0 + h)`` that contains one of them in pieces, each on the
configuration at the piece's middle, so a clearing time need not lie on the step's grid
(a critical clearing time is found to a tenth of the step).
"""

from __future__ import annotations

import math

from swingloop.bus.jit import njit


@njit
def piece_ends(t0: float, h: float, t_on: float, t_off: float
               ) -> tuple[int, float, float, float]:
    """(n, e0, e1, e2): the step from t0 ends its n pieces at e0..e(n-1) (the switching
    instants strictly inside the step in order, then t0 + h)."""
    t1 = t0 + h
    a = t_on if t0 < t_on < t1 else math.inf
    b = t_off if t0 < t_off < t1 else math.inf
    lo, hi = min(a, b), max(a, b)
    if lo == math.inf:
        return 1, t1, t1, t1
    if hi == math.inf or hi == lo:
        return 2, lo, t1, t1
    return 3, lo, hi, t1
