"""Small dense linear solves for the plant models' compiled pieces: Gaussian elimination
with partial pivoting (the row with the largest ``|a_ik|``), real or complex.

Why not ``np.linalg`` inside numba: its LAPACK bindings cost about 15 s of compilation per
type signature (measured with numba 0.68, cold cache), against well under a second for
this, and for the sizes here (4 to 11 unknowns) the elimination is as fast as the call
into LAPACK, with no allocation. The result is that of the textbook algorithm (below),
deterministic, the same in every engine.
"""

from __future__ import annotations

import numpy as np

from swingloop.bus.jit import njit


@njit
def solve_into(a: np.ndarray, b: np.ndarray) -> None:
    """Solve ``a X = b`` in place: ``b`` (n, m) becomes X; ``a`` (n, n) is overwritten by
    its elimination. A singular matrix gives non-finite values (no exception)."""
    n = a.shape[0]
    m = b.shape[1]
    for c in range(n):
        p = c
        best = abs(a[c, c])
        for r in range(c + 1, n):
            v = abs(a[r, c])
            if v > best:
                p, best = r, v
        if p != c:
            for j in range(c, n):
                a[c, j], a[p, j] = a[p, j], a[c, j]
            for j in range(m):
                b[c, j], b[p, j] = b[p, j], b[c, j]
        piv = a[c, c]
        for r in range(c + 1, n):
            f = a[r, c] / piv
            if f == 0.0:
                continue
            for j in range(c + 1, n):
                a[r, j] -= f * a[c, j]
            for j in range(m):
                b[r, j] -= f * b[c, j]
    for c in range(n - 1, -1, -1):
        piv = a[c, c]
        for j in range(m):
            s = b[c, j]
            for k in range(c + 1, n):
                s -= a[c, k] * b[k, j]
            b[c, j] = s / piv
