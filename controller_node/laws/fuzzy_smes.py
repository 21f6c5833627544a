"""Fuzzy SMES controller (docs/MODEL.md): (delta, omega) -> (u_P, u_Q) on the rating circle.

A controller is a pure step: ``step(state, frame, dt) -> (state, command, estimation)``;
the state is the estimator's (and, with the learned delay or the small-signal schedule, the
delay learner's). Compiled: :func:`smes_step`, or :func:`smes_compensated_step` with those
options (the law's ``kernel()``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller_node import delaycomp
from controller_node.estimation import EstimatorSetup, estimator_setup, initial_tracker
from controller_node.fuzzy import (
    RuleBase,
    build_rule_base,
    infer_k,
    load_spec,
    memberships_k,
    rules,
)
from controller_node.kernels import (
    OUT_DELTA,
    OUT_OMEGA,
    OUT_VALID,
    CompiledLaw,
    Kernel,
    estimate_frame_k,
)
from measurement.reconstruct import N_TS
from swingloop.bus.clamps import disc as clamp_smes
from swingloop.bus.devices import STATUS_FIELDS
from swingloop.bus.errors import ParameterError
from swingloop.bus.jit import njit
from swingloop.bus.messages import FR_STATUS, FR_T

U_P = FR_STATUS + STATUS_FIELDS.index("u_P")  # the SMES command in force, in a frame row
U_Q = FR_STATUS + STATUS_FIELDS.index("u_Q")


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


@njit
def smes_compensated_step(data: Any, state: np.ndarray, fr: np.ndarray, dt: float,
                          out: np.ndarray) -> None:
    """The law with the learned loop delay and the small-signal schedule
    (controller_node/delaycomp.py); ``data[1]`` = (u_max, learned, small_gain, small_omega,
    small_delta, small_filter, period, delta_s)."""
    p = data[1]
    tr, d = state[:N_TS], state[N_TS:]
    t = fr[FR_T]
    if p[1] != 0.0:
        delaycomp.observe(d, t, fr[U_P], fr[U_Q], p[6])
    if not estimate_frame_k(data[0], tr, fr, dt, out):
        delaycomp.remember(d, t, 0.0, 0.0)
        d[delaycomp.D_HELD] = 0.0
        out[0], out[1] = 0.0, 0.0
        return
    omega = out[OUT_OMEGA]
    delta = out[OUT_DELTA] + omega * d[delaycomp.D_DELAY]
    u0, u1 = smes_command(data, delta, omega)
    near = delaycomp.nearness(p[3], p[4], omega, delta - p[7])
    u0, u1 = delaycomp.smooth(u0, u1, d, near, p[2], p[5], dt)
    d[delaycomp.D_HELD], d[delaycomp.D_HELD_V], d[delaycomp.D_HELD_V + 1] = 1.0, u0, u1
    delaycomp.remember(d, t, u0, u1)
    out[0], out[1], out[OUT_DELTA], out[OUT_VALID] = u0, u1, delta, 1.0


class SmesController(CompiledLaw):
    """The fuzzy SMES law on the scenario's estimator (a pure step)."""

    device = "smes"
    width = 2

    def __init__(self, setup: SmesSetup) -> None:
        self.setup = setup
        self.es = setup.estimator
        self.compensated = setup.learned or setup.small[0] < 1.0 or setup.small[3] > 0.0
        tracker = initial_tracker(self.es).array()
        if self.compensated:
            gain, w1, d1, filt = setup.small
            self.data = (self.es.array, np.array([setup.u_max, 1.0 if setup.learned else 0.0,
                                                  gain, w1, d1, filt, setup.period,
                                                  setup.delta_s]),
                         setup.rb_p.data, setup.rb_q.data)
            state = np.concatenate([tracker, np.zeros(delaycomp.N_DELAY)])
            self._kernel = Kernel(smes_compensated_step, self.data, state)
        else:
            self.data = (self.es.array, np.array([setup.u_max]), setup.rb_p.data,
                         setup.rb_q.data)
            self._kernel = Kernel(smes_step, self.data, tracker)

    def command(self, delta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """The law over arrays of delta (rad) and omega (rad/s) -> (u_P, u_Q) in pu."""
        d = np.atleast_1d(np.asarray(delta, dtype=float))
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        u = np.array([smes_command(self.data, float(a), float(b))
                      for a, b in zip(d, w, strict=True)]).reshape(-1, 2)
        return u[:, 0], u[:, 1]
