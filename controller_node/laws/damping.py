"""A linear damping law for the SMES (registered as ``damping``): the baseline to beat.

On the estimated line-angle rate omega (rad/s)::

    u_P = K_P omega        (absorb active power while the machine runs ahead)
    u_Q = K_Q omega        (supply reactive power, raising |V_M| and the transfer, meanwhile)

projected onto the rating circle ``u_P^2 + u_Q^2 <= u_max^2``. The reactive term takes
energy out of the swing: it raises the electrical power while the machine accelerates and
lowers it while it decelerates. The active term looks as if it should brake the machine,
but on this system (X_A = 1.0 pu behind M) a conductance at M lowers |V_M| more than it adds
load, so the default is K_P = 0 (measured: K_P = 1, K_Q = 0 gives a CCT of 0.2585 s against
0.2934 s uncontrolled; K_P = 0, K_Q = 1 gives 0.3647 s). Zero while the estimate is invalid.
"""

from __future__ import annotations

import math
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
class DampingParams(Group):
    """Gains of the linear SMES damping law."""

    SECTION = "law.damping"
    K_P: float = param(0.0, unit="pu/(rad/s)", lo=-100, hi=100, status="setting",
                       info="active-power gain on omega (0: on this system absorbing power "
                            "while accelerating lowers |V_M| and shortens the CCT)")
    K_Q: float = param(1.0, unit="pu/(rad/s)", lo=-100, hi=100, status="setting",
                       info="reactive-power gain on omega (positive: capacitive while "
                            "accelerating)")


class Damping:
    """Linear damping on the estimated omega: u_Q = K_Q omega (and u_P = K_P omega)."""

    DEVICES = ("smes",)
    PARAMS = DampingParams

    def __init__(self, scenario: Scenario, device: str) -> None:
        p = params(Damping, scenario)
        self.k_p, self.k_q = p.K_P, p.K_Q
        self.u_max = scenario.smes.u_max
        self.es = estimator_setup(scenario)

    def initial_state(self) -> Any:
        return initial_tracker(self.es)

    def step(self, state: Any, frame: Frame, dt: float) -> tuple[Any, ...]:
        state, est = estimate_frame(self.es, state, frame, dt)
        if not est.valid:
            return state, (0.0, 0.0), est
        u_p, u_q = self.k_p * est.omega, self.k_q * est.omega
        r = math.hypot(u_p, u_q)
        if r > self.u_max:
            u_p, u_q = u_p * self.u_max / r, u_q * self.u_max / r
        return state, (u_p, u_q), est

    def batch(self) -> _DampingBatch:
        return _DampingBatch(self, self.es)


class _DampingBatch(TrackedBatch):
    """:meth:`Damping.step` over lanes."""

    def step(self, state: Any, frames: Any, dt: Any) -> tuple[Any, tuple[Any, Any]]:
        w = self.law
        state, _, omega, valid = estimate_frames(w.es, state, frames, dt)
        u_p, u_q = w.k_p * omega, w.k_q * omega
        r = np.hypot(u_p, u_q)
        big = r > w.u_max
        with np.errstate(invalid="ignore", divide="ignore"):
            u_p = np.where(big, u_p * w.u_max / r, u_p)
            u_q = np.where(big, u_q * w.u_max / r, u_q)
        return state, (np.where(valid, u_p, 0.0), np.where(valid, u_q, 0.0))
