"""The transfer-function blocks the control models are made of, compiled once: each takes
its input u and its state(s) and returns its output and its states' rates, so a model is
a few lines of blocks (:mod:`swingloop.pssenet.controls`). A time constant below ``TINY`` is zero:
a lag or lead-lag then passes its input through (scaled by its gain), as PSS/E's models
do; a washout of zero time constant gives nothing (the models that have one refuse it
where it would be a pure derivative).

Anti-windup (a limited integrator or lag): the state is held at its limit while its rate
points outwards (:func:`held`), and the model clips it to the limit after each step
(:func:`swingloop.pssenet.controls.clamp`).
"""

from __future__ import annotations

import math

from swingloop.bus.jit import njit

TINY = 1e-9  # s: a time constant below this is zero


def quad_sat(e1: float, s1: float, e2: float, s2: float) -> tuple[float, float]:
    """(A, B) of the quadratic saturation S(E) = B (E - A)^2 / E above A through
    (e1, s1) and (e2, s2); (0, 0) when there is none (s2 = 0 or s1 = 0). S(E) is the
    fraction E's excitation is raised by, so the saturated quantity is (1 + S) E."""
    if s1 <= 0 or s2 <= 0 or e1 <= 0 or e2 <= 0 or e1 == e2:
        return 0.0, 0.0
    a = math.sqrt(s1 * e1 / (s2 * e2))
    if a == 1:
        return 0.0, 0.0
    A = e2 - (e1 - e2) / (a - 1)
    B = s2 * e2 * (a - 1) ** 2 / (e1 - e2) ** 2
    return A, B


@njit
def sat(v, A, B):
    """S(v) = B (v - A)^2 / v above A (0 below, or with B = 0)."""
    if B == 0.0 or v <= A:
        return 0.0
    return B * (v - A) ** 2 / v


@njit
def sat_times(v, A, B):
    """S(v) v = B (v - A)^2 above A (0 below): the saturation's share of an exciter's
    field voltage, finite at v = 0 whatever A is."""
    if B == 0.0 or v <= A:
        return 0.0
    return B * (v - A) ** 2


@njit
def clip(v, lo, hi):
    return min(max(v, lo), hi)


@njit
def held(xv, rate, lo, hi):
    """The rate of a state held within [lo, hi]: none while at a limit and pointing out."""
    if (xv >= hi and rate > 0.0) or (xv <= lo and rate < 0.0):
        return 0.0
    return rate


@njit
def lag(u, xs, k, t):
    """(output, rate) of k / (1 + s t) with state xs (its output)."""
    if t < TINY:
        return k * u, 0.0
    return xs, (k * u - xs) / t


@njit
def lag_limited(u, xs, k, t, lo, hi):
    """(output, rate) of k / (1 + s t) whose output is held within [lo, hi]
    (anti-windup)."""
    if t < TINY:
        return clip(k * u, lo, hi), 0.0
    y = clip(xs, lo, hi)
    return y, held(y, (k * u - y) / t, lo, hi)


@njit
def lead_lag(u, xs, t1, t2):
    """(output, rate) of (1 + s t1) / (1 + s t2) with state xs; a pass-through when t2 is
    zero."""
    if t2 < TINY:
        return u, 0.0
    return t1 / t2 * (u - xs) + xs, (u - xs) / t2


@njit
def washout(u, xs, k, t):
    """(output, rate) of k s / (1 + s t) with state xs (nothing when t is zero)."""
    if t < TINY:
        return 0.0, 0.0
    return k / t * (u - xs), (u - xs) / t


@njit
def second_order(u, z1, z2, b0, b1, b2, a1, a2):
    """(output, rate of z1, rate of z2) of (b0 + b1 s + b2 s^2) / (1 + a1 s + a2 s^2) with
    the states z1 (the denominator's response to u) and z2 = dz1/dt; of first order when a2
    is zero (then b2 must be), a gain when a1 is too (then b1 must be)."""
    if a2 >= TINY:
        dz2 = (u - z1 - a1 * z2) / a2
        return b0 * z1 + b1 * z2 + b2 * dz2, z2, dz2
    if a1 >= TINY:
        dz1 = (u - z1) / a1
        return b0 * z1 + b1 * dz1, dz1, 0.0
    return b0 * u, 0.0, 0.0
