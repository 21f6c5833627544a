"""What every plant model shares: the grid clock, the fault window, the device commands
held and clamped to their ratings (a model subclasses :class:`PlantBase` and writes its
physics; ``_set_network`` is called whenever the commands in force change)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from bus.devices import CLAMPS, DEVICES, SLICES, STATUS_FIELDS, ZERO
from bus.scenario import Scenario


@dataclass
class PlantCounters:
    steps: int = 0
    clamped: dict[str, int] = field(default_factory=dict)  # commands beyond the rating


Clamp = tuple[str, slice, Any, float]  # device, its fields in u, clamp function, rating


def device_clamps(scn: Scenario, devices: Sequence[str]) -> list[Clamp]:
    """Each device's clamp on its rating (from the device table), for clamp_commands."""
    return [(d, SLICES[d], CLAMPS[DEVICES[d].rating], DEVICES[d].u_max(scn)) for d in devices]


def clamp_commands(u: Sequence[float], clamps: Sequence[Clamp], counters: PlantCounters
                   ) -> tuple[tuple[float, ...], tuple[str, ...]]:
    """The command vector with each device clamped to its rating, and the devices that had
    to be (counted). Raises ValueError naming the field for a non-finite command."""
    for name, v in zip(STATUS_FIELDS, u, strict=True):
        if v - v != 0.0:  # inf or nan
            raise ValueError(f"command {name} = {v!r} is not finite")
    clamped = []
    new = list(u)
    for d, sl, clamp, u_max in clamps:
        vals, c = clamp(tuple(new[sl]), u_max)
        new[sl] = vals
        if c:
            counters.clamped[d] = counters.clamped.get(d, 0) + 1
            clamped.append(d)
    return tuple(new), tuple(clamped)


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
        self._clamps = device_clamps(scn, self.devices)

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
        t, clamped = clamp_commands(u, self._clamps, self.counters)
        if t != self.u:
            self.u = t
            self._set_network()
        return clamped
