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

from controller_node.kernels import OUT_OMEGA, EstimatorLaw, estimate_frame_k
from swingloop.bus.jit import njit
from swingloop.bus.params import Group, param
from swingloop.bus.scenario import Scenario


@dataclass(frozen=True)
class ModulationParams(Group):
    """Bias and gain of the SSSC modulation law."""

    SECTION = "law.modulation"
    bias: float = param(0.5, unit="-", lo=0, hi=1, status="setting",
                        info="compensation held at rest, as a share of sssc.u_max")
    K: float = param(0.05, unit="pu/(rad/s)", lo=0, hi=10, status="setting",
                     info="compensation added per rad/s of omega")


@njit
def modulation_step(data: Any, state: np.ndarray, fr: np.ndarray, dt: float,
                    out: np.ndarray) -> None:
    """The compiled law; ``data[1]`` = (bias u_max, K, u_max)."""
    es, p = data
    u = p[0] + p[1] * out[OUT_OMEGA] if estimate_frame_k(es, state, fr, dt, out) else p[0]
    u = 0.0 if 0.0 > u else u
    out[0] = p[2] if p[2] < u else u


class Modulation(EstimatorLaw):
    """u = clip(bias u_max + K omega, 0, u_max)."""

    DEVICES = ("sssc",)
    PARAMS = ModulationParams
    STEP = staticmethod(modulation_step)
    width = 1

    def constants(self, scenario: Scenario, p: ModulationParams) -> tuple[float, ...]:
        """(bias u_max in pu, K in pu/(rad/s), sssc.u_max in pu)."""
        u_max = scenario.sssc.u_max
        return p.bias * u_max, p.K, u_max
