"""Fuzzy SSSC controller (docs/MODEL.md): Lyapunov-based, keeps dV/dt = i2 u negative.

Energy function (classical, Bononi-type), with M = 2H/omega_s and P_max = E' V_inf / X:
``V = 1/2 M omega^2 - P_m (delta - delta_s) - P_max (cos delta - cos delta_s)``.
Inputs ``i1 = (max(V, 0)/V_n)^(1/3)`` and ``i2 = -omega P_e`` with P_e the measured P_A.
Compiled (:func:`sssc_step`, the law's ``kernel()``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller_node.estimation import EstimatorSetup, estimator_setup, initial_tracker
from controller_node.fuzzy import RuleBase, build_rule_base, evaluate_k, load_spec, rules
from controller_node.kernels import OUT_DELTA, OUT_OMEGA, CompiledLaw, Kernel, estimate_frame_k
from swingloop.bus.clamps import interval as clamp_sssc
from swingloop.bus.jit import njit
from swingloop.bus.messages import FR_FRAME


@dataclass(frozen=True)
class SsscSetup:
    u_max: float
    V_n: float
    M: float  # 2H / omega_s, pu s^2/rad
    P_m: float  # pre-fault mechanical power, pu
    P_max: float  # E' V_inf / (x'd + X_t + x_A + x_B), pu
    delta_s: float
    estimator: EstimatorSetup
    rb: RuleBase


def sssc_setup(scn: Any, spec: dict[str, Any] | None = None) -> SsscSetup:
    es = estimator_setup(scn)
    m, n, p = scn.machine, scn.network, scn.sssc
    spec = load_spec(rules("sssc")) if spec is None else spec
    rb = build_rule_base("sssc", spec, "u", None, p.resolution)
    p_max = es.steady.E * n.V_inf / (m.xd_prime + n.X_t + n.x_A + n.x_B)
    return SsscSetup(p.u_max, p.V_n, 2.0 * m.H / m.omega_s, n.P0, p_max, es.steady.delta_s,
                     es, rb)


# the law's constants, in its data[1]
U_MAX, V_N, M_, P_M, P_MAX_, DELTA_S = range(6)


@njit
def energy(p: np.ndarray, delta: float, omega: float) -> float:
    """Transient energy V (pu), omega in rad/s (``p``: the law's constants)."""
    return (0.5 * p[M_] * omega * omega - p[P_M] * (delta - p[DELTA_S])
            - p[P_MAX_] * (math.cos(delta) - math.cos(p[DELTA_S])))


@njit
def sssc_command(data: Any, delta: float, omega: float, p_e: float) -> float:
    """The fuzzy law at (delta rad, omega rad/s, P_e pu) -> u in pu, within [0, u_max]."""
    p, rb = data[1], data[2]
    v = energy(p, delta, omega)
    i1 = (v / p[V_N]) ** (1.0 / 3.0) if v > 0.0 else 0.0
    return clamp_sssc(evaluate_k(rb, i1, -omega * p_e) * p[U_MAX], p[U_MAX])


@njit
def sssc_step(data: Any, state: np.ndarray, fr: np.ndarray, dt: float, out: np.ndarray
              ) -> None:
    """The compiled law (the kernel protocol of controller_node.kernels): zero while the
    estimate is invalid."""
    if not estimate_frame_k(data[0], state, fr, dt, out):
        out[0] = 0.0
        return
    out[0] = sssc_command(data, out[OUT_DELTA], out[OUT_OMEGA], fr[FR_FRAME])


class SsscController(CompiledLaw):
    """The fuzzy SSSC law on the scenario's estimator (a pure step)."""

    device = "sssc"
    width = 1

    def __init__(self, setup: SsscSetup) -> None:
        self.setup = setup
        self.es = setup.estimator
        s = setup
        self.data = (self.es.array, np.array([s.u_max, s.V_n, s.M, s.P_m, s.P_max, s.delta_s]),
                     s.rb.data)
        self._kernel = Kernel(sssc_step, self.data, initial_tracker(self.es).array())

    def command(self, delta: Any, omega: Any, p_e: Any) -> np.ndarray:
        """The law over arrays -> u in pu, clipped to [0, u_max]."""
        d, w, p = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (delta, omega, p_e))
        d, w, p = np.broadcast_arrays(d, w, p)
        return np.array([sssc_command(self.data, float(a), float(b), float(c))
                         for a, b, c in zip(d, w, p, strict=True)])
