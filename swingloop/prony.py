"""Modes of a sampled ringdown: the matrix pencil method (Hua and Sarkar 1990), a robust
form of Prony's analysis.

For samples ``y_n = sum_k a_k z_k^n`` (``z_k = exp(lambda_k dt)``), the Hankel matrix of the
mean-free signal, truncated to its ``order`` leading singular vectors ``V``, gives the
``z_k`` as the eigenvalues of ``pinv(V_1) V_2`` (``V`` without its last, first row); the
amplitudes follow by least squares. Damping ratio ``zeta = -Re(lambda) / |lambda|``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class Ringdown(NamedTuple):
    f_hz: float
    zeta: float
    amplitude: float
    eigenvalue: complex


def modes(y: np.ndarray, dt: float, order: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """(eigenvalues lambda_k in 1/s, amplitudes a_k) of the mean-free samples y."""
    y = np.asarray(y, dtype=float) - float(np.mean(y))
    n = len(y)
    if n < 4 * order:
        raise ValueError(f"{n} samples are too few for order {order} (need {4 * order})")
    rows = n - n // 2
    hankel = np.lib.stride_tricks.sliding_window_view(y, n // 2 + 1)[:rows]
    _, _, vh = np.linalg.svd(hankel, full_matrices=False)
    v = vh[:order].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:])
    lam = np.log(z.astype(complex)) / dt
    amp = np.linalg.lstsq(np.vander(z, n, increasing=True).T, y.astype(complex), rcond=None)[0]
    return lam, amp


def dominant(y: np.ndarray, dt: float, f_lo: float, f_hi: float, order: int = 10) -> Ringdown:
    """The largest-amplitude oscillatory mode with f_lo <= f <= f_hi Hz."""
    lam, amp = modes(y, dt, order)
    f = lam.imag / (2 * math.pi)
    ok = (f >= f_lo) & (f <= f_hi)
    if not ok.any():
        raise ValueError(f"no oscillatory mode between {f_lo} and {f_hi} Hz")
    k = int(np.argmax(np.where(ok, np.abs(amp), -1.0)))
    z = complex(lam[k])
    return Ringdown(f[k], -z.real / abs(z), 2.0 * float(abs(amp[k])), z)
