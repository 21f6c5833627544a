"""Device ratings: what a valid command is (used by the plant to clamp, by controllers to limit).

SMES: the circular limit ``u_P^2 + u_Q^2 <= u_max^2``, scaled back onto the circle along the
same direction when outside. SSSC: ``0 <= u <= u_max``. Works on floats or numpy arrays.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def clamp_smes(u_p: Any, u_q: Any, u_max: float) -> tuple[Any, Any]:
    """Project (u_P, u_Q) onto the disc of radius u_max (direction kept)."""
    if isinstance(u_p, float) and isinstance(u_q, float):  # the node path: no numpy
        r = math.hypot(u_p, u_q)
        if r > u_max:
            return u_p * (u_max / r), u_q * (u_max / r)
        return u_p, u_q
    r = np.hypot(u_p, u_q)
    scale = np.where(r > u_max, u_max / np.where(r > 0, r, 1.0), 1.0)
    if np.ndim(scale) == 0:
        s = float(scale)
        return float(u_p) * s, float(u_q) * s
    return u_p * scale, u_q * scale


def clamp_sssc(u: Any, u_max: float) -> Any:
    """Clip the series compensation to [0, u_max]."""
    if isinstance(u, float):
        return 0.0 if u < 0.0 else u_max if u > u_max else u
    out = np.clip(u, 0.0, u_max)
    return float(out) if np.ndim(out) == 0 else out


def smes_outside(u_p: float, u_q: float, u_max: float, rtol: float = 1e-9) -> bool:
    """True when the command lies outside the circle (beyond rounding)."""
    return u_p * u_p + u_q * u_q > (u_max * (1.0 + rtol)) ** 2


def sssc_outside(u: float, u_max: float, rtol: float = 1e-9) -> bool:
    return u < -rtol * max(u_max, 1e-12) or u > u_max * (1.0 + rtol)
