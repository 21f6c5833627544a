"""Trajectory outputs shared by every mode: the CSV row format and the swing monitor."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from plant_node.plant import Output

CSV_COLUMNS = ("t", "delta", "omega", "eqp", "edp", "efd", "pm", "pe", "P_A", "P_B", "Q_A",
               "Q_B", "I_A", "I_B", "V_M", "u_P", "u_Q", "u_sssc")


def csv_row(out: Output, u: Sequence[float]) -> tuple[float, ...]:
    """One CSV row: the grid instant's state and measurement, and the commands held next."""
    return (out.t, *out.x, out.pe, *out.frame, *u)


def csv_header() -> str:
    return ",".join(CSV_COLUMNS) + "\n"


def format_row(row: Sequence[float]) -> str:
    """repr() of each float: the shortest text that round-trips, so files compare bit for bit."""
    return ",".join(map(repr, map(float, row))) + "\n"


@dataclass
class SwingMonitor:
    """Loss of synchronism and the first-swing peak, fed one rotor angle per step."""

    delta0: float
    t_fault: float
    max_excursion: float = 0.0  # max of delta - delta_0 after the fault, rad
    peak: float = math.nan  # first local maximum of delta after the fault, rad
    t_unstable: float = math.inf  # first instant delta - delta_0 > pi
    _prev: float = math.nan

    def update(self, t: float, delta: float) -> bool:
        """Feed delta at time t; returns True at the step synchronism is lost."""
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

    @property
    def stable(self) -> bool:
        return math.isinf(self.t_unstable)

    @property
    def first_swing_peak(self) -> float:
        """The first local maximum, or NaN when delta never turned back (lost synchronism)."""
        return self.peak
