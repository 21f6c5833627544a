"""The PMU stage, compiled (numba): what a phasor measurement unit does to the exact frame.

Each phasor (V_M, I_A, I_B) gets a relative magnitude error e ~ N(0, mag_noise) and a phase
error phi ~ N(0, phase_noise); the powers follow from the noisy phasors::

    S_X' = V' conj(I_X') = S_X (1 + e_V)(1 + e_X) exp(j (phi_V - phi_X)),  X = A, B

(a common phase error cancels). The timestamp is rounded down to ``quantum``. The six
standard normals of a frame are drawn by the caller (the step engine one frame at a time,
the trajectory engine a whole run at once: the same values).
"""

from __future__ import annotations

import math

import numpy as np

from swingloop.bus.jit import njit


@njit
def _power(p: float, q: float, g: float, ph: float) -> tuple[float, float]:
    c, s = math.cos(ph), math.sin(ph)
    re, im = p * g, q * g
    return re * c - im * s, re * s + im * c


@njit
def pmu_noise(f: np.ndarray, z: np.ndarray, mag: float, phase: float, out: np.ndarray) -> None:
    """The frame ``f`` (FRAME_FIELDS order) with the PMU's errors, into ``out``; ``z`` the six
    standard normals (e_V, e_A, e_B scaled by ``mag``, phi_V, phi_A, phi_B by ``phase``).
    In real arithmetic, as CPython multiplies complex numbers."""
    e_v, e_a, e_b = z[0] * mag, z[1] * mag, z[2] * mag
    ph_v, ph_a, ph_b = z[3] * phase, z[4] * phase, z[5] * phase
    pa, qa = _power(f[0], f[2], (1 + e_v) * (1 + e_a), ph_v - ph_a)
    pb, qb = _power(f[1], f[3], (1 + e_v) * (1 + e_b), ph_v - ph_b)
    out[0], out[1], out[2], out[3] = pa, pb, qa, qb
    out[4], out[5], out[6] = f[4] * (1 + e_a), f[5] * (1 + e_b), f[6] * (1 + e_v)


@njit
def pmu_stamp(t: float, quantum: float) -> float:
    """The timestamp a PMU reports for instant t: rounded down to ``quantum`` (0: exact)."""
    if quantum > 0:
        return math.floor(t / quantum + 1e-9) * quantum
    return t
