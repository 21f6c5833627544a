"""Trajectory outputs shared by every mode: CSV text and the swing monitor with its status."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swingloop.bus.jit import njit

# Statuses of a trajectory (the monitor's verdict, in every mode)
STABLE, LOST_SYNC, NON_FINITE = "stable", "lost_synchronism", "non_finite"


def csv_header(columns: Sequence[str]) -> str:
    return ",".join(columns) + "\n"


def format_row(row: Sequence[float]) -> str:
    """repr() of each float: the shortest text that round-trips, so files compare bit for bit."""
    return ",".join(map(repr, map(float, row))) + "\n"


# the monitor's array: the reference angle and the fault instant, then what it found
M_DELTA0, M_T_FAULT, M_MAX_EXC, M_PEAK, M_T_UNSTABLE, M_T_NON_FINITE, M_PREV = range(7)
N_MON = 7


def monitor_array(delta0: float, t_fault: float) -> np.ndarray:
    return np.array([delta0, t_fault, 0.0, math.nan, math.inf, math.inf, math.nan])


@njit
def monitor_update(m: np.ndarray, t: float, delta: float) -> bool:
    """Feed delta (rad) at simulated time t (s); True at the step the run has failed
    (synchronism lost, or a non-finite angle)."""
    if not math.isfinite(delta):
        if math.isinf(m[M_T_NON_FINITE]):
            m[M_T_NON_FINITE] = t
            return True
        return False
    prev = m[M_DELTA0] if math.isnan(m[M_PREV]) else m[M_PREV]
    exc = delta - m[M_DELTA0]
    if t > m[M_T_FAULT]:
        m[M_MAX_EXC] = max(m[M_MAX_EXC], exc)
        # the first local maximum above delta_0: an angle that dips first (a spread of
        # several machines can, at the fault) has not swung yet, and one that turns back
        # only after slipping a pole (a run that goes on past the loss) never turned back
        if (math.isnan(m[M_PEAK]) and delta < prev and prev > m[M_DELTA0]
                and math.isinf(m[M_T_UNSTABLE])):
            m[M_PEAK] = prev
    m[M_PREV] = delta
    if exc > math.pi and math.isinf(m[M_T_UNSTABLE]):
        m[M_T_UNSTABLE] = t
        return True
    return False


class SwingMonitor:
    """Loss of synchronism, the first-swing peak and numerical failure, fed one angle a step
    (:func:`monitor_update`, compiled; the trajectory engine calls the same function).

    A non-finite angle is a numerical failure (the step is too large for the fastest time
    constant, or a law drove the plant somewhere it cannot be integrated): it ends the run
    with status ``non_finite``, never "stable" and never "lost synchronism".
    """

    def __init__(self, delta0: float, t_fault: float, m: np.ndarray | None = None) -> None:
        self.m = monitor_array(delta0, t_fault) if m is None else m

    def update(self, t: float, delta: float) -> bool:
        return bool(monitor_update(self.m, t, delta))

    def mark_non_finite(self, t: float) -> None:
        """Record a numerical failure seen elsewhere (a non-finite output at time t)."""
        self.m[M_T_NON_FINITE] = min(self.m[M_T_NON_FINITE], t)

    delta0 = property(lambda self: float(self.m[M_DELTA0]))
    t_fault = property(lambda self: float(self.m[M_T_FAULT]))
    max_excursion = property(lambda self: float(self.m[M_MAX_EXC]),
                             doc="max of delta - delta_0 after the fault, rad")
    peak = property(lambda self: float(self.m[M_PEAK]),
                    doc="first local maximum of delta above delta_0 after the fault, rad")
    t_unstable = property(lambda self: float(self.m[M_T_UNSTABLE]),
                          doc="first instant delta - delta_0 > pi")
    t_non_finite = property(lambda self: float(self.m[M_T_NON_FINITE]),
                            doc="first instant the angle was not finite")

    @property
    def status(self) -> str:
        if math.isfinite(self.t_non_finite):
            return NON_FINITE
        return STABLE if math.isinf(self.t_unstable) else LOST_SYNC

    @property
    def stable(self) -> bool:
        return self.status == STABLE

    @property
    def first_swing_peak(self) -> float:
        """The first local maximum above delta_0, or NaN when delta never turned back (lost
        synchronism) or never rose above delta_0."""
        return self.peak

    def verdict(self, t_end: float | None = None, window: float | None = None) -> str:
        """One line for people; a stable run shorter than the CCT window (``t_end`` the last
        instant simulated, ``window`` the study's) says it is only stable so far."""
        if self.status == NON_FINITE:
            return (f"FAILED (non-finite state at t = {self.t_non_finite:.4f} s; the step is "
                    "likely too large for the fastest time constant)")
        if self.status == LOST_SYNC:
            return f"UNSTABLE (lost synchronism at t = {self.t_unstable:.3f} s)"
        return "STABLE" + so_far(t_end, self.t_fault, window)


def so_far(t_end: float | None, t_fault: float, window: float | None) -> str:
    """" so far (...)" when a run ended before the CCT window after the fault did."""
    if t_end is None or window is None or not math.isfinite(t_fault):
        return ""
    if t_end < t_fault:
        return f" so far (the run ended before the fault at t = {t_fault:g} s)"
    if t_end < t_fault + window - 1e-9:
        return (f" so far (the run ended {t_end - t_fault:.3f} s after the fault instant; "
                f"the CCT window is {window:g} s)")
    return ""
