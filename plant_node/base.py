"""What every plant model shares: the grid clock, the fault window, the device commands
held and clamped to their ratings (a model subclasses :class:`PlantBase` and writes its
physics; ``_set_network`` is called whenever the commands in force change)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from swingloop.bus.clamps import clamp_vector
from swingloop.bus.devices import STATUS_FIELDS, ZERO, clamp_table
from swingloop.bus.scenario import Scenario


@dataclass
class PlantCounters:
    steps: int = 0
    clamped: dict[str, int] = field(default_factory=dict)  # commands beyond the rating


class Clamps:
    """The model's devices' ratings (from the device table) as the compiled clamp's table."""

    def __init__(self, scn: Scenario, devices: Sequence[str]) -> None:
        self.devices = tuple(devices)
        self.table = clamp_table(scn, devices)
        self.moved = np.zeros(len(devices), dtype=np.int64)

    def __call__(self, u: Sequence[float], counters: PlantCounters
                 ) -> tuple[tuple[float, ...], tuple[str, ...]]:
        """The command vector with each device clamped to its rating, and the devices that
        had to be (counted). Raises ValueError naming the field for a non-finite command."""
        for name, v in zip(STATUS_FIELDS, u, strict=True):
            if v - v != 0.0:  # inf or nan
                raise ValueError(f"command {name} = {v!r} is not finite")
        arr = np.array(u, dtype=float)
        clamp_vector(arr, self.table, self.moved)
        clamped = tuple(d for d, m in zip(self.devices, self.moved.tolist(), strict=True) if m)
        for d in clamped:
            counters.clamped[d] = counters.clamped.get(d, 0) + 1
        return tuple(arr.tolist()), clamped


class PlantBase:
    """Grid time ``t = k h``, the fault on for ``t_on <= t < t_off``, the command vector
    ``u`` (device table order) and its clamping; subclasses set ``devices`` and write
    ``_set_network``, ``step``, ``output`` and the rest of the PlantModel protocol."""

    devices: tuple[str, ...] = ()

    def __init__(self, scn: Scenario, clear: float | None) -> None:
        self.scn = scn
        self.h = scn.sim.step
        f = scn.fault
        clear = f.clear if clear is None else clear
        self.t_on = f.t_fault if f.enabled else math.inf
        self.t_off = f.t_fault + clear if f.enabled else math.inf
        self.k = 0
        self.u: tuple[float, ...] = ZERO
        self.counters = PlantCounters()
        self._clamps = Clamps(scn, self.devices)

    @property
    def t(self) -> float:
        """Simulated time of the current grid instant, s."""
        return self.k * self.h

    @property
    def t_fault(self) -> float:
        return self.t_on

    def fault_on(self, t: float | None = None) -> bool:
        t = self.t if t is None else t
        return self.t_on <= t < self.t_off

    def _set_network(self) -> None:
        raise NotImplementedError

    def apply(self, u: Sequence[float]) -> tuple[str, ...]:
        """Hold the command vector ``u`` (device table order) from the next step on, each
        device clamped to its rating. Returns the devices that had to be clamped (counted).
        Raises ValueError naming the field for a non-finite command."""
        t, clamped = self._clamps(u, self.counters)
        if t != self.u:
            self.u = t
            self._set_network()
        return clamped
