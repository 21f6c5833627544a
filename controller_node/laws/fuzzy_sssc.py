"""Fuzzy SSSC controller (docs/MODEL.md): Lyapunov-based, keeps dV/dt = i2 u negative.

Energy function (classical, Bononi-type), with M = 2H/omega_s and P_max = E' V_inf / X:
``V = 1/2 M omega^2 - P_m (delta - delta_s) - P_max (cos delta - cos delta_s)``.
Inputs ``i1 = (max(V, 0)/V_n)^(1/3)`` and ``i2 = -omega P_e`` with P_e the measured P_A.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bus.devices import interval as clamp_sssc
from bus.messages import Frame
from controller_node.estimation import (
    Estimation,
    EstimatorSetup,
    TrackedBatch,
    estimate_frame,
    estimate_frames,
    estimator_setup,
    initial_tracker,
)
from controller_node.fuzzy import RuleBase, build_rule_base, load_spec, rules
from measurement.reconstruct import TrackerState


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


def energy(s: SsscSetup, delta: Any, omega: Any) -> Any:
    """Transient energy V (pu), omega in rad/s."""
    return (0.5 * s.M * omega * omega - s.P_m * (delta - s.delta_s)
            - s.P_max * (np.cos(delta) - np.cos(s.delta_s)))


class SsscController:
    """The fuzzy SSSC law on the scenario's estimator (a pure step)."""

    device = "sssc"

    def __init__(self, setup: SsscSetup) -> None:
        self.setup = setup

    def initial_state(self) -> TrackerState:
        return initial_tracker(self.setup.estimator)

    def command(self, delta: Any, omega: Any, p_e: Any) -> np.ndarray:
        """Vectorised fuzzy law -> u in pu, clipped to [0, u_max]."""
        s = self.setup
        i1 = np.cbrt(np.maximum(energy(s, delta, omega), 0.0) / s.V_n)
        i2 = -np.asarray(omega) * p_e
        return np.clip(s.rb.evaluate(i1, i2) * s.u_max, 0.0, s.u_max)

    def batch(self) -> _SsscBatch:
        return _SsscBatch(self, self.setup.estimator)

    def step(self, state: TrackerState, frame: Frame, dt: float
             ) -> tuple[TrackerState, tuple[float], Estimation]:
        state, est = estimate_frame(self.setup.estimator, state, frame, dt)
        if not est.valid:
            return state, (0.0,), est
        s = self.setup
        v = float(energy(s, est.delta, est.omega))
        i1 = (v / s.V_n) ** (1.0 / 3.0) if v > 0.0 else 0.0
        u = s.rb.evaluate_one(i1, -est.omega * frame.P_A) * s.u_max
        return state, (clamp_sssc(u, s.u_max),), est


class _SsscBatch(TrackedBatch):
    """:meth:`SsscController.step` over lanes (the scalar arithmetic: ``x ** (1/3)``)."""

    def step(self, state: Any, frames: Any, dt: Any) -> tuple[Any, tuple[Any]]:
        s = self.law.setup
        state, delta, omega, valid = estimate_frames(s.estimator, state, frames, dt)
        v = energy(s, delta, omega)
        with np.errstate(invalid="ignore"):
            i1 = np.where(v > 0.0, np.power(np.maximum(v, 0.0) / s.V_n, 1.0 / 3.0), 0.0)
        u = s.rb.evaluate(i1, -omega * frames.P_A) * s.u_max
        return state, (np.where(valid, clamp_sssc(u, s.u_max), 0.0),)
