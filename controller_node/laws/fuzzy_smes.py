"""Fuzzy SMES controller (docs/MODEL.md): (delta, omega) -> (u_P, u_Q) on the rating circle.

A controller is a pure step: ``step(state, frame, dt) -> (state, command, estimation)``;
the state is the estimator's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bus.devices import disc as clamp_smes
from bus.errors import ParameterError
from bus.messages import Frame
from controller_node import delaycomp
from controller_node.delaycomp import DelayState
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
class SmesSetup:
    u_max: float
    delta_s: float
    gamma: float  # rad
    k_omega: float  # rad/s
    estimator: EstimatorSetup
    rb_p: RuleBase
    rb_q: RuleBase
    learned: bool = False  # delay_comp = "learned"
    small: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 0.0)  # gain, omega rad/s,
    # delta rad, filter s (controller_node/delaycomp.py)
    period: float = 0.001  # s, the reporting period


def breakpoints(delta_s: float, gamma: float, k: float) -> dict[str, float]:
    d = math.radians
    return dict(delta_s=delta_s, half_ds=0.5 * delta_s, gamma1=delta_s - gamma,
                gamma2=delta_s + gamma, d80=d(80), d115=d(115), d150=d(150), k=k, neg_k=-k)


def smes_setup(scn: Any, spec: dict[str, Any] | None = None) -> SmesSetup:
    es = estimator_setup(scn)
    p = scn.smes
    gamma = math.radians(p.gamma_deg)
    spec = load_spec(rules("smes")) if spec is None else spec
    bp = breakpoints(es.steady.delta_s, gamma, p.k_omega)
    variant = None if p.table == "table1" else p.table
    rb_p = build_rule_base("smes", spec, "u_P", bp, p.resolution, variant)
    rb_q = build_rule_base("smes", spec, "u_Q", bp, p.resolution, variant)
    if rb_p.in1 != rb_q.in1 or rb_p.in2 != rb_q.in2:
        raise ParameterError("smes: the u_P and u_Q tables must share their input sets")
    return SmesSetup(p.u_max, es.steady.delta_s, gamma, p.k_omega, es, rb_p, rb_q,
                     p.delay_comp == "learned",
                     (p.small_gain, p.small_omega, math.radians(p.small_delta_deg),
                      p.small_filter),
                     scn.sim.control_period)


class SmesController:
    """The fuzzy SMES law on the scenario's estimator (a pure step)."""

    device = "smes"

    def __init__(self, setup: SmesSetup) -> None:
        self.setup = setup
        self.compensated = setup.learned or setup.small[0] < 1.0 or setup.small[3] > 0.0
        if self.compensated:
            self.step = self.step_compensated  # type: ignore[method-assign]

    def initial_state(self) -> Any:
        tr = initial_tracker(self.setup.estimator)
        return (tr, DelayState(), ()) if self.compensated else tr

    def command(self, delta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised fuzzy law: arrays of delta (rad) and omega (rad/s) -> (u_P, u_Q) in pu."""
        s = self.setup
        m = s.rb_p.memberships(delta, omega)  # both tables share the inputs
        return clamp_smes(s.rb_p.infer(*m) * s.u_max, s.rb_q.infer(*m) * s.u_max, s.u_max)

    def batch(self) -> _SmesBatch | None:
        """The law over lanes; the learned delay and the small-signal schedule have no
        batched form yet (a scenario using them runs on the scalar engine)."""
        return None if self.compensated else _SmesBatch(self, self.setup.estimator)

    def step(self, state: TrackerState, frame: Frame, dt: float
             ) -> tuple[TrackerState, tuple[float, float], Estimation]:
        state, est = estimate_frame(self.setup.estimator, state, frame, dt)
        if not est.valid:
            return state, (0.0, 0.0), est
        s = self.setup
        m = s.rb_p.memberships_one(est.delta, est.omega)  # both tables share the inputs
        u_p = s.rb_p.infer_one(*m) * s.u_max
        u_q = s.rb_q.infer_one(*m) * s.u_max
        return state, clamp_smes(u_p, u_q, s.u_max), est

    def step_compensated(self, state: tuple[TrackerState, DelayState, tuple[float, ...]],
                         frame: Frame, dt: float) -> tuple[Any, tuple[float, float], Estimation]:
        """The law with the learned loop delay and the small-signal schedule
        (controller_node/delaycomp.py)."""
        s = self.setup
        tr, ds, held = state
        if s.learned:
            ds = delaycomp.observe(ds, frame.t, (frame.status("u_P"), frame.status("u_Q")),
                                   s.period)
        tr, est = estimate_frame(s.estimator, tr, frame, dt)
        if not est.valid:
            return (tr, delaycomp.remember(ds, frame.t, (0.0, 0.0)), ()), (0.0, 0.0), est
        delta = est.delta + est.omega * ds.delay
        m = s.rb_p.memberships_one(delta, est.omega)
        u = clamp_smes(s.rb_p.infer_one(*m) * s.u_max, s.rb_q.infer_one(*m) * s.u_max,
                       s.u_max)
        gain, w1, d1, filt = s.small
        near = delaycomp.nearness(w1, d1, est.omega, delta - s.delta_s)
        u = delaycomp.smooth(u, held, near, gain, filt, dt)
        est = Estimation(delta, est.omega, True)
        return (tr, delaycomp.remember(ds, frame.t, u), u), u, est


class _SmesBatch(TrackedBatch):
    """:meth:`SmesController.step` over lanes."""

    def step(self, state: Any, frames: Any, dt: Any) -> tuple[Any, tuple[Any, Any]]:
        state, delta, omega, valid = estimate_frames(self.es, state, frames, dt)
        u_p, u_q = self.law.command(delta, omega)
        return state, (np.where(valid, u_p, 0.0), np.where(valid, u_q, 0.0))
