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

from controller_node.kernels import OUT_OMEGA, EstimatorLaw, estimate_frame_k
from swingloop.bus.jit import njit
from swingloop.bus.params import Group, param
from swingloop.bus.scenario import Scenario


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


@njit
def damping_step(data: Any, state: np.ndarray, fr: np.ndarray, dt: float, out: np.ndarray
                 ) -> None:
    """The compiled law; ``data[1]`` = (K_P, K_Q, u_max)."""
    es, p = data
    if not estimate_frame_k(es, state, fr, dt, out):
        out[0], out[1] = 0.0, 0.0
        return
    w = out[OUT_OMEGA]
    u_p, u_q = p[0] * w, p[1] * w
    r = math.hypot(u_p, u_q)
    if r > p[2]:
        u_p, u_q = u_p * p[2] / r, u_q * p[2] / r
    out[0], out[1] = u_p, u_q


class Damping(EstimatorLaw):
    """Linear damping on the estimated omega: u_Q = K_Q omega (and u_P = K_P omega)."""

    DEVICES = ("smes",)
    PARAMS = DampingParams
    STEP = staticmethod(damping_step)
    width = 2

    def constants(self, scenario: Scenario, p: DampingParams) -> tuple[float, ...]:
        """(K_P, K_Q in pu/(rad/s), smes.u_max in pu)."""
        return p.K_P, p.K_Q, scenario.smes.u_max
