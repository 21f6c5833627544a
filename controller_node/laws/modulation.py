"""A linear modulation law for the SSSC (registered as ``modulation``): series compensation
held at a bias and modulated by the estimated rate omega (rad/s)::

    u = clip(bias u_max + K omega, 0, u_max)

More compensation while the sending side runs ahead raises the transfer and takes energy
out of the swing; the bias leaves room to take compensation away while it falls back (the
energy laws, ``fuzzy`` and ``bangbang``, only switch between none and some, which on the
two-area system keeps a limit cycle going after a small disturbance). Bias while the
estimate is invalid (fault on, re-seeding).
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
class ModulationParams(Group):
    """Bias and gain of the SSSC modulation law."""

    SECTION = "law.modulation"
    bias: float = param(0.5, unit="-", lo=0, hi=1, status="setting",
                        info="compensation held at rest, as a share of sssc.u_max")
    K: float = param(0.05, unit="pu/(rad/s)", lo=0, hi=10, status="setting",
                     info="compensation added per rad/s of omega")


class Modulation:
    """u = clip(bias u_max + K omega, 0, u_max)."""

    DEVICES = ("sssc",)
    PARAMS = ModulationParams

    def __init__(self, scenario: Scenario, device: str) -> None:
        p = params(Modulation, scenario)
        self.u_max = scenario.sssc.u_max
        self.u0, self.k = p.bias * self.u_max, p.K
        self.es = estimator_setup(scenario)

    def initial_state(self) -> Any:
        return initial_tracker(self.es)

    def step(self, state: Any, frame: Frame, dt: float) -> tuple[Any, ...]:
        state, est = estimate_frame(self.es, state, frame, dt)
        u = self.u0 + self.k * est.omega if est.valid else self.u0
        return state, (min(max(u, 0.0), self.u_max),), est

    def batch(self) -> _ModulationBatch:
        return _ModulationBatch(self, self.es)


class _ModulationBatch(TrackedBatch):
    """:meth:`Modulation.step` over lanes."""

    def step(self, state: Any, frames: Any, dt: Any) -> tuple[Any, tuple[Any]]:
        w = self.law
        state, _, omega, valid = estimate_frames(w.es, state, frames, dt)
        u = np.where(valid, w.u0 + w.k * omega, w.u0)
        return state, (np.clip(u, 0.0, w.u_max),)
