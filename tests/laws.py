"""Laws written the way a user would, loaded by "tests.laws:Class" (no registration)."""

from __future__ import annotations

import math

import numpy as np

from controller_node.estimation import estimate_frame, estimator_setup, initial_tracker
from controller_node.kernels import OUT_OMEGA, CompiledLaw, Kernel, estimate_frame_k
from controller_node.laws.fuzzy_sssc import SsscController, sssc_setup
from swingloop.bus.jit import njit


class ProportionalSmes:
    """u_P = 0.2 omega, u_Q = 0.1 omega on the scenario's estimator (a user's first law)."""

    DEVICES = ("smes",)

    def __init__(self, scenario, device):
        self.es = estimator_setup(scenario)
        self.u_max = scenario.smes.u_max

    def initial_state(self):
        return initial_tracker(self.es)

    def step(self, state, frame, dt):
        state, est = estimate_frame(self.es, state, frame, dt)
        w = est.omega if est.valid else 0.0
        p, q = 0.2 * w, 0.1 * w
        r = math.hypot(p, q)
        if r > self.u_max:
            p, q = p * self.u_max / r, q * self.u_max / r
        return state, (p, q), est


class BiasedSssc:
    """The fuzzy SSSC law with its output scaled by 0.9 (replay must see the difference)."""

    def __init__(self, scenario, device):
        self.impl = SsscController(sssc_setup(scenario))

    def initial_state(self):
        return self.impl.initial_state()

    def step(self, state, frame, dt):
        state, cmd, est = self.impl.step(state, frame, dt)
        return state, (cmd[0] * 0.9,), est


class Raises:
    """Fails once the fault is cleared (t > 0.3 s)."""

    def __init__(self, scenario, device):
        pass

    def initial_state(self):
        return 0

    def step(self, state, frame, dt):
        if frame.t > 0.3:
            raise ZeroDivisionError("this law divides by zero after the fault")
        return state + 1, (0.0, 0.0)


class ReturnsNan:
    def __init__(self, scenario, device):
        pass

    def initial_state(self):
        return None

    def step(self, state, frame, dt):
        return state, (float("nan"), 0.0) if frame.t > 0.1 else (0.0, 0.0)


@njit
def _proportional(data, state, fr, dt, out):
    es, u_max = data
    w = out[OUT_OMEGA] if estimate_frame_k(es, state, fr, dt, out) else 0.0
    p, q = 0.2 * w, 0.1 * w
    r = math.hypot(p, q)
    if r > u_max[0]:
        p, q = p * u_max[0] / r, q * u_max[0] / r
    out[0], out[1] = p, q


class CompiledProportionalSmes(CompiledLaw):
    """ProportionalSmes written as a kernel (the compiled-law protocol a user follows)."""

    DEVICES = ("smes",)
    width = 2

    def __init__(self, scenario, device):
        self.es = estimator_setup(scenario)
        self._kernel = Kernel(_proportional, (self.es.array, np.array([scenario.smes.u_max])),
                              initial_tracker(self.es).array())


@njit
def _nan_after(data, state, fr, dt, out):
    out[0] = np.nan if fr[0] > 0.1 else 0.0
    out[1] = 0.0


class CompiledNanSmes(CompiledLaw):
    """Returns NaN from t > 0.1 s (frame 101 at 1 ms)."""

    width = 2

    def __init__(self, scenario, device):
        self.es = estimator_setup(scenario)
        self._kernel = Kernel(_nan_after, np.zeros(1), np.zeros(1))
