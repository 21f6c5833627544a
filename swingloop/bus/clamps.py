"""The devices' ratings as compiled clamps (numba), shared by the plant, the laws and every
engine: one implementation of each rating.

- ``disc``: ``u_P^2 + u_Q^2 <= u_max^2``; outside, scaled back onto the circle along the
  same direction (the SMES converter's apparent-power rating);
- ``interval``: ``0 <= u <= u_max`` (the SSSC's capacitive compensation range).

:func:`clamp_vector` clamps a whole command vector (device table order) in place and says
which devices had to be moved beyond rounding (``1e-9`` relative): that is what the plant
counts as a clamped command.
"""

from __future__ import annotations

import math

import numpy as np

from swingloop.bus.jit import njit

DISC, INTERVAL = 0, 1
RATINGS = {"disc": DISC, "interval": INTERVAL}  # the device table's rating -> kernel code


@njit
def disc(p: float, q: float, u_max: float) -> tuple[float, float]:
    """(u_P, u_Q) projected onto the disc of radius u_max, direction kept."""
    r = math.hypot(p, q)
    if r > u_max:
        return p * (u_max / r), q * (u_max / r)
    return p, q


@njit
def interval(u: float, u_max: float) -> float:
    """u clipped to [0, u_max]."""
    return 0.0 if u < 0.0 else u_max if u > u_max else u


@njit
def clamp_vector(u: np.ndarray, devs: np.ndarray, moved: np.ndarray) -> None:
    """Clamp the command vector ``u`` in place, device by device. ``devs`` has a row
    (start in u, rating code, u_max) per device; ``moved[j]`` is set to 1 where device j's
    command lay outside its rating beyond rounding, else 0."""
    for j in range(devs.shape[0]):
        s, kind, u_max = int(devs[j, 0]), int(devs[j, 1]), devs[j, 2]
        moved[j] = 0
        if kind == DISC:
            p, q = u[s], u[s + 1]
            if math.hypot(p, q) > u_max * (1.0 + 1e-9):
                moved[j] = 1
            u[s], u[s + 1] = disc(p, q, u_max)
        else:
            v = u[s]
            tol = 1e-9 * max(u_max, 1e-12)
            if v < -tol or v > u_max + tol:
                moved[j] = 1
            u[s] = interval(v, u_max)
