"""The device table: every actuator a plant may have, declared once.

A device is a row: its name (also its key, ``swingloop/<run>/<name>/command``, and its
scenario section, which holds its rating ``u_max``), its command fields in order (name on
the wire, the measurement field that reports it in force, unit, what a positive value
does), its rating check and clamp, and the offset its link model adds to the scenario seed.
Messages, keys, the plant's command vector, the recorder's channels, the viewer's entities,
replay and the CLI are all derived from this table; nothing else spells a device name
(except the plant model's physics, the built-in laws and the scenario files).

The plant's **command vector** ``u`` is every device's fields concatenated in table order:
``(u_P, u_Q, u_sssc)`` today. :func:`merge` writes one device's fields into it.

A device's rating is one of the compiled clamps of ``swingloop.bus.clamps`` (``disc``: the SMES's
apparent-power circle; ``interval``: the SSSC's range), named by ``rating``;
:func:`clamp_table` is the array the compiled engines clamp a command vector with.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from swingloop.bus.clamps import RATINGS, clamp_vector
from swingloop.bus.errors import ParameterError

Vector = tuple[float, ...]


@dataclass(frozen=True)
class CommandField:
    """One field of a device's command."""

    name: str  # on the wire, in the device's command message
    status: str  # the measurement field reporting the value in force
    unit: str
    meaning: str  # what a positive value does


@dataclass(frozen=True)
class Device:
    """One row of the device table."""

    name: str
    title: str  # for people: "SMES (controllable shunt admittance at M)"
    fields: tuple[CommandField, ...]
    rating: str  # "disc" or "interval" (see bus.clamps)
    rating_text: str  # the rating in words, with its key
    seed_offset: int  # its link model draws from link.seed + seed_offset

    @property
    def field_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    @property
    def status_names(self) -> tuple[str, ...]:
        return tuple(f.status for f in self.fields)

    @property
    def message_name(self) -> str:
        """The command message's type name (MCAP schema ``swingloop.<name>``)."""
        return self.name.capitalize() + "Command"

    def u_max(self, scn: Any) -> float:
        """The device's rating in a scenario: ``[<name>] u_max``."""
        return float(getattr(scn, self.name).u_max)

    def clamp(self, values: Sequence[float], u_max: float) -> tuple[Vector, bool]:
        """Values within the rating, and whether they had to be moved (beyond rounding)."""
        u = np.array(values, dtype=float)
        moved = np.zeros(1, dtype=np.int64)
        clamp_vector(u, np.array([[0.0, RATINGS[self.rating], u_max]]), moved)
        return tuple(u.tolist()), bool(moved[0])


SMES = Device(
    name="smes",
    title="SMES: controllable shunt admittance Y_s = (u_P + j u_Q) / |Z_th,M| at bus M",
    fields=(
        CommandField("u_P", "u_P", "pu", "conductance: the SMES absorbs active power "
                                        "(charges), P = u_P |V_M|^2 / |Z_th,M|"),
        CommandField("u_Q", "u_Q", "pu", "capacitive susceptance: the SMES supplies reactive "
                                        "power (raises |V_M|)"),
    ),
    rating="disc", rating_text="u_P^2 + u_Q^2 <= smes.u_max^2 (scaled back onto the circle)",
    seed_offset=0,
)

SSSC = Device(
    name="sssc",
    title="SSSC: controllable series reactance, line reactance x_A + x_B - u",
    fields=(
        CommandField("u", "u_sssc", "pu", "capacitive compensation: the line is shorter "
                                         "(more transfer capacity)"),
    ),
    rating="interval", rating_text="0 <= u <= sssc.u_max (clipped)",
    seed_offset=1,
)

DEVICES: dict[str, Device] = {d.name: d for d in (SMES, SSSC)}
NAMES: tuple[str, ...] = tuple(DEVICES)
STATUS_FIELDS: tuple[str, ...] = tuple(s for d in DEVICES.values() for s in d.status_names)
ZERO: Vector = (0.0,) * len(STATUS_FIELDS)


def device(name: str) -> Device:
    """The table row of ``name``; an unknown name is an error listing the known ones."""
    try:
        return DEVICES[name]
    except KeyError:
        raise ParameterError(f"unknown device {name!r} (known: {', '.join(NAMES)})") from None


def _slices() -> dict[str, slice]:
    out, i = {}, 0
    for d in DEVICES.values():
        out[d.name] = slice(i, i + len(d.fields))
        i += len(d.fields)
    return out


SLICES: dict[str, slice] = _slices()


def merge(u: Vector, name: str, values: Sequence[float]) -> Vector:
    """The command vector ``u`` with device ``name``'s fields replaced by ``values``."""
    s = SLICES[name]
    return (*u[:s.start], *values, *u[s.stop:])


def part(u: Vector, name: str) -> Vector:
    """Device ``name``'s fields of the command vector."""
    return tuple(u[SLICES[name]])


def parse_devices(text: str) -> tuple[str, ...]:
    """``control.devices``: "none", "all" (or "both"), or names joined by commas."""
    t = text.strip()
    if t == "none":
        return ()
    if t in ("all", "both"):
        return NAMES
    names = tuple(x.strip() for x in t.split(",") if x.strip())
    for n in names:
        if n not in DEVICES:
            raise ParameterError(f"control.devices = {text!r}: unknown device {n!r} (known: "
                                 f"{', '.join(NAMES)}; or none, all)")
    if len(set(names)) != len(names):
        raise ParameterError(f"control.devices = {text!r} names a device twice")
    return tuple(n for n in NAMES if n in names)  # table order


def clamp_table(scn: Any, devices: Sequence[str]) -> np.ndarray:
    """One row (start in the command vector, rating code, u_max) per device of
    ``devices``: what :func:`swingloop.bus.clamps.clamp_vector` clamps ``u`` with."""
    return np.array([[SLICES[d].start, RATINGS[DEVICES[d].rating], DEVICES[d].u_max(scn)]
                     for d in devices], dtype=float).reshape(len(devices), 3)
