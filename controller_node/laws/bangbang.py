"""A bang-bang energy law for the SSSC (registered as ``bangbang``): the classical baseline.

With the transient energy ``V`` of the machine against the line, ``dV/dt = -omega (P_e(u) -
P_e(0))`` and more series compensation raises ``P_e``; so full compensation while the
machine runs ahead (omega > +band) and none otherwise makes V fall fastest::

    u = u_max  if omega > band  else 0

``band`` (rad/s) keeps measurement noise from chattering the converter near equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from controller_node.kernels import OUT_OMEGA, EstimatorLaw, estimate_frame_k
from swingloop.bus.jit import njit
from swingloop.bus.params import Group, param
from swingloop.bus.scenario import Scenario


@dataclass(frozen=True)
class BangBangParams(Group):
    """Switching band of the SSSC bang-bang law."""

    SECTION = "law.bangbang"
    band: float = param(0.05, unit="rad/s", lo=0, hi=100, status="setting",
                        info="omega above this switches full compensation in")


@njit
def bangbang_step(data: Any, state: np.ndarray, fr: np.ndarray, dt: float, out: np.ndarray
                  ) -> None:
    """The compiled law; ``data[1]`` = (band, u_max)."""
    es, p = data
    on = estimate_frame_k(es, state, fr, dt, out) and out[OUT_OMEGA] > p[0]
    out[0] = p[1] if on else 0.0


class BangBang(EstimatorLaw):
    """Full series compensation while omega > band, none otherwise."""

    DEVICES = ("sssc",)
    PARAMS = BangBangParams
    STEP = staticmethod(bangbang_step)
    width = 1

    def constants(self, scenario: Scenario, p: BangBangParams) -> tuple[float, ...]:
        """(band in rad/s, sssc.u_max in pu)."""
        return p.band, scenario.sssc.u_max
