"""Trajectory outputs shared by every mode: CSV text and the swing monitor with its status."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

# Statuses of a trajectory (the monitor's verdict, in every mode)
STABLE, LOST_SYNC, NON_FINITE = "stable", "lost_synchronism", "non_finite"


def csv_header(columns: Sequence[str]) -> str:
    return ",".join(columns) + "\n"


def format_row(row: Sequence[float]) -> str:
    """repr() of each float: the shortest text that round-trips, so files compare bit for bit."""
    return ",".join(map(repr, map(float, row))) + "\n"


@dataclass
class SwingMonitor:
    """Loss of synchronism, the first-swing peak and numerical failure, fed one angle a step.

    A non-finite angle is a numerical failure (the step is too large for the fastest time
    constant, or a law drove the plant somewhere it cannot be integrated): it ends the run
    with status ``non_finite``, never "stable" and never "lost synchronism".
    """

    delta0: float
    t_fault: float
    max_excursion: float = 0.0  # max of delta - delta_0 after the fault, rad
    peak: float = math.nan  # first local maximum of delta after the fault, rad
    t_unstable: float = math.inf  # first instant delta - delta_0 > pi
    t_non_finite: float = math.inf  # first instant the angle was not finite
    _prev: float = math.nan

    def update(self, t: float, delta: float) -> bool:
        """Feed delta at time t; returns True at the step the run has failed (synchronism
        lost, or a non-finite state)."""
        if not math.isfinite(delta):
            if math.isinf(self.t_non_finite):
                self.t_non_finite = t
                return True
            return False
        prev = self.delta0 if math.isnan(self._prev) else self._prev
        exc = delta - self.delta0
        if t > self.t_fault:
            self.max_excursion = max(self.max_excursion, exc)
            if math.isnan(self.peak) and delta < prev:
                self.peak = prev
        self._prev = delta
        if exc > math.pi and math.isinf(self.t_unstable):
            self.t_unstable = t
            return True
        return False

    def mark_non_finite(self, t: float) -> None:
        """Record a numerical failure seen elsewhere (a non-finite output at time t)."""
        self.t_non_finite = min(self.t_non_finite, t)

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
        """The first local maximum, or NaN when delta never turned back (lost synchronism)."""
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
