"""Fuzzy SMES controller (docs/MODEL.md): (delta, omega) -> (u_P, u_Q) on the rating circle.

A controller is a pure step: ``step(state, frame, dt) -> (state, command, estimation)``;
the state is the estimator's. The law without delay compensation is compiled
(:func:`smes_step`, the law's ``kernel()``); with the learned delay or the small-signal
schedule it is a Python step on the same compiled pieces (no compiled form yet).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bus.clamps import disc as clamp_smes
from bus.errors import ParameterError
from bus.jit import njit
from bus.messages import Frame
from controller_node import delaycomp
from controller_node.delaycomp import DelayState
from controller_node.estimation import (
    Estimation,
    EstimatorSetup,
    estimate_frame,
    estimator_setup,
    initial_tracker,
)
from controller_node.fuzzy import (
    RuleBase,
    build_rule_base,
    infer_k,
    load_spec,
    memberships_k,
    rules,
)
from controller_node.kernels import OUT_DELTA, OUT_OMEGA, CompiledLaw, Kernel, estimate_frame_k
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


@njit
def smes_command(data: Any, delta: float, omega: float) -> tuple[float, float]:
    """The fuzzy law at (delta rad, omega rad/s): (u_P, u_Q) on the rating circle, pu."""
    u_max, rb_p, rb_q = data[1][0], data[2], data[3]
    m1 = memberships_k(rb_p[0], delta)  # both tables share the inputs
    m2 = memberships_k(rb_p[1], omega)
    return clamp_smes(infer_k(rb_p, m1, m2) * u_max, infer_k(rb_q, m1, m2) * u_max, u_max)


@njit
def smes_step(data: Any, state: np.ndarray, fr: np.ndarray, dt: float, out: np.ndarray
              ) -> None:
    """The compiled law (the kernel protocol of controller_node.kernels): zero while the
    estimate is invalid."""
    if not estimate_frame_k(data[0], state, fr, dt, out):
        out[0], out[1] = 0.0, 0.0
        return
    out[0], out[1] = smes_command(data, out[OUT_DELTA], out[OUT_OMEGA])


class SmesController(CompiledLaw):
    """The fuzzy SMES law on the scenario's estimator (a pure step)."""

    device = "smes"
    width = 2

    def __init__(self, setup: SmesSetup) -> None:
        self.setup = setup
        self.es = setup.estimator
        self.data = (self.es.array, np.array([setup.u_max]), setup.rb_p.data,
                     setup.rb_q.data)
        self._kernel = Kernel(smes_step, self.data, initial_tracker(self.es).array())
        self.compensated = setup.learned or setup.small[0] < 1.0 or setup.small[3] > 0.0
        if self.compensated:
            self.step = self.step_compensated  # type: ignore[method-assign]
            self.initial_state = self.initial_compensated  # type: ignore[method-assign]

    def kernel(self) -> Kernel | None:
        """The compiled form; None with the learned delay or the small-signal schedule."""
        return None if self.compensated else self._kernel

    def initial_compensated(self) -> Any:
        return (initial_tracker(self.setup.estimator), DelayState(), ())

    def command(self, delta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """The law over arrays of delta (rad) and omega (rad/s) -> (u_P, u_Q) in pu."""
        d = np.atleast_1d(np.asarray(delta, dtype=float))
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        u = np.array([smes_command(self.data, float(a), float(b))
                      for a, b in zip(d, w, strict=True)]).reshape(-1, 2)
        return u[:, 0], u[:, 1]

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
        u = smes_command(self.data, delta, est.omega)
        gain, w1, d1, filt = s.small
        near = delaycomp.nearness(w1, d1, est.omega, delta - s.delta_s)
        u = delaycomp.smooth(u, held, near, gain, filt, dt)
        est = Estimation(delta, est.omega, True)
        return (tr, delaycomp.remember(ds, frame.t, u), u), u, est
