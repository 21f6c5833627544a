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

from bus.messages import Frame
from bus.params import Group, param
from bus.scenario import Scenario
from controller_node.estimation import (
    TrackedBatch,
    estimate_frame,
    estimate_frames,
    estimator_setup,
    initial_tracker,
)
from controller_node.law import params


@dataclass(frozen=True)
class BangBangParams(Group):
    """Switching band of the SSSC bang-bang law."""

    SECTION = "law.bangbang"
    band: float = param(0.05, unit="rad/s", lo=0, hi=100, status="setting",
                        info="omega above this switches full compensation in")


class BangBang:
    """Full series compensation while omega > band, none otherwise."""

    DEVICES = ("sssc",)
    PARAMS = BangBangParams

    def __init__(self, scenario: Scenario, device: str) -> None:
        self.band = params(BangBang, scenario).band
        self.u_max = scenario.sssc.u_max
        self.es = estimator_setup(scenario)

    def initial_state(self) -> Any:
        return initial_tracker(self.es)

    def step(self, state: Any, frame: Frame, dt: float) -> tuple[Any, ...]:
        state, est = estimate_frame(self.es, state, frame, dt)
        on = est.valid and est.omega > self.band
        return state, (self.u_max if on else 0.0,), est

    def batch(self) -> _BangBangBatch:
        return _BangBangBatch(self, self.es)


class _BangBangBatch(TrackedBatch):
    """:meth:`BangBang.step` over lanes."""

    def step(self, state: Any, frames: Any, dt: Any) -> tuple[Any, tuple[Any]]:
        w = self.law
        state, _, omega, valid = estimate_frames(w.es, state, frames, dt)
        return state, (np.where(valid & (omega > w.band), w.u_max, 0.0),)
